# Drone, step 2 of 2: PPO from the DAgger clone, with a KL pull toward it that never fades.
#   demo-rl finetune --vehicle drone --init runs/drone_dagger --out runs/drone_ppo --steps 40000000 --seed 0 \
#     --max-minutes 40 --config pipelines/recipes/drone/2-finetune.yaml \
#     --curriculum pipelines/recipes/drone/2-curriculum.yaml
#   cp runs/drone_ppo/checkpoints/step_1501184.zip models/drone.zip    # the chosen checkpoint, 1,501,184 steps
# Was models/drone_kl/finetune.yaml before the consolidation (git history); the original run: code of c998d0c,
# 3.24M steps in its 40 minutes.
vehicle: drone
warmup: {rollouts: 10}
regulariser: {kind: kl, strength: 1.0, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 500000
eval_episodes: 20
eval_difficulty: 1.0
