# car_hold3's DAgger recipe (models/car_hold3/dagger.yaml) with the shipped ensemble as the labelling expert, and
# a 20 s stall limit on the collection episodes (the recipe's 8 s would cut the ensemble's slow recoveries short).
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
bc: {batch_size: 512}
dagger: {expert: models/car_ensemble.zip, rounds: 9, expert_episodes: 300, episodes_per_round: 60, epochs_per_round: 10, difficulty_min: 0.5, validation_maps: 50, stall_timeout_s: 20.0}
standstill_time: true
standstill_hold: 0.5
standstill_scale: 8.0
