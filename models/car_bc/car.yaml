progress_reward: 0.3
stall_timeout_s: 8.0
stall_penalty: 5.0
regulariser: {kind: bc, strength: 0.3, fade_steps: 3000000}
eval_every: 1000000
eval_episodes: 20
eval_difficulty: 1.0
