# Car baseline: pure self-training (the paper's method), PPO from scratch under the default curriculum
# (pipelines/curricula/car.yaml).
#   demo-rl finetune --vehicle car --out runs/car_ppo_baseline --steps 12000000 --seed 0 \
#     --config pipelines/recipes/baselines/car_ppo.yaml
# The original run was stopped by hand at 8.97M steps (a plateau in the `medium` lesson) and finalised from its
# last checkpoint; models/baselines/car_ppo.zip is that model, at 8,900,608 steps:
#   demo-rl finetune --vehicle car --out runs/car_ppo_baseline --resume --steps 8900608
#   cp runs/car_ppo_baseline/model.zip models/baselines/car_ppo.zip
# The original run (code of 3077413) had no config file: these are its settings where today's defaults differ,
# the paper's reward (no progress reward, no stall limit) and that code's PPO defaults. Training map seeds have
# changed since (6fff48c), so this gives a new, equally valid run; check out 3077413 to repeat that one.
vehicle: car
ppo: {n_steps: 256, batch_size: 1024, n_epochs: 5, log_std_init: -0.5}
env: {progress_reward: 0.0, stall_timeout_s: 0.0, stall_penalty: 0.0}   # the paper's task
