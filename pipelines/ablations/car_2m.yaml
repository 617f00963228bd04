# The headline ablation for the car at 2M steps a cell (issue 33): does a person's demonstration help PPO, and does
# a residual over the frozen clone keep what the clone knows?
#   demo-rl ablate pipelines/ablations/car_2m.yaml --out runs/car_2m --workers 2
# As pipelines/ablations/car.yaml (the 400k-step design, pipelines/results/car) but five times the steps, and the
# residual arms: the clone's action plus a zero-initialised correction bounded by ±0.3, the clone frozen
# (docs/finetuning.md, residual over the start policy). A fractional design run over two 3-hour sessions on 2 cores
# (7-18 minutes a cell here): pure PPO and BC -> PPO at 5 seeds, BC -> residual and the DAgger arms at 3.
# The other arms of car.yaml (demo counts, GAIL, BC+GAIL) have only their 400k-step results.
name: car_2m
vehicle: car
seeds: [0, 1, 2, 3, 4]
steps: 2000000
curriculum: pipelines/curricula/car.yaml
demos: [demos/car_human_model.h5, demos/car_human_model_more.h5]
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
  - {name: bc-ppo, pretrain: {method: bc}, demo_episodes: 20}
  - {name: ppo}
  - {name: bc-residual, pretrain: {method: bc}, demo_episodes: 20, finetune: {residual: {base: init, scale: 0.3}},
     seeds: [0, 1, 2]}
  - {name: dagger-ppo, pretrain: {method: dagger}, seeds: [0, 1, 2]}
  - {name: dagger-residual, pretrain: {method: dagger}, finetune: {residual: {base: init, scale: 0.3}}, seeds: [0, 1, 2]}
