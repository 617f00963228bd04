"""Ablation pipelines: expand arms × seeds into cells, run them locally or on Ray, analyse and report."""
