dagger: {rounds: 12, expert_episodes: 200, episodes_per_round: 60, epochs_per_round: 4, difficulty_min: 0.5, serpentine_fraction: 0.25, expert_margin: 0.4, label_gain: 1.25}
