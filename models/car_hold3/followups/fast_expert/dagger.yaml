# car_hold3's DAgger recipe (models/car_hold3/dagger.yaml) with a faster expert: the fastest setting of
# benchmarks/heuristic_sweep_car_fast.txt (2.8-4.2 % faster than the default driver on A, B, D, E; slower on C).
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
bc: {batch_size: 512}
dagger: {rounds: 9, expert_episodes: 300, episodes_per_round: 60, epochs_per_round: 10, difficulty_min: 0.5, validation_maps: 50, expert_settings: {lateral_accel: 9.0, max_speed: 22.0, brake_decel: 10.0, preview_time: 0.15}}
standstill_time: true
standstill_hold: 0.5
standstill_scale: 8.0
