# Car: from the shipped human-model demos to a model in one command (about 10 minutes on 2 cores):
#   demo-rl train pipelines/recipes/car_from_demos.yaml --out runs/car_from_demos
# Behaviour cloning on demos/car_human_model.h5 (swap in your own recording), then PPO under the curriculum with
# the standstill clock (how long the car has stood still: what lets a policy tell "stuck" from "driving"), then
# the clone and the fine-tuned policy on 100 held-out maps at difficulty 1.0 and A-E. This is exactly the bc-ppo
# arm of pipelines/ablations/car.yaml at seed 0; that ablation measures it over 5 seeds (pipelines/results/car).
vehicle: car
seed: 0
steps: 400000
curriculum: pipelines/curricula/car.yaml
demos: [demos/car_human_model.h5]
pretrain: {method: bc, bc: {epochs: 30, patience: 5}, eval_maps: []}
finetune:
  checkpoint_every: 100000
  observation: {standstill_time: true, standstill_hold: 0.5, standstill_scale: 8.0}
evaluation:
  maps: [A, B, C, D, E]
  random_maps: 100
  difficulty: 1.0
  seed: 20000000
  curve_every: 100000
  curve_episodes: 10
