# Car, step 1 of 3: DAgger from the heuristic driver, four runs (seeds 3-6) that become the ensemble's members.
#   for s in 3 4 5 6; do
#     demo-rl pretrain --method dagger --vehicle car --out runs/car_dagger_s$s \
#       --config pipelines/recipes/car/1-dagger.yaml --seed $s
#   done
#   demo-rl ensemble runs/car_dagger_s{3,4,5,6}/policy.zip --out runs/car_ensemble.zip   # --rule vote (default)
# Was models/car_hold3/dagger.yaml before the consolidation (git history); the original runs: code of d5bce64,
# the ensemble: 32bbd27.
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
bc: {batch_size: 512}
dagger:
  {rounds: 9, expert_episodes: 300, episodes_per_round: 60, epochs_per_round: 10, difficulty_min: 0.5,
   validation_maps: 50}
observation: {standstill_time: true, standstill_hold: 0.5, standstill_scale: 8.0}
