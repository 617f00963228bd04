# Car, step 3 of 3: PPO from the distilled network, with a KL pull toward it that never fades.
#   demo-rl finetune --vehicle car --init runs/car_distil --out runs/car_ppo --steps 40000000 --seed 0 \
#     --max-minutes 35 --config pipelines/recipes/car/3-finetune.yaml \
#     --curriculum pipelines/recipes/car/3-curriculum.yaml
#   cp runs/car_ppo/checkpoints/step_1001472.zip models/car.zip    # the chosen checkpoint, 1,001,472 steps
# init_std 0.05 and the 30 s stall limit keep the clone's own driving in PPO's rollouts.
# Was models/car_hold3/followups/ppo/kl03.yaml before the consolidation (git history); the original run: code of
# 918fe16, 1.06M steps in its 35 minutes.
vehicle: car
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
observation: {standstill_time: true, standstill_hold: 0.5, standstill_scale: 8.0}
init_std: 0.05
env: {stall_timeout_s: 30.0}
warmup: {rollouts: 10}
regulariser: {kind: kl, strength: 0.3, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
