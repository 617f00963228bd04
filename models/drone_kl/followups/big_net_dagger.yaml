ppo: {net_arch: [512, 512, 512], activation: relu}
bc: {batch_size: 512}
dagger: {rounds: 12, expert_episodes: 200, episodes_per_round: 60, epochs_per_round: 10, difficulty_min: 0.5, serpentine_fraction: 0.25, expert_margin: 0.4, validation_maps: 50}
