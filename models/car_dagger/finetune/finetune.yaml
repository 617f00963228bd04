vehicle: car
ppo: {net_arch: [256, 256]}
regulariser: {kind: bc, strength: 0.5, fade_steps: 3000000}
checkpoint_every: 250000
eval_every: 500000
eval_episodes: 20
eval_difficulty: 1.0
