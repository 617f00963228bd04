"""Random maze maps by difficulty, as in the paper's curriculum.

Difficulty ``d ∈ [0, 1]`` sets three things (each can be overridden in :class:`GeneratorConfig`):

* obstacle density, the fraction of the arena covered by obstacles: ``0.02 + 0.22·d``;
* the obstacle size mix: easy maps hold a few large blocks, hard maps many obstacles of all sizes, including
  concave L- and U-shapes;
* start-heading randomisation: the start heading deviates from the direction of the planned path by up to
  ``d·π`` (easy maps start facing the path, the hardest in any direction).

With ``serpentine_fraction`` > 0 that share of maps is a *serpentine* instead: parallel walls across the arena
with their gaps at alternating ends, so the route doubles back in hairpin turns around thin walls (which
scattered obstacles almost never make), plus scattered small obstacles (density ``0.1·d``) in the corridors.

Every map is solvable for the vehicle it is made for: obstacles that block the path at the vehicle's planning
clearance are removed until the planner connects start and goal. The same seed gives the same map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from demo_rl.errors import ConfigError, PlanningError
from demo_rl.geometry import FloatArray, ensure_ccw, find_self_intersection, signed_area
from demo_rl.maps import kernels
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.planner import Plan, plan_path
from demo_rl.vehicles import DEFAULT_VEHICLE, spec_for


@dataclass(frozen=True)
class GeneratorConfig:
    """Settings of the random map generator. ``None`` means "derived from the difficulty"."""

    size: tuple[float, float] = (80.0, 80.0)
    """Arena width and height (m)."""
    obstacle_density: float | None = None
    """Fraction of the arena covered by obstacles, in [0, 0.5]; default ``0.02 + 0.22·difficulty``."""
    large_fraction: float | None = None
    """Share of obstacles drawn from the large sizes, in [0, 1]; default ``1 − 0.6·difficulty``."""
    concave_fraction: float | None = None
    """Share of obstacles that are concave L/U shapes, in [0, 1]; default ``0.3·difficulty``."""
    heading_randomisation: float | None = None
    """Maximum start-heading deviation from the path direction, as a fraction of π; default ``difficulty``."""
    min_start_goal_fraction: float = 0.55
    """Least start–goal distance as a fraction of the arena diagonal."""
    clear_radius: float = 6.0
    """No obstacle comes closer than this to the start or the goal (m)."""
    wall_margin: float = 4.0
    """Start and goal keep this distance from the arena wall (m)."""
    max_obstacles: int = 400
    """Hard cap on the number of obstacles."""
    serpentine_fraction: float = 0.0
    """Share of maps drawn as serpentines (hairpin corridors between parallel walls), in [0, 1]."""

    def __post_init__(self) -> None:
        for name in ("obstacle_density", "large_fraction", "concave_fraction", "heading_randomisation"):
            v = getattr(self, name)
            hi = 0.5 if name == "obstacle_density" else 1.0
            if v is not None and not (0.0 <= v <= hi):
                raise ConfigError(f"GeneratorConfig.{name} must be in [0, {hi:g}], got {v}")
        if not (0.0 <= self.serpentine_fraction <= 1.0):
            raise ConfigError(f"GeneratorConfig.serpentine_fraction must be in [0, 1], got {self.serpentine_fraction}")
        if self.size[0] < 20 or self.size[1] < 20:
            raise ConfigError(f"GeneratorConfig.size must be at least 20 × 20 m, got {self.size}")


def _rect(rng: np.random.Generator, c: FloatArray, w: float, h: float) -> FloatArray:
    a = rng.uniform(0, math.pi)
    pts = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2.0
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return np.asarray(c + pts @ rot.T)


def _blob(rng: np.random.Generator, c: FloatArray, r: float) -> FloatArray:
    k = int(rng.integers(5, 9))
    angles = np.linspace(0, 2 * math.pi, k, endpoint=False) + rng.uniform(-0.3, 0.3, size=k) * (2 * math.pi / k)
    radii = r * rng.uniform(0.6, 1.0, size=k)
    return np.asarray(c + np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1))


def _concave(rng: np.random.Generator, c: FloatArray, s: float) -> FloatArray:
    t = s * rng.uniform(0.2, 0.35)
    if rng.random() < 0.5:  # L-shape
        pts = np.array([[0, 0], [s, 0], [s, t], [t, t], [t, s], [0, s]])
    else:  # U-shape
        pts = np.array([[0, 0], [s, 0], [s, s], [s - t, s], [s - t, t], [t, t], [t, s], [0, s]])
    pts = pts - pts.mean(axis=0)
    a = rng.uniform(0, 2 * math.pi)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return np.asarray(c + pts @ rot.T)


def _sample_obstacle(rng: np.random.Generator, c: FloatArray, large: bool, concave: bool) -> FloatArray:
    if concave:
        return _concave(rng, c, rng.uniform(7.0, 14.0) if large else rng.uniform(4.0, 7.0))
    if rng.random() < 0.5:
        if large:
            return _rect(rng, c, rng.uniform(4.0, 16.0), rng.uniform(2.0, 8.0))
        return _rect(rng, c, rng.uniform(1.0, 4.0), rng.uniform(1.0, 4.0))
    return _blob(rng, c, rng.uniform(3.0, 7.0) if large else rng.uniform(0.8, 2.5))


def generate_map(
    seed: int | np.random.Generator,
    difficulty: float,
    vehicle: str = DEFAULT_VEHICLE,
    config: GeneratorConfig | None = None,
) -> MazeMap:
    """A random solvable map.

    Args:
        seed: an integer seed or a generator (the only source of randomness).
        difficulty: in [0, 1].
        vehicle: "car" or "drone": whose planning clearance the solvability guarantee uses.
        config: generator settings.
    """
    return generate_map_and_plan(seed, difficulty, vehicle, config)[0]


def generate_map_and_plan(
    seed: int | np.random.Generator,
    difficulty: float,
    vehicle: str = DEFAULT_VEHICLE,
    config: GeneratorConfig | None = None,
) -> tuple[MazeMap, Plan]:
    """:func:`generate_map` and the map's plan at the vehicle's planning clearance, the one its solvability check
    found (``plan_path(m, spec_for(vehicle).planning_clearance)``, not planned again)."""
    if not (0.0 <= difficulty <= 1.0) or not math.isfinite(difficulty):
        raise ConfigError(f"difficulty must be in [0, 1], got {difficulty}")
    cfg = config or GeneratorConfig()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    name_seed = seed if isinstance(seed, int) else int(rng.integers(0, 2**31))
    clearance = spec_for(vehicle).planning_clearance
    # Only draw when serpentines are on, so that the scattered maps of every seed stay what they were.
    if cfg.serpentine_fraction > 0.0 and rng.random() < cfg.serpentine_fraction:
        return _serpentine(rng, name_seed, difficulty, vehicle, cfg)
    w, h = cfg.size
    density = cfg.obstacle_density if cfg.obstacle_density is not None else 0.02 + 0.22 * difficulty
    large_frac = cfg.large_fraction if cfg.large_fraction is not None else 1.0 - 0.6 * difficulty
    concave_frac = cfg.concave_fraction if cfg.concave_fraction is not None else 0.3 * difficulty
    heading_rand = cfg.heading_randomisation if cfg.heading_randomisation is not None else difficulty

    m_ = cfg.wall_margin
    diag = math.hypot(w, h)
    for _ in range(1000):
        start = rng.uniform([m_, m_], [w - m_, h - m_])
        goal = rng.uniform([m_, m_], [w - m_, h - m_])
        if np.linalg.norm(goal - start) >= cfg.min_start_goal_fraction * diag:
            break

    target_area = density * w * h
    obstacles: list[FloatArray] = []
    area = 0.0
    attempts = 0
    while area < target_area and len(obstacles) < cfg.max_obstacles and attempts < 20 * cfg.max_obstacles:
        attempts += 1
        c = rng.uniform([0.0, 0.0], [w, h])
        poly = _sample_obstacle(rng, c, rng.random() < large_frac, rng.random() < concave_frac)
        # The vertices' distances from start and goal, and (vertex distance is not enough for big polygons) the
        # point-in-polygon and boundary distances too.
        kept = _candidate(np.clip(poly, 0.0, [w, h]), start, goal, cfg.clear_radius, vertex_test=True)
        if kept is not None:
            obstacles.append(kept[0])
            area += kept[1]

    base = MazeMap(
        name=f"random-d{difficulty:.2f}-s{name_seed}",
        size=(float(w), float(h)),
        start=Pose(float(start[0]), float(start[1]), 0.0),
        goal=(float(goal[0]), float(goal[1])),
        obstacles=tuple(obstacles),
        description=f"random map, difficulty {difficulty:.2f}, vehicle {vehicle}",
    )
    m, plan = _make_solvable(base, clearance, rng)
    return _face_path(m, plan, rng, heading_rand), plan


def _face_path(m: MazeMap, plan: Plan, rng: np.random.Generator, heading_rand: float) -> MazeMap:
    """``m`` starting along its planned path, deviated by up to ``heading_rand``·π (the plan does not depend on the
    start heading)."""
    first = plan.waypoints[1] - plan.waypoints[0]
    heading = math.atan2(first[1], first[0]) + rng.uniform(-1.0, 1.0) * math.pi * heading_rand
    heading = (heading + math.pi) % (2 * math.pi) - math.pi
    return m.with_start(Pose(m.start.x, m.start.y, float(heading)))


SERPENTINE_WALLS = (2, 6)
"""Least and most walls of a serpentine map."""
SERPENTINE_GAP = (8.0, 14.0)
"""Range of the gap (m) each wall leaves at one end."""
SERPENTINE_THICKNESS = (0.8, 2.0)
"""Range of the walls' thickness (m)."""


