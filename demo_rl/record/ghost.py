"""``watch``'s comparisons: a translucent ghost of another agent on the same map, and the heuristic's time there.

:class:`Ghost` drives a second env in lockstep with the watched one: reset with the same map and seed, one
step per step of the watched agent, drawn as a translucent body (``/ghost``) in the shared scene, so a viewer
sees where the watched agent loses time. It stops where its episode ends.

:class:`ReferenceTimes` runs the heuristic driver on every map the session shows, in a background thread with
its own env, and keeps its time per map, for the HUD's "against the heuristic".
"""

from __future__ import annotations

import dataclasses
import logging
import math
import queue
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from demo_rl.record.scene import CAR_HEIGHT, DRONE_HEIGHT, _quat_z, extrude

logger = logging.getLogger(__name__)

GHOST_COLOR = (150, 60, 200)
GHOST_OPACITY = 0.4
SEARCH_AHEAD = 12
"""Path segments :class:`PathProgress` looks ahead of the last matched one (it never jumps to a far lane)."""


class PathProgress:
    """How far along the planned path (start, then the checkpoints) a vehicle is, tracked step by step.

    The env counts checkpoints only in order, which a driver cutting a corner (the heuristic) stops advancing;
    the projection on the path does not. The search stays near the last matched segment, so a lane next to
    the current one (a hairpin) is never taken for it.
    """

    def __init__(self, points: np.ndarray) -> None:
        """Track along ``points`` ``(N, 2)`` (m)."""
        self._a = np.asarray(points, dtype=np.float64)[:-1]
        self._d = np.diff(np.asarray(points, dtype=np.float64), axis=0)
        lengths = np.hypot(self._d[:, 0], self._d[:, 1])
        self._len2 = np.maximum(lengths**2, 1e-12)
        self._cum = np.concatenate([[0.0], np.cumsum(lengths)])
        self._i = 0

    def update(self, x: float, y: float) -> float:
        """The metres along the path of the point nearest to ``(x, y)`` near the last match."""
        if not len(self._a):
            return 0.0
        lo, hi = max(0, self._i - 1), min(len(self._a), self._i + SEARCH_AHEAD)
        a, d = self._a[lo:hi], self._d[lo:hi]
        t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / self._len2[lo:hi], 0.0, 1.0)
        dist2 = (a[:, 0] + t * d[:, 0] - x) ** 2 + (a[:, 1] + t * d[:, 1] - y) ** 2
        k = int(np.argmin(dist2))
        self._i = lo + k
        return float(self._cum[self._i] + t[k] * (self._cum[self._i + 1] - self._cum[self._i]))


def path_points(env: Any) -> np.ndarray:
    """The planned path of an env just reset: its start, then its checkpoints."""
    m = env.maze_map
    return np.vstack([[m.start.x, m.start.y], np.asarray(env.checkpoints, dtype=np.float64).reshape(-1, 2)])


