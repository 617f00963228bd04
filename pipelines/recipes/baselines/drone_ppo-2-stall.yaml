# Drone baseline, run 2 of 2: run 1's model (drone_ppo-1-scratch.yaml) trained on with the progress reward and
# the stall limit, under the default curriculum (pipelines/curricula/drone.yaml).
#   demo-rl finetune --vehicle drone --init runs/drone_ppo_1 --out runs/drone_ppo_2 --steps 40000000 --seed 1 \
#     --max-minutes 70 --config pipelines/recipes/baselines/drone_ppo-2-stall.yaml
#   cp runs/drone_ppo_2/checkpoints/step_5001216.zip models/baselines/drone_ppo.zip   # chosen, 5,001,216 steps
# Was models/drone/drone.yaml before the consolidation (git history); the original run: code of 4ad0844 with the
# env's stall limit of 6bf0b43, 9.04M steps in its 70 minutes.
vehicle: drone
env: {progress_reward: 0.3, stall_timeout_s: 8.0, stall_penalty: 5.0}
ppo: {n_steps: 256, batch_size: 1024, n_epochs: 5}
eval_every: 1000000
eval_episodes: 20
eval_difficulty: 1.0
