"""Benchmarks (speed), run with ``demo-rl bench ...``; results are recorded in the README."""
