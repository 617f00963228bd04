# The headline ablation for the car (issue 23): how much do a person's demonstrations help PPO?
#   demo-rl ablate pipelines/ablations/car.yaml --out runs/car_ablation --workers 2
# From the human-model demos (demos/car_human_model.h5: 20 episodes of the keyboard driver with a person's
# reaction delay, slower cruising and held keys; car_human_model_more.h5: 60 more, for the demo scaling only).
# Every arm: today's fine-tuning defaults with the standstill clock, the same budget, the same held-out
# evaluation (100 random maps at difficulty 1.0 from seed 20,000,000 and A-E; training seeds are < 10,000,000).
# A fractional design sized to one 3-hour session on 2 cores: BC -> PPO (the recipe) at 5 seeds, pure PPO at 3,
# the demo scaling (5 / 20 / 80 episodes) and the other arms at one seed. Every pretrained arm's clone is
# evaluated on the same maps before fine-tuning (the report's "fine-tuning against its start").
name: car
vehicle: car
seeds: [0, 1, 2, 3, 4]
steps: 400000
curriculum: pipelines/curricula/car.yaml
demos: [demos/car_human_model.h5, demos/car_human_model_more.h5]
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
  - {name: bc-ppo, pretrain: {method: bc}, demo_episodes: 20}
  - {name: ppo, seeds: [0, 1, 2]}
  - {name: bc-ppo-5ep, pretrain: {method: bc}, demo_episodes: 5, seeds: [0]}
  - {name: bc-ppo-80ep, pretrain: {method: bc}, demo_episodes: 80, seeds: [0]}
  - {name: dagger-ppo, pretrain: {method: dagger}, seeds: [0]}
  - {name: bc+gail-ppo, pretrain: {method: bc+gail}, demo_episodes: 20,
     seeds: [0]}
  - {name: gail-ppo, pretrain: {method: gail}, demo_episodes: 20, seeds: [0]}
