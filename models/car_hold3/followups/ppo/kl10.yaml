vehicle: car
ppo: {net_arch: [512, 512, 512], activation: relu, action_head: mixture, mixture_components: 3}
standstill_time: true
standstill_hold: 0.5
standstill_scale: 8.0
init_std: 0.05
stall_timeout_s: 30.0
warmup: {rollouts: 10}
regulariser: {kind: kl, strength: 1.0, fade_steps: 1000000000}
checkpoint_every: 250000
eval_every: 250000
eval_episodes: 20
eval_difficulty: 1.0
