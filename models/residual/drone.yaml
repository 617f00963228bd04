# Residual PPO on the heuristic drone driver (demo_rl.residual), from scratch, default curriculum.
# demo-rl finetune --vehicle drone --out runs/drone_residual --steps 40000000 --seed 0 --max-minutes 55 \
#   --config models/residual/drone.yaml --curriculum pipelines/curricula/drone.yaml
vehicle: drone
residual: {base: heuristic, scale: 0.5}
ppo: {log_std_init: -1.6}   # std 0.2: exploration noise 0.1 on the driver's actions
warmup: {rollouts: 5}
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
