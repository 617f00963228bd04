# Residual PPO with a KL pull toward the zero correction (the driver's own actions); from scratch.
# demo-rl finetune --vehicle drone --out runs/drone_residual_kl --steps 40000000 --seed 0 --max-minutes 55 \
#   --config models/residual/drone_kl.yaml --curriculum pipelines/curricula/drone.yaml
vehicle: drone
residual: {base: heuristic, scale: 0.5}
ppo: {log_std_init: -2.3}   # std 0.1: exploration noise 0.05 on the driver's actions
regulariser: {kind: kl, strength: 0.5, fade_steps: 1000000000}   # never fades
warmup: {rollouts: 5}
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
