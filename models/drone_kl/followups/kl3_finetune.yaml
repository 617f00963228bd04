vehicle: drone
warmup: {rollouts: 10}
regulariser: {kind: kl, strength: 3.0, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 500000
eval_episodes: 20
eval_difficulty: 1.0