def _serpentine(
    rng: np.random.Generator, name_seed: int, difficulty: float, vehicle: str, cfg: GeneratorConfig
) -> tuple[MazeMap, Plan]:
    """A serpentine map: walls across the arena, gaps at alternating ends, start and goal at the two ends."""
    clearance = spec_for(vehicle).planning_clearance
    w, h = cfg.size
    k = int(rng.integers(SERPENTINE_WALLS[0], SERPENTINE_WALLS[1] + 1))
    spacing = w / (k + 1)
    gap_first_at_top = bool(rng.random() < 0.5)
    walls: list[FloatArray] = []
    for i in range(k):
        x = spacing * (i + 1) + rng.uniform(-0.1, 0.1) * spacing
        t = rng.uniform(*SERPENTINE_THICKNESS) / 2.0
        g = rng.uniform(*SERPENTINE_GAP)
        lo, hi = (0.0, h - g) if (i % 2 == 0) == gap_first_at_top else (g, h)
        walls.append(np.array([[x - t, lo], [x + t, lo], [x + t, hi], [x - t, hi]]))
    m_ = cfg.wall_margin
    first_x = float(walls[0][0, 0])
    last_x = float(walls[-1][1, 0])
    # The start is at the far end of the first corridor from its gap; the goal anywhere in the last corridor.
    start_y = rng.uniform(m_, h / 3) if gap_first_at_top else rng.uniform(2 * h / 3, h - m_)
    start = np.array([rng.uniform(min(m_, first_x / 2), max(min(m_, first_x / 2), first_x - m_)), start_y])
    goal = np.array(
        [rng.uniform(min(last_x + m_, (last_x + w) / 2), max(last_x + m_, w - m_)), rng.uniform(m_, h - m_)]
    )
    extras: list[FloatArray] = []
    target_area = 0.1 * difficulty * w * h
    area = 0.0
    attempts = 0
    while area < target_area and attempts < 20 * cfg.max_obstacles:
        attempts += 1
        c = rng.uniform([0.0, 0.0], [w, h])
        poly = np.clip(_sample_obstacle(rng, c, False, False), 0.0, [w, h])
        kept = _candidate(poly, start, goal, cfg.clear_radius, vertex_test=False)
        if kept is not None:
            extras.append(kept[0])
            area += kept[1]
    # Turn and mirror the layout at random (quarter turns only on a square arena).
    turns = int(rng.integers(0, 4)) if w == h else 2 * int(rng.integers(0, 2))
    mirror = bool(rng.random() < 0.5)

    def place(p: FloatArray) -> FloatArray:
        q = np.array(p, dtype=np.float64).reshape(-1, 2)
        if mirror:
            q[:, 0] = w - q[:, 0]
        for _ in range(turns):
            q = np.stack([w - q[:, 1], q[:, 0]], axis=1) if w == h else np.stack([w - q[:, 0], h - q[:, 1]], axis=1)
        return q

    start_xy, goal_xy = place(start)[0], place(goal)[0]
    fixed = [ensure_ccw(place(p)) for p in walls]
    loose = [ensure_ccw(place(p)) for p in extras]
    base = MazeMap(
        name=f"serpentine-d{difficulty:.2f}-s{name_seed}",
        size=(float(w), float(h)),
        start=Pose(float(start_xy[0]), float(start_xy[1]), 0.0),
        goal=(float(goal_xy[0]), float(goal_xy[1])),
        obstacles=tuple(fixed + loose),
        description=f"random serpentine map ({k} walls), difficulty {difficulty:.2f}, vehicle {vehicle}",
    )
    heading_rand = cfg.heading_randomisation if cfg.heading_randomisation is not None else difficulty
    while True:  # the walls alone always leave a route (gaps ≥ 8 m); drop scattered obstacles until one exists
        try:
            plan = plan_path(base, clearance)
            return _face_path(base, plan, rng, heading_rand), plan
        except PlanningError:
            if not loose:
                raise
            for idx in sorted(rng.choice(len(loose), size=max(1, len(loose) // 10), replace=False), reverse=True):
                del loose[int(idx)]
            base = base.with_obstacles(tuple(fixed + loose))


def _candidate(
    clipped: FloatArray, start: FloatArray, goal: FloatArray, r: float, *, vertex_test: bool
) -> tuple[FloatArray, float] | None:
    """The candidate obstacle ``clipped`` (its vertices clipped to the arena) cleaned and counter-clockwise, with
    its area, if it is a simple polygon of at least 3 vertices and 0.5 m² that keeps ``r`` from the start and the
    goal (with ``vertex_test``, its vertices too); else None.

    The compiled tests (:mod:`demo_rl.maps.kernels`) decide as :func:`~demo_rl.geometry.clean_polygon`,
    :func:`~demo_rl.geometry.find_self_intersection`, :func:`~demo_rl.geometry.points_in_polygon` and
    :func:`~demo_rl.geometry.point_polygon_distance` do, bit for bit; the area is
    :func:`~demo_rl.geometry.signed_area`'s.
    """
    poly = kernels.clean_polygon_kernel(clipped, 1e-9)
    if len(poly) < 3:
        return None
    status = kernels.candidate_status(
        poly, float(start[0]), float(start[1]), float(goal[0]), float(goal[1]), r, vertex_test
    )
    if status == kernels.REJECT or (status == kernels.UNDECIDED and find_self_intersection(poly) is not None):
        return None
    a = signed_area(poly)
    if abs(a) < 0.5:
        return None
    return (poly.copy() if a > 0 else poly[::-1].copy()), abs(a)


def _make_solvable(m: MazeMap, clearance: float, rng: np.random.Generator) -> tuple[MazeMap, Plan]:
    """Remove likely blockers (obstacles near the start–goal line, a few at a time) until the planner succeeds."""
    obstacles = list(m.obstacles)
    while True:
        try:
            plan = plan_path(m.with_obstacles(tuple(obstacles)), clearance)
            return m.with_obstacles(tuple(obstacles)), plan
        except PlanningError:
            pass
        s, g = m.start_xy, m.goal_xy
        d = g - s
        L2 = float(d @ d)
        scores = []
        for poly in obstacles:
            c = poly.mean(axis=0)
            t = np.clip((c - s) @ d / L2, 0, 1)
            scores.append(float(np.linalg.norm(s + t * d - c)) + rng.uniform(0, 10.0))
        k = max(1, len(obstacles) // 20)
        for idx in sorted(np.argsort(scores)[:k].tolist(), reverse=True):
            del obstacles[idx]
