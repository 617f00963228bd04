# The headline ablation for the drone at 2M steps a cell (issue 33): as pipelines/ablations/car_2m.yaml, from
# demos/drone_human_model.h5 (20 episodes of the human model).
#   demo-rl ablate pipelines/ablations/drone_2m.yaml --out runs/drone_2m --workers 2
# A fractional design sized to what one session on 2 cores could run beside the car's seeds (9-16 minutes a cell
# here): 2 seeds of each arm. The drone's other arms have only their 400k-step results (drone.yaml).
name: drone_2m
vehicle: drone
seeds: [0, 1]
steps: 2000000
curriculum: pipelines/curricula/drone.yaml
demos: [demos/drone_human_model.h5]
finetune:
  checkpoint_every: 100000
  observation: {standstill_time: true, standstill_hold: 0.5, standstill_scale: 8.0}
pretrain:
  bc: {epochs: 30, patience: 5}
  dagger:
    {rounds: 4, expert_episodes: 40, episodes_per_round: 20, epochs_per_round: 4, validation_maps: 10,
     validation_seed: 30000000}
  eval_maps: []
evaluation:
  maps: [A, B, C, D, E]
  random_maps: 100
  difficulty: 1.0
  seed: 20000000
  curve_every: 100000
  curve_episodes: 10
arms:
  - {name: ppo}
  - {name: bc-ppo, pretrain: {method: bc}}
  - {name: dagger-residual, pretrain: {method: dagger}, finetune: {residual: {base: init, scale: 0.3}}, seeds: [0, 1]}
  - {name: dagger-ppo, pretrain: {method: dagger}, seeds: [0, 1]}
