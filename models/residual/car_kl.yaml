# Residual PPO with a KL pull toward the zero correction (the driver's own actions); from scratch.
# demo-rl finetune --vehicle car --out runs/car_residual_kl --steps 40000000 --seed 0 --max-minutes 55 \
#   --config models/residual/car_kl.yaml --curriculum pipelines/curricula/car.yaml
vehicle: car
residual: {base: heuristic, scale: 0.5}
ppo: {log_std_init: -2.3}   # std 0.1: exploration noise 0.05 on the driver's actions
regulariser: {kind: kl, strength: 0.5, fade_steps: 1000000000}   # never fades
warmup: {rollouts: 5}       # value-only updates while the correction is still ~0
stall_timeout_s: 30.0       # the driver itself stalls 5 of 60 times at 8 s (stall_probe.py)
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
