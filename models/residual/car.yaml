# Residual PPO on the heuristic car driver (demo_rl.residual), from scratch, default curriculum.
# demo-rl finetune --vehicle car --out runs/car_residual --steps 40000000 --seed 0 --max-minutes 55 \
#   --config models/residual/car.yaml --curriculum pipelines/curricula/car.yaml
vehicle: car
residual: {base: heuristic, scale: 0.5}
ppo: {log_std_init: -1.6}   # std 0.2: exploration noise 0.1 on the driver's actions
warmup: {rollouts: 5}       # value-only updates while the correction is still ~0
stall_timeout_s: 30.0       # the driver itself stalls 5 of 60 times at 8 s (stall_probe.py)
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
