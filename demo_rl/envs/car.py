"""``demo_rl/CarMaze-v0``: the car in the maze."""

from __future__ import annotations

import math
from typing import ClassVar

from demo_rl.envs.base import MazeEnv
from demo_rl.envs.lidar import car_ray_angles
from demo_rl.envs.physics import CarDynamics
from demo_rl.maps.model import MazeMap
from demo_rl.vehicles import CarSpec


class CarMazeEnv(MazeEnv):
    """Drive a car through an obstacle maze along the planned checkpoints, as fast as possible.

    ## Description
    A top-down car (4.0 × 1.8 m, 1200 kg, rear-wheel drive, front steering, tyre grip that saturates so that
    the car can drift; see :class:`demo_rl.envs.physics.CarDynamics` and :class:`demo_rl.vehicles.CarSpec`)
    starts at the map's start pose. A visibility-graph planner computes the shortest path to the goal that keeps
    1.6 m from obstacles; the path is cut into checkpoints at most ``checkpoint_spacing`` apart. The maze is a
    built-in map (``map="A"``…``"E"``), a JSON map file, or a new random map at every reset (``map=None``).

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: ``[throttle, steering]``. Throttle 1 is full drive forward; negative values
    brake while the car rolls forward and then reverse. Steering -1 is full left, 1 full right (±31.5° at the
    wheels). Out-of-range values are clipped; NaN or infinite actions raise :class:`~demo_rl.errors.InvalidAction`.

    ## Observation Space
    ``Box(22,)`` float32 (23 with the standstill clock), fixed scaling (no running normalisation):

    | index | content | scaling |
    |---|---|---|
    | 0–7 | next 4 checkpoints, (x forward, y left) relative to the car | / 25 m, clipped to ±4 |
    | 8 | forward velocity | / 20 m/s, clipped to ±2 |
    | 9 | lateral velocity (left positive): drift | / 20 m/s, clipped to ±2 |
    | 10–18 | 9 front lidar rays at -90°…+90° (20° apart; 0° forward, CCW) | distance / 30 m |
    | 19–21 | 3 back lidar rays at 150°, 180°, 210° | distance / 30 m |

    Once fewer than 4 checkpoints remain the goal fills the remaining slots. ``env.observation_layout`` gives
    the same table in code. With ``observation={"standstill_time": True}`` one more slot, last, holds how
    long the car has been standing still (speed below 0.5 m/s), / ``standstill_scale`` (4 s), clipped to 1; with
    ``standstill_hold`` > 0, moving for less than that long (a bounce off a wall) does not restart it.

    ## Rewards
    +1 for every checkpoint passed within the observed window (coming within ``checkpoint_radius``), plus one
    for every checkpoint skipped before it; the last checkpoint is the goal, passed only by reaching the goal
    radius, which pays the remaining ones; -0.1 per simulated second (-0.005 per step); -3 per crash (a crash is
    the car starting to touch a wall or obstacle). With ``progress_reward`` k > 0, also k per metre by which the
    remaining planned path got shorter (potential-based shaping; off by default, the paper's reward). With
    ``stall_timeout_s`` > 0, -``stall_penalty`` when the episode ends for stalling. ``env.reward_terms`` holds
    the last step's reward by term.

    ## Starting State
    At the map's start pose, at rest. Random maps start facing the path when easy and in a random direction when
    hard (the heading deviates by up to ``difficulty·π``).

    ## Episode End
    Terminated when the car's centre is within the goal radius (2.5 m by default). Truncated at 150 s of
    simulated time (3000 steps), the competition's "did not finish" time. With ``stall_timeout_s`` > 0 (off by
    default; fine-tuning turns it on), also terminated, with ``info["stalled"]``, after that many seconds without
    passing a checkpoint.

    ## Arguments
    ``gymnasium.make("demo_rl/CarMaze-v0", map=None, difficulty=0.5, render_mode=None, **config)`` where the
    keyword arguments are fields of :class:`~demo_rl.envs.config.MazeEnvConfig` (unknown ones raise
    :class:`~demo_rl.errors.ConfigError`): ``n_checkpoints``, ``checkpoint_spacing``, ``checkpoint_radius``,
    ``time_penalty``, ``progress_reward``, ``stall_timeout_s``, ``stall_penalty``, ``time_limit_s``,
    ``unexpected_obstacles``, ``observation`` (a mapping of :class:`~demo_rl.envs.config.ObservationConfig`
    fields: ``lidar``, ``standstill_time``, ``standstill_hold``, ``standstill_scale``), ``generator``.
    ``reset(options={"difficulty": .., "map": .., "unexpected_obstacles": ..})`` changes the task.

    ## Info
    ``time_s``, ``checkpoints_passed``, ``checkpoints_total``, ``collisions``, ``success`` (also as SB3's
    ``is_success``), ``stalled``, ``path_length_m`` (distance driven), ``map``.

    ## Version History
    * v0: initial version.
    """

    vehicle: ClassVar[str] = "car"
    ray_angles = car_ray_angles()
    vehicle_spec: CarSpec = CarSpec()

    def _make_vehicle(self, m: MazeMap) -> None:
        assert self.world is not None
        self.dynamics = CarDynamics(self.world, self.vehicle_spec, m.start.x, m.start.y, m.start.heading)

    def _frame(self) -> tuple[float, float]:
        a = float(self.world_body.angle)
        return math.cos(a), math.sin(a)
