# The headline ablation for the drone (issue 23): how much do a person's demonstrations help PPO?
#   demo-rl ablate pipelines/ablations/drone.yaml --out runs/drone_ablation --workers 2
# From demos/drone_human_model.h5 (20 episodes of the human model). As pipelines/ablations/car.yaml: today's
# defaults with the standstill clock, 100 held-out maps at difficulty 1.0 from seed 20,000,000 and A-E, every
# clone evaluated before fine-tuning; a fractional design (BC -> PPO at 5 seeds, pure PPO at 3, the others at 1).
name: drone
vehicle: drone
seeds: [0, 1, 2, 3, 4]
steps: 400000
curriculum: pipelines/curricula/drone.yaml
demos: [demos/drone_human_model.h5]
finetune:
  checkpoint_every: 100000
  observation: {standstill_time: true, standstill_hold: 0.5, standstill_scale: 8.0}
pretrain:
  bc: {epochs: 30, patience: 5}
  gail: {total_timesteps: 50000}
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
  - {name: bc-ppo, pretrain: {method: bc}}
  - {name: ppo, seeds: [0, 1, 2]}
  - {name: dagger-ppo, pretrain: {method: dagger}, seeds: [0]}
  - {name: bc+gail-ppo, pretrain: {method: bc+gail}, seeds: [0]}
  - {name: gail-ppo, pretrain: {method: gail}, seeds: [0]}
  - {name: dagger-residual, pretrain: {method: dagger}, finetune: {residual: {base: init, scale: 0.3}}, seeds: [0]}
  - {name: bc-residual, pretrain: {method: bc}, finetune: {residual: {base: init, scale: 0.3}}, seeds: [0]}
