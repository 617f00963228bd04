# Car, step 2 of 3: DAgger distillation of the voting ensemble of step 1 into one network of a member's size.
#   demo-rl pretrain --method dagger --vehicle car --out runs/car_distil --expert runs/car_ensemble.zip \
#     --config pipelines/recipes/car/2-distil.yaml --seed 0
# 1-dagger.yaml with the ensemble as the labelling expert (dagger.expert below; --expert overrides it) and a 20 s
# stall limit on the collection episodes (8 s would cut the ensemble's slow recoveries short).
# Was models/car_ensemble/distil/dagger.yaml before the consolidation (git history); the original run: code of
# 0cf68f6.
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
bc: {batch_size: 512}
dagger:
  {expert: runs/car_ensemble.zip, rounds: 9, expert_episodes: 300, episodes_per_round: 60, epochs_per_round: 10,
   difficulty_min: 0.5, validation_maps: 50, stall_timeout_s: 20.0}
observation: {standstill_time: true, standstill_hold: 0.5, standstill_scale: 8.0}
