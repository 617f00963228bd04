vehicle: drone
collision_penalty: 5.0
warmup: {rollouts: 10}
regulariser: {kind: bc, strength: 0.1, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 500000
eval_episodes: 20
eval_difficulty: 1.0
