# The project's headline ablation: how much do demonstrations help the car?
#   demo-rl ablate pipelines/ablations/seeding.yaml --out runs/seeding --workers 2
# Pure self-training (PPO under the default curriculum) against the same PPO seeded by behaviour cloning,
# by GAIL, and by BC then GAIL, from the shipped scripted (keyboard-quantised heuristic) demos.
# Every arm: same seeds, same fine-tuning budget, same held-out evaluation (seeds ≥ 20,000,000; training uses
# seeds < 10,000,000, so no evaluation map is ever a training map; D and E are never trained on).
name: seeding
vehicle: car
seeds: [0, 1, 2, 3, 4]
steps: 400000
curriculum: pipelines/curricula/car.yaml
demos: [demos/car_heuristic_keys.h5]
finetune:
  checkpoint_every: 100000
  progress_reward: 0.0   # the paper's reward, as in the committed result (pipelines/results/seeding, commit cde73d1)
pretrain:
  bc: {epochs: 30, patience: 5}
  gail: {total_timesteps: 100000, reward: mixed, strength: 0.1, difficulty: 0.3}
  eval_maps: []
evaluation:
  maps: [A, B, C, D, E]
  random_maps: 30
  difficulty: 0.5
  seed: 20000000
  curve_every: 50000
  curve_episodes: 10
arms:
  - {name: ppo}
  - {name: bc-ppo, pretrain: {method: bc}, finetune: {warmup: {rollouts: 5}}}
  - {name: gail-ppo, pretrain: {method: gail}, finetune: {warmup: {rollouts: 5}}}
  - {name: bc+gail-ppo, pretrain: {method: bc+gail}, finetune: {warmup: {rollouts: 5}}}
