# A small ablation a newcomer can afford (minutes on 2 cores): pure PPO against BC -> PPO, 2 seeds, 200k steps.
#   demo-rl ablate pipelines/ablations/quickstart.yaml --out runs/ablation --workers 2
# Swap `demos` for your own recording. Two seeds and 200k steps say little: car.yaml and drone.yaml are the full designs.
name: quickstart
vehicle: car
seeds: [0, 1]
steps: 200000
curriculum: pipelines/curricula/car.yaml
demos: [demos/car_heuristic_keys.h5]
finetune:
  checkpoint_every: 100000
pretrain:
  bc: {epochs: 30, patience: 5}
  eval_maps: []
evaluation:
  maps: [A, B, C, D, E]
  random_maps: 20
  difficulty: 0.5
  seed: 20000000
  curve_every: 50000
  curve_episodes: 10
arms:
  - {name: ppo}
  - {name: bc-ppo, pretrain: {method: bc}}
