"""Pretraining from demonstrations: behaviour cloning and GAIL (the ``imitation`` package) on the very
PPO policy that ``demo-rl finetune`` continues."""
