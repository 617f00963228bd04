"""The shared machinery of the heuristic drivers: the reference line, progress along it, and what the lidar finds.

What a driver reads from the env (``env.unwrapped``), and nothing else:

* at :meth:`PathFollower.reset`: ``maze_map`` (arena, obstacles, goal), ``plan.waypoints`` (the planner's route),
  ``vehicle_spec``, ``control_dt``;
* at every :meth:`PathFollower.act`: ``vehicle_state()`` and ``lidar_distances()`` with ``ray_angles``; the
  drone also reads its current maximum acceleration from the observation's last slot.

With ``rejoin_route`` (DAgger's expert) a driver also reads the env's ``checkpoints`` and
``next_checkpoint_index`` when it re-plans: it then heads back to the observed checkpoints instead of planning a new
route to the goal, so that its actions agree with what the policy it labels observes.

Obstacles that are not on the map (``unexpected_obstacles``) are only known through the lidar: hits the map does
not explain are remembered, and when they come near the line ahead the driver re-plans around them with the
env's planner.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from demo_rl.drivers.field import DistanceField
from demo_rl.drivers.path import ReferencePath, optimise_path
from demo_rl.envs.config import LIDAR_RANGE
from demo_rl.errors import ConfigError, PlanningError
from demo_rl.geometry import FloatArray, point_polygon_distance, points_in_polygon
from demo_rl.planning.planner import plan_between

UNEXPLAINED_HIT = 0.35
"""A lidar hit further than this (m) from every known wall is an obstacle the map does not have."""
HIT_CELL = 0.5
"""Discovered obstacle points are kept on a grid of this size (m)."""
HULL_LINK = 1.5
"""Discovered points closer than this (m) belong to one obstacle."""
HULL_PAD = 0.3
"""Discovered obstacles are the convex hulls of their points grown by this (m)."""
REPLAN_RETRY = 1.0
"""While the line is blocked by a discovered obstacle, re-plan attempts repeat this often (s)."""
LINE_SPACING = 1.0
"""Point spacing of the optimised line (m)."""
START_LEAD = 2.0
"""The line leaves the vehicle straight along its direction of travel for this long (m), when that fits."""


def world_velocity(state: dict[str, float]) -> FloatArray:
    """The world-frame velocity from ``env.unwrapped.vehicle_state()``, which gives it in the body frame.

    (The drone's body may spin after a crash, so its "forward" is not always +x.)
    """
    c, s = math.cos(state["heading"]), math.sin(state["heading"])
    vf, vl = state["v_forward"], state["v_lateral"]
    return np.array([vf * c - vl * s, vf * s + vl * c])


def wrap(a: float) -> float:
    """Wrap an angle to ``[-π, π)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class PathFollower:
    """Base class: builds and maintains the reference line; subclasses turn it into actions.

    Args:
        clearance: distance (m) the optimised line keeps from walls, where the planned route allows it.
        reach: how far (m) a line point may move sideways per optimisation round.
        replan_distance: re-plan from the vehicle's position when it is this far (m) from the line.
        soft_radius: see :func:`demo_rl.drivers.path.optimise_path`.
        rejoin_route: re-plan to the best checkpoint of the env's window and continue along the remaining
            checkpoints, instead of re-planning to the goal.
    """

    vehicle: ClassVar[str] = ""
    """The env vehicle this driver drives ("car" or "drone")."""

    def __init__(
        self,
        clearance: float,
        reach: float,
        replan_distance: float,
        soft_radius: float = 0.0,
        rejoin_route: bool = False,
    ) -> None:
        self.rejoin_route = rejoin_route
        self.clearance = clearance
        self.soft_radius = soft_radius
        self.reach = reach
        self.replan_distance = replan_distance
        self.path: ReferencePath | None = None
        self.field: DistanceField | None = None
        self.index = 0
        self.replans = 0

    # ----------------------------------------------------------------------------------------------- setup
    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Build the distance field and the reference line for the episode ``env`` was just reset to."""
        u = env.unwrapped
        if getattr(u, "vehicle", None) != self.vehicle:
            raise ConfigError(
                f"the heuristic {self.vehicle} driver cannot drive a {getattr(u, 'vehicle', type(u).__name__)!s} env"
            )
        self._env = u
        self.maze_map = u.maze_map  # type: ignore[attr-defined]
        self.spec = u.vehicle_spec  # type: ignore[attr-defined]
        self.dt = float(u.control_dt)  # type: ignore[attr-defined]
        self.field = DistanceField(self.maze_map)
        self.goal = np.asarray(self.maze_map.goal, dtype=np.float64)
        self.index = 0
        self.replans = 0
        self._hulls: list[FloatArray] = []
        self._since_check = 0.0
        self.prepare(u)
        self._set_route(np.asarray(u.plan.waypoints, dtype=np.float64))  # type: ignore[attr-defined]

    def prepare(self, env: Any) -> None:
        """Vehicle-specific state to set up before the line is built (subclasses; ``env`` is unwrapped)."""

    def _set_route(self, waypoints: FloatArray) -> None:
        """Optimise the line along ``waypoints``, starting along :meth:`start_direction` when that fits."""
        assert self.field is not None
        fixed = 1
        d = self.start_direction()
        if d is not None and len(waypoints) >= 2:
            lead = waypoints[0] + START_LEAD * d
            first = waypoints[1] - waypoints[0]
            ahead = float(np.dot(first, d)) > 0.0 and float(np.hypot(*(waypoints[1] - lead))) > START_LEAD
            if ahead and self._segment_free(waypoints[0], lead) and self._segment_free(lead, waypoints[1]):
                waypoints = np.concatenate([waypoints[:1], lead[None, :], waypoints[1:]], axis=0)
                fixed = int(START_LEAD / LINE_SPACING) + 1
        line = optimise_path(
            waypoints,
            self.field,
            self.clearance,
            reach=self.reach,
            spacing=LINE_SPACING,
            soft_radius=self.soft_radius,
            fixed_start=fixed,
        )
        self.path = self.profile(ReferencePath.from_points(line))
        self.index = 0

    def _segment_free(self, a: FloatArray, b: FloatArray) -> bool:
        assert self.field is not None
        n = max(2, int(np.ceil(float(np.hypot(*(b - a))) / 0.25)) + 1)
        pts = a + (b - a) * np.linspace(0.0, 1.0, n)[:, None]
        return bool(np.min(self.field.distance(pts)) >= self.spec.min_clearance + 0.1)

    def start_direction(self) -> FloatArray | None:
        """The unit direction the line should leave the vehicle in (its heading or velocity), or None."""
        return None

    def profile(self, path: ReferencePath) -> ReferencePath:
        """``path`` with the vehicle's speed profile: the fastest it can go and still brake in time (subclasses)."""
        raise NotImplementedError

    # ------------------------------------------------------------------------------------------- progress
    def track(self, pos: FloatArray) -> float:
        """Update the progress index for position ``pos``; re-plan when far off the line. Returns the distance."""
        assert self.path is not None
        self.index, dist = self.path.closest(pos, self.index)
        if dist > self.replan_distance and self.replan(pos):
            assert self.path is not None
            self.index, dist = self.path.closest(pos, 0)
        return dist

    def replan(self, pos: FloatArray) -> bool:
        """Plan a new route from ``pos`` around the map's and the discovered obstacles; False if none exists."""
        m = self.maze_map
        # A discovered obstacle the vehicle is touching cannot be planned around from inside: leave it out.
        hulls = [p for p in self._hulls if not _touches(p, pos, 0.05)]
        obstacles = [*m.obstacles, *hulls]
        spec = self.spec
        target, tail = self.goal, np.zeros((0, 2))
        if self.rejoin_route:
            target, tail = self.rejoin_point(pos)
        for clearance in (spec.planning_clearance, 0.85 * spec.planning_clearance, spec.min_clearance + 0.25):
            try:
                plan = plan_between(pos, target, m.size, obstacles, clearance)
            except PlanningError:
                continue
            self.replans += 1
            self._set_route(np.concatenate([plan.waypoints, tail]) if len(tail) else plan.waypoints)
            return True
        return False

    def rejoin_point(self, pos: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The window checkpoint to head for from ``pos``, and the checkpoints after it (the goal last).

        Of the env's next ``n_checkpoints`` checkpoints (any of them counts as passed), the one with the least
        straight distance from ``pos`` plus remaining route length; the route between checkpoints is the
        planner's (every corner of it is a checkpoint).
        """
        u = self._env
        cps = np.asarray(u.checkpoints, dtype=np.float64)  # type: ignore[attr-defined]
        i = min(int(u.next_checkpoint_index), len(cps) - 1)  # type: ignore[attr-defined]
        window = range(i, min(len(cps), i + int(u.config.n_checkpoints)))  # type: ignore[attr-defined]
        legs = np.hypot(*np.diff(cps, axis=0).T)
        remaining = np.concatenate([np.cumsum(legs[::-1])[::-1], [0.0]])
        best = min(window, key=lambda j: float(np.hypot(*(cps[j] - pos))) + float(remaining[j]))
        return cps[best], cps[best + 1 :]

    # ---------------------------------------------------------------------------------------------- lidar
    def discover(self, pos: FloatArray, ray_heading: float) -> bool:
        """Remember lidar hits the map does not explain; True if some were new."""
        assert self.field is not None
        u = self._env
        dist = np.asarray(u.lidar_distances(), dtype=np.float64)  # type: ignore[attr-defined]
        angles = np.asarray(u.ray_angles, dtype=np.float64) + ray_heading  # type: ignore[attr-defined]
        hit = dist < LIDAR_RANGE - 1e-6
        if not hit.any():
            return False
        pts = pos + dist[hit, None] * np.stack([np.cos(angles[hit]), np.sin(angles[hit])], axis=1)
        unexplained = pts[self.field.static_distance(pts) > UNEXPLAINED_HIT]
        if len(unexplained) == 0:
            return False
        return self.field.add_points(unexplained, HIT_CELL) > 0

    def avoid_discovered(self, pos: FloatArray, ray_heading: float, lookahead: float) -> bool:
        """Read the lidar; re-plan when a discovered obstacle blocks the line within ``lookahead`` m.

        The check runs when the lidar found something new, and once a second while the line stays blocked (a
        re-plan may fail while the vehicle is too close to plan from). Returns True if the route changed.
        """
        self._since_check += self.dt
        if self.discover(pos, ray_heading):
            self.update_hulls()
        elif self._since_check < REPLAN_RETRY or len(self._hulls) == 0:
            return False
        self._since_check = 0.0
        if self.blocked_ahead(lookahead, self.clearance - 0.4):
            return self.replan(pos)
        return False

    def blocked_ahead(self, distance: float, clearance: float) -> bool:
        """True if a discovered obstacle comes closer than ``clearance`` to the line within ``distance`` ahead."""
        assert self.path is not None and self.field is not None
        if len(self.field.extra_points) == 0:
            return False
        i = self.index
        j = self.path.index_at(self.path.s[i] + distance)
        pts = self.path.points[i : j + 1]
        return bool(np.min(self.field.distance(pts)) < clearance)

    def update_hulls(self) -> None:
        """Group the discovered points into convex obstacles for the planner."""
        assert self.field is not None
        self._hulls = cluster_hulls(self.field.extra_points, link=HULL_LINK, pad=HULL_PAD)
        self.field.set_hulls(self._hulls)


def _touches(poly: FloatArray, p: FloatArray, tol: float) -> bool:
    q = np.asarray(p, dtype=np.float64)[None, :]
    return bool(points_in_polygon(q, poly)[0] or point_polygon_distance(q, poly)[0] <= tol)


def cluster_hulls(points: FloatArray, link: float, pad: float) -> list[FloatArray]:
    """Convex hulls (CCW, grown by ``pad`` m) of the groups of ``points`` that chain within ``link`` m.

    Groups are single-linkage clusters cut at ``link``; every point contributes the corners of a ``2·pad`` square,
    so a group of collinear points still has an area.
    """
    from scipy.cluster.hierarchy import fcluster, linkage
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return []
    labels = fcluster(linkage(pts, "single"), t=link, criterion="distance") if len(pts) > 1 else np.ones(1)
    offsets = np.array([[-pad, -pad], [pad, -pad], [pad, pad], [-pad, pad]])
    hulls = []
    for c in np.unique(labels):
        corners = (pts[labels == c][:, None, :] + offsets[None, :, :]).reshape(-1, 2)
        hulls.append(corners[ConvexHull(corners).vertices])  # counter-clockwise in 2-D
    return hulls
