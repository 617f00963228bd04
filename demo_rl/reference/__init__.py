"""Near-time-optimal reference trajectories per map (CasADi/IPOPT), re-simulated in the env."""
