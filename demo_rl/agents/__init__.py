"""Agents: what drives an env, and the one batched evaluator that runs every evaluation of demo-rl.

:mod:`demo_rl.agents.spec` says which episodes an evaluation runs (maps, seeds, time limit, stall rule);
:mod:`demo_rl.agents.evaluator` runs them side by side; :mod:`demo_rl.agents.batched` turns an agent into one
that acts for a batch of envs (learnt models in one exact forward pass, drivers one env at a time).
"""
