"""Near-time-optimal reference trajectories per map, solved with CasADi/IPOPT and re-simulated in the env.

* :mod:`~demo_rl.reference.build`: :func:`~demo_rl.reference.build.reference_for` (cached) and
  :func:`~demo_rl.reference.build.build_reference`: warm start, solve, tracking, fallback;
* :mod:`~demo_rl.reference.drone_ocp`, :mod:`~demo_rl.reference.car_ocp`: the two optimal control problems;
* :mod:`~demo_rl.reference.cells`: convex free-space cells along a route (the drone's constraints);
* :mod:`~demo_rl.reference.tracker`: the tracking controllers and the ``reference`` agent;
* :mod:`~demo_rl.reference.cache`, :mod:`~demo_rl.reference.model`: the on-disk cache and what it holds.

CasADi is imported only when a problem is solved.
"""
