"""The maze-driving task shared by both vehicles: maps, planning, checkpoints, rewards and observations.

The vehicles' envs are :class:`~demo_rl.envs.car.CarMazeEnv` (``demo_rl/CarMaze-v0``) and
:class:`~demo_rl.envs.drone.DroneMazeEnv` (``demo_rl/DroneMaze-v0``); their docstrings document the task.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from demo_rl.envs.config import (
    CHECKPOINT_CLIP,
    CHECKPOINT_SCALE,
    CONTROL_DT,
    CRASH_PENALTY,
    LIDAR_RANGE,
    RANDOM_MAP_SEEDS,
    STANDSTILL_SPEED,
    SUBSTEPS,
    VELOCITY_CLIP,
    VELOCITY_SCALE,
    MazeEnvConfig,
    StandstillClock,
)
from demo_rl.envs.kernels import advance_checkpoints, write_obs
from demo_rl.envs.lidar import cast_rays
from demo_rl.envs.mapcache import MapCache
from demo_rl.envs.physics import CarDynamics, DroneDynamics, World, arena_polygon
from demo_rl.envs.reward import RewardTerms
from demo_rl.errors import ConfigError, InvalidAction, PlanningError
from demo_rl.geometry import FloatArray
from demo_rl.layout import ObsField
from demo_rl.maps.builtin import resolve_map
from demo_rl.maps.generator import GeneratorConfig, generate_map_and_plan
from demo_rl.maps.model import MazeMap
from demo_rl.planning.planner import ObstacleArrays, Plan, densify, plan_between, plan_path
from demo_rl.vehicles import CarSpec, DroneSpec


class MazeEnv(gym.Env[np.ndarray, np.ndarray]):
    """Shared machinery of the car and drone maze tasks (see the subclasses for the documentation)."""

    metadata = {  # noqa: RUF012 - gymnasium.Env declares it as a plain attribute
        "render_modes": ["rgb_array"],
        "render_fps": round(1 / CONTROL_DT),
    }
    vehicle: ClassVar[str] = ""
    map_cache: MapCache | None = None
    """Where resets look up generated maps and plans (:mod:`demo_rl.envs.mapcache`); None: generate and plan
    (the batched evaluator hands its envs one)."""
    ray_angles: FloatArray
    vehicle_spec: CarSpec | DroneSpec
    dynamics: CarDynamics | DroneDynamics

    def __init__(
        self,
        map: str | Path | MazeMap | None = None,
        difficulty: float = 0.5,
        render_mode: str | None = None,
        config: MazeEnvConfig | None = None,
        **overrides: Any,
    ) -> None:
        base = config if config is not None else MazeEnvConfig(difficulty=float(difficulty))
        if overrides:
            from demo_rl.config import replace_from_dict

            base = replace_from_dict(base, overrides, where=f"{type(self).__name__} keyword arguments")
        self.config = base
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self._map_spec: str | Path | MazeMap | None = map
        self._fixed_map: MazeMap | None = resolve_map(map) if map is not None else None
        self._plan_cache: dict[str, tuple[Plan, FloatArray]] = {}
        self.reward_terms = RewardTerms()
        """The last step's reward by term."""
        self.control_dt = CONTROL_DT
        self.crash_penalty = CRASH_PENALTY[self.vehicle]
        self.observation_layout = self._layout()
        dim = self.observation_layout[-1].stop
        low, high = self._obs_bounds(dim)
        self.observation_space = spaces.Box(low=low, high=high, shape=(dim,), dtype=np.float32)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)
        self._obs = np.zeros(dim, dtype=np.float32)
        o = self.config.observation
        self._clock = StandstillClock(self.control_dt, o.standstill_hold, o.standstill_scale)
        self._lidar = np.zeros(len(self.ray_angles), dtype=np.float64)
        self.maze_map: MazeMap | None = None
        self.world: World | None = None

    # ----------------------------------------------------------------------------------------------- layout
    def _layout(self) -> tuple[ObsField, ...]:
        n = self.config.n_checkpoints
        fields = [
            ObsField(
                "checkpoints",
                0,
                2 * n,
                CHECKPOINT_SCALE,
                f"next {n} checkpoints (x, y) relative to the vehicle in its frame, /{CHECKPOINT_SCALE:g} m, "
                f"clipped to ±{CHECKPOINT_CLIP:g}; the goal repeats once fewer remain",
            ),
            ObsField(
                "velocity",
                2 * n,
                2 * n + 2,
                VELOCITY_SCALE,
                f"(forward, lateral-left) velocity in the vehicle frame, /{VELOCITY_SCALE:g} m/s, "
                f"clipped to ±{VELOCITY_CLIP:g}",
            ),
            ObsField(
                "lidar",
                2 * n + 2,
                2 * n + 2 + len(self.ray_angles),
                LIDAR_RANGE,
                f"distance to the nearest obstacle along each ray / {LIDAR_RANGE:g} m, in [0, 1]",
            ),
        ]
        fields += self._extra_fields(fields[-1].stop)
        if self.config.observation.standstill_time:
            start = fields[-1].stop
            scale, hold = self.config.observation.standstill_scale, self.config.observation.standstill_hold
            bumps = f", moving for less than {hold:g} s does not count" if hold else ""
            desc = (
                f"seconds standing still (speed < {STANDSTILL_SPEED:g} m/s{bumps}) / {scale:g}, clipped to 1 "
                "(0 after a reset)"
            )
            fields.append(ObsField("standstill_time", start, start + 1, scale, desc))
        return tuple(fields)

    def _extra_fields(self, start: int) -> list[ObsField]:
        """Observation fields the vehicle's env adds after the lidar, from index ``start`` (:meth:`_observe_extra`
        fills them)."""
        return []

    def _obs_bounds(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        low = np.zeros(dim, dtype=np.float32)
        high = np.zeros(dim, dtype=np.float32)
        for f in self.observation_layout:
            if f.name == "checkpoints":
                low[f.start : f.stop], high[f.start : f.stop] = -CHECKPOINT_CLIP, CHECKPOINT_CLIP
            elif f.name == "velocity":
                low[f.start : f.stop], high[f.start : f.stop] = -VELOCITY_CLIP, VELOCITY_CLIP
            else:
                low[f.start : f.stop], high[f.start : f.stop] = 0.0, 1.0
        return low, high

    # ------------------------------------------------------------------------------------------- properties
    @property
    def env_config(self) -> dict[str, Any]:
        """The env's keyword arguments as JSON-ready values (for run and demo metadata)."""
        spec = self._map_spec
        return {
            "map": spec.name if isinstance(spec, MazeMap) else (None if spec is None else str(spec)),
            "difficulty": self.config.difficulty,
            "config": _jsonable(asdict(self.config)),
        }

    @property
    def sim_time(self) -> float:
        """Simulated seconds since reset."""
        return self._steps * self.control_dt

    # ---------------------------------------------------------------------------------------------- episode
    def set_task(
        self,
        *,
        difficulty: float | None = None,
        map: str | Path | MazeMap | str | None = "keep",
        unexpected_obstacles: int | None = None,
        generator: GeneratorConfig | None = None,
    ) -> None:
        """Change the task for the next reset (used by curricula): difficulty, map, unexpected obstacles."""
        kw: dict[str, Any] = {}
        if difficulty is not None:
            kw["difficulty"] = float(difficulty)
        if unexpected_obstacles is not None:
            kw["unexpected_obstacles"] = int(unexpected_obstacles)
        if generator is not None:
            kw["generator"] = generator
        if kw:
            self.config = _replace(self.config, **kw)
        if not (isinstance(map, str) and map == "keep"):
            self._map_spec = map
            self._fixed_map = resolve_map(map) if map is not None else None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode on the fixed map or on a new random map drawn from ``np_random``.

        ``options`` may hold ``difficulty``, ``map`` and ``unexpected_obstacles`` (see :meth:`set_task`).
        """
        super().reset(seed=seed)
        if options:
            unknown = set(options) - {"difficulty", "map", "unexpected_obstacles"}
            if unknown:
                raise ConfigError(f"unknown reset option {sorted(unknown)[0]!r}")
            self.set_task(
                difficulty=options.get("difficulty"),
                map=options.get("map", "keep"),
                unexpected_obstacles=options.get("unexpected_obstacles"),
            )
        rng = self.np_random
        if self._fixed_map is not None:
            m = self._fixed_map
            plan, checkpoints = self._plan(m)
        else:
            draw = (int(rng.integers(0, RANDOM_MAP_SEEDS)), self.config.difficulty, self.vehicle, self.config.generator)
            m, plan = self.map_cache.generated(*draw) if self.map_cache is not None else generate_map_and_plan(*draw)
            checkpoints = densify(plan.waypoints, self.config.checkpoint_spacing)
        self.maze_map = m
        self.plan = plan
        self.checkpoints = checkpoints
        self.unexpected = self._place_unexpected(m, plan, rng) if self.config.unexpected_obstacles else ()
        self.world = World(m, self.unexpected)
        border = arena_polygon(m)
        self._arrays = ObstacleArrays.from_polygons([border[::-1].copy(), *m.obstacles, *self.unexpected])
        self._make_vehicle(m)
        self._steps = 0
        self._next_cp = 0
        self._crashes = 0
        self._path_length = 0.0
        self._success = False
        self._stalled = False
        self._progress_step = 0
        self._stall_steps = (
            max(1, round(self.config.stall_timeout_s / self.control_dt)) if self.config.stall_timeout_s else 0
        )
        px, py = self.world_body.position
        self._pos = (px, py)
        self._goal = (float(m.goal[0]), float(m.goal[1]))
        self._goal_r2 = float(m.goal_radius) ** 2
        seg = np.hypot(*np.diff(self.checkpoints, axis=0).T)
        self._tail = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]]).tolist()
        self._remaining = self._remaining_path(self._pos)
        self._clock.reset()
        obs = self._observe()
        return obs, self._info()

    def _plan(self, m: MazeMap) -> tuple[Plan, FloatArray]:
        """The plan and checkpoints of ``m``: from the map cache when the env has one, else from the env's own."""
        clearance = self.vehicle_spec.planning_clearance
        key = m.fingerprint() if self.map_cache is None else ""
        hit = self._plan_cache.get(key) if self.map_cache is None else None
        if hit is not None:
            return hit
        try:
            plan = self.map_cache.plan(m, clearance) if self.map_cache is not None else plan_path(m, clearance)
        except PlanningError as exc:
            raise PlanningError(
                f"{self._map_source(m)}: the goal is unreachable for the {self.vehicle}: {exc}"
            ) from None
        hit = (plan, densify(plan.waypoints, self.config.checkpoint_spacing))
        if self.map_cache is None:
            if len(self._plan_cache) > 64:
                self._plan_cache.clear()
            self._plan_cache[key] = hit
        return hit

    def _map_source(self, m: MazeMap) -> str:
        """The map's file (or built-in name) when the env was given one, else ``map 'NAME'``: for messages."""
        spec = self._map_spec
        if isinstance(spec, str | Path) and not str(spec).lstrip().startswith("{") and m.name != "random":
            return str(spec)
        return f"map {m.name!r}"

    def _place_unexpected(self, m: MazeMap, plan: Plan, rng: np.random.Generator) -> tuple[FloatArray, ...]:
        """Boxes dropped on the planned path, away from start and goal, keeping the map solvable."""
        pts = densify(plan.waypoints, 1.0)
        s, g = m.start_xy, m.goal_xy
        ok = (np.linalg.norm(pts - s, axis=1) > 12.0) & (np.linalg.norm(pts - g, axis=1) > 8.0)
        pts = pts[ok]
        placed: list[FloatArray] = []
        if len(pts) == 0:
            return ()
        for _ in range(self.config.unexpected_obstacles):
            for _attempt in range(20):
                c = pts[int(rng.integers(0, len(pts)))] + rng.normal(0.0, 1.0, size=2)
                hw, hh = rng.uniform(0.75, 1.75, size=2)
                box = np.array(
                    [
                        [c[0] - hw, c[1] - hh],
                        [c[0] + hw, c[1] - hh],
                        [c[0] + hw, c[1] + hh],
                        [c[0] - hw, c[1] + hh],
                    ]
                )
                try:
                    plan_between(s, g, m.size, [*m.obstacles, *placed, box], self.vehicle_spec.planning_clearance)
                except PlanningError:
                    continue
                placed.append(box)
                break
        return tuple(placed)

    def _make_vehicle(self, m: MazeMap) -> None:
        raise NotImplementedError

    @property
    def world_body(self) -> Any:
        """The vehicle's pymunk body."""
        return self.dynamics.body

    # ------------------------------------------------------------------------------------------------- step
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance the simulation by :data:`CONTROL_DT` seconds."""
        if self.world is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        a0, a1 = _action_pair(action)
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise InvalidAction(f"action must be 2 finite numbers in [-1, 1], got [{a0}, {a1}]")
        a = (min(1.0, max(-1.0, a0)), min(1.0, max(-1.0, a1)))
        contacts = self.world.contacts
        crashes_before = contacts.crashes
        dt = self.control_dt / SUBSTEPS
        for _ in range(SUBSTEPS):
            self.dynamics.apply(a, dt)
            self.world.step(dt)
        new_crashes = contacts.crashes - crashes_before
        self._on_crashes(new_crashes)
        self._crashes += new_crashes
        self._steps += 1
        prev = self._pos
        px, py = self.world_body.position
        pos = (px, py)
        self._pos = pos
        self._path_length += math.hypot(px - prev[0], py - prev[1])

        crash = self.crash_penalty * new_crashes
        terms = RewardTerms(time=-self.config.time_penalty * self.control_dt, crash=-crash)
        reward = terms.time - crash
        passed = self._advance_checkpoints(prev, pos)
        reward += passed
        terms.checkpoints = passed
        if passed:
            self._progress_step = self._steps
        terminated = False
        gx, gy = self._goal
        if (px - gx) ** 2 + (py - gy) ** 2 <= self._goal_r2:
            reward += len(self.checkpoints) - self._next_cp
            terms.checkpoints += len(self.checkpoints) - self._next_cp
            self._next_cp = len(self.checkpoints)
            self._success = True
            terminated = True
        if self.config.progress_reward:
            remaining = 0.0 if terminated else self._remaining_path(pos)
            terms.shaping = self.config.progress_reward * (self._remaining - remaining)
            reward += terms.shaping
            self._remaining = remaining
        if self._stall_steps and not terminated and self._steps - self._progress_step >= self._stall_steps:
            reward -= self.config.stall_penalty
            terms.stall = -self.config.stall_penalty
            self._stalled = True
            terminated = True
        self.reward_terms = terms
        truncated = (not terminated) and self.sim_time >= self.config.time_limit_s - 1e-9
        obs = self._observe(advance_clock=True)
        return obs, float(reward), terminated, truncated, self._info()

    @property
    def next_checkpoint_index(self) -> int:
        """Index into ``checkpoints`` of the next one to pass (``len(checkpoints)`` once the goal is reached)."""
        return int(self._next_cp)

    def _on_crashes(self, n: int) -> None:
        pass

    def _remaining_path(self, pos: tuple[float, float]) -> float:
        """Metres from ``pos`` to the next checkpoint, then along the checkpoints to the goal."""
        i = min(self._next_cp, len(self.checkpoints) - 1)
        cx, cy = self.checkpoints[i]
        return math.hypot(float(cx) - pos[0], float(cy) - pos[1]) + self._tail[i]

    def _advance_checkpoints(self, prev: tuple[float, float], pos: tuple[float, float]) -> int:
        """Mark checkpoints in the observed window whose radius the step's motion segment touched."""
        new_next = advance_checkpoints(
            self.checkpoints,
            self._next_cp,
            self.config.n_checkpoints,
            self.config.checkpoint_radius,
            prev[0],
            prev[1],
            pos[0],
            pos[1],
        )
        gained = new_next - self._next_cp
        self._next_cp = new_next
        return gained

    # ---------------------------------------------------------------------------------------- observations
    def _frame(self) -> tuple[float, float]:
        """(cos, sin) of the observation frame's rotation."""
        raise NotImplementedError

    def _observe(self, advance_clock: bool = False) -> np.ndarray:
        """The observation of the current state; ``advance_clock`` after a step (the standstill count moves on)."""
        obs = self._obs
        n = self.config.n_checkpoints
        c, s = self._frame()
        vx, vy = self.world_body.velocity
        write_obs(
            obs,
            self.checkpoints,
            self._next_cp,
            n,
            self._pos[0],
            self._pos[1],
            c,
            s,
            vx,
            vy,
            CHECKPOINT_SCALE,
            CHECKPOINT_CLIP,
            VELOCITY_SCALE,
            VELOCITY_CLIP,
        )
        nl = len(self.ray_angles)
        if self.config.observation.lidar:
            self._cast(self._lidar)
            obs[2 * n + 2 : 2 * n + 2 + nl] = self._lidar * (1.0 / LIDAR_RANGE)
        self._observe_extra(obs, 2 * n + 2 + nl)
        if self.config.observation.standstill_time:
            if advance_clock:
                self._clock.advance(obs[2 * n : 2 * n + 2])
            obs[-1] = self._clock.value
        return obs.copy()

    def _cast(self, out: FloatArray) -> None:
        a = self._arrays
        x, y = self.world_body.position
        cast_rays(
            x,
            y,
            self._ray_heading(),
            self.ray_angles,
            LIDAR_RANGE,
            a.edge_a,
            a.edge_b,
            a.poly_start,
            a.poly_box,
            out,
        )

    def lidar_distances(self) -> FloatArray:
        """The current lidar distances (m), whether or not they are in the observation."""
        out = np.empty(len(self.ray_angles))
        self._cast(out)
        return out

    def _ray_heading(self) -> float:
        return float(self.world_body.angle)

    def _observe_extra(self, obs: np.ndarray, start: int) -> None:
        pass

    def _info(self) -> dict[str, Any]:
        return {
            "time_s": round(self.sim_time, 6),
            "checkpoints_passed": int(self._next_cp),
            "checkpoints_total": len(self.checkpoints),
            "collisions": int(self._crashes),
            "success": bool(self._success),
            "is_success": bool(self._success),
            "stalled": bool(self._stalled),
            "path_length_m": float(self._path_length),
            "map": self.maze_map.name if self.maze_map else "",
        }

    def vehicle_state(self) -> dict[str, float]:
        """Position (m), heading (rad), speed and body-frame velocity (m/s) of the vehicle."""
        b = self.world_body
        vx, vy = b.velocity
        c, s = math.cos(b.angle), math.sin(b.angle)
        return {
            "x": float(b.position[0]),
            "y": float(b.position[1]),
            "heading": float(b.angle),
            "speed": float(math.hypot(vx, vy)),
            "v_forward": float(vx * c + vy * s),
            "v_lateral": float(-vx * s + vy * c),
            "angular_velocity": float(b.angular_velocity),
        }

    # ----------------------------------------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """A top-down RGB picture of the maze, the checkpoints and the vehicle (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            return None
        from demo_rl.envs.rendering import render_frame

        return render_frame(self)

    def close(self) -> None:
        """Release the physics world."""
        self.world = None


def _action_pair(action: Any) -> tuple[float, float]:
    """The two numbers of an action: an array or sequence of 2 reals (bools, ints, floats of any width).

    Raises:
        InvalidAction: for anything else (a wrong shape; strings, complex numbers, ``None``, dates, which numpy
            would convert or reject by a ValueError; an integer beyond float's range, an OverflowError found by
            the action fuzzer; ragged sequences).
    """
    try:
        arr = np.asarray(action)
        kind = arr.dtype.kind
        if kind == "O" and all(isinstance(v, (int, float, np.integer, np.floating)) for v in arr.flat):
            arr, kind = np.array([float(v) for v in arr.flat]), "f"
        if kind in "biuf" and arr.size == 2:
            a0, a1 = arr.reshape(2).astype(np.float64)
            return float(a0), float(a1)
    except (ValueError, TypeError, OverflowError):
        pass
    raise InvalidAction(f"action must be 2 finite numbers in [-1, 1], got {_short_repr(action)}")


def _short_repr(value: Any) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 120 else text[:117] + "..."


def _replace(cfg: MazeEnvConfig, **kw: Any) -> MazeEnvConfig:
    import dataclasses

    return dataclasses.replace(cfg, **kw)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x
