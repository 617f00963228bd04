# Car baseline: pure self-training (the paper's method), PPO from scratch with today's fine-tuning defaults (the
# training envs' task: progress reward 0.3, the 8 s stall limit; the standstill clock; 16 × 128-step rollouts;
# the default curriculum, pipelines/curricula/car.yaml), a checkpoint every 1M steps and a learning curve on 20
# held-out maps every 2M. One run in three sessions, 117 min of training in all (the first
# session on code 70ed7d0, the two resumes on dd75e6d, whose maps are bitwise the same; today's tree
# resolves this file to the same config.json):
#   demo-rl finetune --vehicle car --out runs/car_ppo_baseline --steps 40000000 --seed 0 --max-minutes 55 \
#     --config pipelines/recipes/baselines/car_ppo.yaml
#   demo-rl finetune --vehicle car --out runs/car_ppo_baseline --resume --steps 40000000 --max-minutes 62
#   demo-rl finetune --vehicle car --out runs/car_ppo_baseline --resume --steps 40000000 --max-minutes 117
# (--max-minutes counts the run's total training time; the sessions stopped at 6,039,568, 7,321,632 and
# 19,320,880 steps here.) The checkpoint chosen on validation maps (A–C, then val50) is step 10,000,416; it is
# finalised as a model (weights and card, a fresh optimiser state) by resuming a folder that holds only the run's
# settings and that checkpoint to its own step count, which trains nothing:
#   mkdir -p runs/car_ppo_10000416/checkpoints && cp runs/car_ppo_baseline/config.json runs/car_ppo_10000416/
#   cp runs/car_ppo_baseline/checkpoints/step_10000416.* runs/car_ppo_10000416/checkpoints/
#   demo-rl finetune --vehicle car --out runs/car_ppo_10000416 --resume --steps 10000416
#   cp runs/car_ppo_10000416/model.zip models/baselines/car_ppo.zip
# A time stop drops its rollout in progress, so where the sessions stop (the machine's speed) shapes every later
# step: a rerun repeats this run's checkpoints up to the first stop, and gives an equally valid run after it.
vehicle: car
checkpoint_every: 1000000
eval_every: 2000000
eval_episodes: 20
