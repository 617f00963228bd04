vehicle: drone
progress_reward: 0.3
stall_timeout_s: 8.0
stall_penalty: 5.0
ppo: {n_steps: 256, batch_size: 1024, n_epochs: 5}
eval_every: 1000000
eval_episodes: 20
eval_difficulty: 1.0
