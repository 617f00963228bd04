ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
bc: {batch_size: 512}
dagger: {rounds: 9, expert_episodes: 300, episodes_per_round: 60, epochs_per_round: 10, difficulty_min: 0.5, validation_maps: 50}
standstill_time: true
standstill_hold: 0.5
standstill_scale: 8.0
