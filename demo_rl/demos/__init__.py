"""Scripted demonstrations: the named agents (heuristic drivers, human model, reference tracker) drive episodes and
write them as demo files in the browser recorder's HDF5 format (:mod:`demo_rl.demos.generate`,
``demo-rl demos generate``).

It sits above both what it drives (:mod:`demo_rl.agents`) and what it writes (:mod:`demo_rl.data`), so neither
imports the other.
"""
