ppo: {net_arch: [256, 256]}
dagger: {rounds: 9, expert_episodes: 300, episodes_per_round: 60, epochs_per_round: 20, difficulty_min: 0.5, expert_reactive: true}
