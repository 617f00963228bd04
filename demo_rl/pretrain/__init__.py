"""Pretraining from demonstrations (the ``imitation`` package) on the very PPO policy that ``demo-rl finetune``
continues: methods registered in :mod:`demo_rl.pretrain.methods` on the base of :mod:`demo_rl.pretrain.base`, run
by :func:`demo_rl.pretrain.run.pretrain`."""
