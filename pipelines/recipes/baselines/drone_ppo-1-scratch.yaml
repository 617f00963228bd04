# Drone baseline, run 1 of 2: pure self-training (the paper's method), PPO from scratch under the default
# curriculum (pipelines/curricula/drone.yaml), 8M steps.
#   demo-rl finetune --vehicle drone --out runs/drone_ppo_1 --steps 8000000 --seed 0 \
#     --config pipelines/recipes/baselines/drone_ppo-1-scratch.yaml
# Run 2 (drone_ppo-2-stall.yaml) trains its final model on.
# The original run (code of 6f68df2) had no config file: these are its settings where today's defaults differ,
# the paper's reward (no progress reward, no stall limit) and that code's PPO defaults. Training map seeds have
# changed since (6fff48c), so this gives a new, equally valid run; check out 6f68df2 to repeat that one.
vehicle: drone
ppo: {n_steps: 256, batch_size: 1024, n_epochs: 5, log_std_init: -0.5}
env: {progress_reward: 0.0, stall_timeout_s: 0.0, stall_penalty: 0.0}   # the paper's task