class Ghost:
    """Another agent on the watched map, stepped in lockstep and drawn translucent."""

    def __init__(self, env: Any, agent: Any, label: str) -> None:
        """Take over a second env of the watched vehicle and the agent that drives it.

        Args:
            env: A ``gymnasium.make`` env of the same vehicle (closed by :meth:`close`).
            agent: Its driver (``reset(env)``, ``act(obs, env)``).
            label: The agent's name, for the HUD.
        """
        self.env = env
        self.u: Any = env.unwrapped
        self.agent = agent
        self.label = label
        self.server: viser.ViserServer | None = None
        """The viser server whose scene shows the ghost (set before the first reset)."""
        self._node: Any = None
        self._obs: Any = None
        self._visible = True
        self.done = True
        self.info: dict[str, Any] = {}
        self.gap_m = 0.0
        """How far ahead of the watched vehicle the ghost is along the path (m; negative: behind)."""
        self._mine = self._theirs = PathProgress(np.zeros((1, 2)))

    @property
    def visible(self) -> bool:
        """Whether the ghost is drawn."""
        return self._visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self._visible = bool(value)
        if self._node is not None:
            self._node.visible = self._visible

    def reset(self, seed: int, maze_map: Any) -> None:
        """Start the ghost's episode on ``maze_map`` with the watched episode's seed."""
        self._obs, self.info = self.env.reset(seed=seed, options={"map": maze_map})
        self.agent.reset(self.env)
        self.done = False
        points = path_points(self.u)
        self._mine, self._theirs = PathProgress(points), PathProgress(points)
        self.gap_m = 0.0
        self._draw()

    def step(self, watched: Any) -> None:
        """One step of the ghost's agent (none once its episode ended), and the gap to ``watched`` (the watched
        env, unwrapped)."""
        if not self.done:
            action = np.clip(np.asarray(self.agent.act(self._obs, self.env), dtype=np.float32).reshape(-1), -1, 1)
            self._obs, _, terminated, truncated, self.info = self.env.step(action)
            self.done = bool(terminated or truncated)
        mine = self._mine.update(*(float(v) for v in self.u.world_body.position))
        theirs = self._theirs.update(*(float(v) for v in watched.world_body.position))
        self.gap_m = mine - theirs

    def status(self) -> str:
        """One line for the HUD: the ghost's progress or how its episode ended."""
        info = self.info
        if not info:
            return "—"
        if self.done:
            return f"goal in {float(info['time_s']):.1f} s" if info["success"] else "did not finish"
        gap = self.gap_m
        return f"{abs(gap):.0f} m {'ahead' if gap >= 0 else 'behind'}"

    def _draw(self) -> None:
        if self.server is None:
            return
        sc = self.server.scene
        if self._node is not None:
            self._node.remove()
        self._node = sc.add_frame("/ghost", show_axes=False, visible=self._visible)
        shape = self.u.dynamics.shape
        if hasattr(shape, "get_vertices"):
            local = np.array([(v.x, v.y) for v in shape.get_vertices()], dtype=np.float64)
            verts, faces = extrude([local], CAR_HEIGHT * 0.9)
            sc.add_mesh_simple(
                "/ghost/body", verts, faces, color=GHOST_COLOR, opacity=GHOST_OPACITY, flat_shading=True,
                cast_shadow=False,
            )  # fmt: skip
        else:
            sc.add_cylinder(
                "/ghost/body", radius=float(shape.radius), height=DRONE_HEIGHT, color=GHOST_COLOR,
                opacity=GHOST_OPACITY, position=(0.0, 0.0, DRONE_HEIGHT / 2), wxyz=(1.0, 0.0, 0.0, 0.0),
            )  # fmt: skip
        self.update_scene()

    def update_scene(self) -> None:
        """Move the ghost's body to its vehicle's pose."""
        if self._node is None or self.server is None:
            return
        body = self.u.world_body
        with self.server.atomic():
            self._node.position = (float(body.position[0]), float(body.position[1]), 0.01)
            self._node.wxyz = _quat_z(float(body.angle))

    def close(self) -> None:
        """Close the ghost's env."""
        self.env.close()


@dataclasses.dataclass(frozen=True)
class Reference:
    """The heuristic's episode on one map."""

    success: bool
    """Whether it reached the goal."""
    time_s: float
    """Its simulated time (s)."""


MapKey = tuple[str, int | None]
"""A map's fingerprint, with the reset seed when it changes the episode (unexpected obstacles)."""


class ReferenceTimes:
    """The heuristic driver's time on each map, computed in a background thread."""

    def __init__(self, make_env: Callable[[], Any], make_agent: Callable[[Any], Any]) -> None:
        """Prepare (the thread starts with the first request).

        Args:
            make_env: Builds the thread's own env of the watched vehicle.
            make_agent: Builds the reference driver for that env.
        """
        self._make_env = make_env
        self._make_agent = make_agent
        self._jobs: queue.SimpleQueue[tuple[MapKey, Any, int] | None] = queue.SimpleQueue()
        self._results: dict[MapKey, Reference | None] = {}
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    @staticmethod
    def key(env: Any, seed: int) -> MapKey:
        """The key of the episode ``env`` was just reset to."""
        return env.maze_map.fingerprint(), (seed if env.config.unexpected_obstacles else None)

    def request(self, key: MapKey, maze_map: Any, seed: int) -> None:
        """Compute the reference on ``maze_map`` unless it is known or under way."""
        with self._lock:
            if key in self._results:
                return
            self._results[key] = None
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="demo-rl-reference", daemon=True)
            self._thread.start()
        self._jobs.put((key, maze_map, seed))

    def get(self, key: MapKey) -> Reference | None:
        """The reference of ``key``, ``None`` while it is computed (or never requested)."""
        with self._lock:
            return self._results.get(key)

    def _run(self) -> None:
        env = self._make_env()
        try:
            agent = self._make_agent(env)
            while (job := self._jobs.get()) is not None:
                key, maze_map, seed = job
                try:
                    result = _drive(env, agent, maze_map, seed)
                except Exception:  # the comparison is optional: log it, show no time
                    logger.exception("the heuristic reference run failed")
                    result = Reference(False, math.nan)
                with self._lock:
                    self._results[key] = result
        finally:
            env.close()

    def close(self) -> None:
        """Stop the thread after the run in progress."""
        self._jobs.put(None)


def _drive(env: Any, agent: Any, maze_map: Any, seed: int) -> Reference:
    obs, info = env.reset(seed=seed, options={"map": maze_map})
    agent.reset(env)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act(obs, env))
        done = bool(terminated or truncated)
    return Reference(bool(info["success"]), float(info["time_s"]))


__all__ = ["Ghost", "Reference", "ReferenceTimes"]
