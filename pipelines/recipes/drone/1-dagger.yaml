# Drone, step 1 of 2: DAgger from a cautious expert (the heuristic driver keeping 0.4 m more from walls).
#   demo-rl pretrain --method dagger --vehicle drone --out runs/drone_dagger \
#     --config pipelines/recipes/drone/1-dagger.yaml --seed 1
# 12 rounds after round 0; 200 expert episodes, then 60 per round; 4 BC epochs per round; difficulty 0.5-1.0,
# a quarter of the maps serpentines (hairpin corridors). Default network: 128 x 128 tanh, Gaussian head.
# Was models/drone_kl/pretrain/dagger.yaml before the consolidation (git history); the original run: code of
# 7fdcaf0.
dagger:
  {rounds: 12, expert_episodes: 200, episodes_per_round: 60, epochs_per_round: 4, difficulty_min: 0.5,
   serpentine_fraction: 0.25, expert_margin: 0.4}
