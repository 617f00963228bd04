vehicle: car
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture}
standstill_time: true
warmup: {rollouts: 10}
regulariser: {kind: kl, strength: 1.0, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
