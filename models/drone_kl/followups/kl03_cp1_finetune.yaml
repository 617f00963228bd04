vehicle: drone
warmup: {rollouts: 10}
regulariser: {kind: kl, strength: 0.3, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 500000
eval_episodes: 20
eval_difficulty: 1.0
collision_penalty: 1.0
