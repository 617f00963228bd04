"""Every generated map, plan and reset stays bit-identical: digests of a few hundred (vehicle, seed, difficulty,
options) combinations, recorded on main before the reset path was made faster (commit 70ed7d0).

Each group hashes, per combination, the map (name, size, start pose, goal, goal radius, every obstacle's vertices
as float64 bytes), its plan (waypoints, length, clearance) and its checkpoints; the env groups also hash the first
observation, the unexpected obstacles, the pymunk space's static shapes (their order and vertices) and, for some,
the positions of a short drive with fixed actions. A change of one bit anywhere changes the group's digest.

The digests hold for this platform's floating-point arithmetic (x86-64, numpy's and the C library's
transcendental functions); another libm may round a sine differently, and then every group differs at once.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from demo_rl.envs.registration import env_class
from demo_rl.maps.builtin import BUILTIN_NAMES, builtin_map
from demo_rl.maps.generator import GeneratorConfig, generate_map
from demo_rl.maps.model import MazeMap
from demo_rl.planning.lower_bound import lower_bound_s
from demo_rl.planning.planner import Plan, densify, plan_path
from demo_rl.vehicles import VEHICLES, spec_for

HELD_OUT = 20_000_000
"""The evaluation seeds: ablations' and learning curves' held-out maps are drawn at reset from here."""


class _Digest:
    def __init__(self) -> None:
        self._h = hashlib.sha256()

    def text(self, s: str) -> None:
        b = s.encode()
        self._h.update(struct.pack("<q", len(b)) + b)

    def floats(self, *xs: float) -> None:
        self._h.update(struct.pack(f"<{len(xs)}d", *(float(x) for x in xs)))

    def array(self, a: Any) -> None:
        arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
        self._h.update(struct.pack("<q", arr.ndim) + struct.pack(f"<{arr.ndim}q", *arr.shape) + arr.tobytes())

    def maze(self, m: MazeMap) -> None:
        self.text(m.name)
        self.floats(*m.size, m.start.x, m.start.y, m.start.heading, *m.goal, m.goal_radius)
        self.text(m.description)
        self.floats(len(m.obstacles))
        for poly in m.obstacles:
            self.array(poly)

    def plan(self, plan: Plan) -> None:
        self.array(plan.waypoints)
        self.floats(plan.length, plan.clearance)

    def hexdigest(self) -> str:
        return self._h.hexdigest()[:24]


def _map_and_plan(d: _Digest, m: MazeMap, vehicle: str, bound: bool = False) -> None:
    d.maze(m)
    plan = plan_path(m, spec_for(vehicle).planning_clearance)
    d.plan(plan)
    d.array(densify(plan.waypoints, 8.0))
    if bound:
        d.floats(lower_bound_s(m, vehicle))


def _env_reset(d: _Digest, vehicle: str, seed: int, steps: int = 0, **kw: Any) -> None:
    env = env_class(vehicle)(**kw)
    obs, _ = env.reset(seed=seed)
    base = env.unwrapped
    d.maze(base.maze_map)
    d.plan(base.plan)
    d.array(base.checkpoints)
    d.array(obs)
    d.floats(len(base.unexpected))
    for box in base.unexpected:
        d.array(box)
    for shape in base.world.space.shapes:
        d.text(type(shape).__name__)
        if hasattr(shape, "get_vertices"):
            d.array([tuple(v) for v in shape.get_vertices()])
        d.floats(shape.radius if hasattr(shape, "radius") else 0.0, shape.friction, shape.elasticity)
        d.floats(shape.collision_type, shape.filter.group, shape.filter.categories, shape.filter.mask)
    for k in range(steps):
        a = np.array([0.8, 0.5 * np.sin(0.1 * k)], dtype=np.float32)
        obs, reward, *_ = env.step(a)
        d.array(obs)
        d.floats(reward, *base.world_body.position, base.world_body.angle)
    env.close()


def _groups() -> Iterator[tuple[str, Callable[[_Digest], None]]]:
    for v in VEHICLES:
        yield (
            f"{v}: generate_map seeds 0-4 x 7 difficulties",
            lambda d, v=v: [
                _map_and_plan(d, generate_map(s, diff, v), v)
                for diff in (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)
                for s in range(5)
            ],
        )
        yield (
            f"{v}: generate_map seeds 10,000,000-10,000,009 at 1.0, lower bounds",
            lambda d, v=v: [_map_and_plan(d, generate_map(10_000_000 + i, 1.0, v), v, bound=True) for i in range(10)],
        )
        yield (
            f"{v}: held-out maps drawn at reset (100 seeds from 20,000,000 at 1.0)",
            lambda d, v=v: [_env_reset(d, v, HELD_OUT + i, map=None, difficulty=1.0) for i in range(100)],
        )
        yield (
            f"{v}: held-out resets with 40 steps",
            lambda d, v=v: [_env_reset(d, v, HELD_OUT + i, 40, map=None, difficulty=1.0) for i in range(5)],
        )
        yield (
            f"{v}: serpentines",
            lambda d, v=v: [
                _map_and_plan(d, generate_map(s, diff, v, GeneratorConfig(serpentine_fraction=1.0)), v)
                for diff in (0.3, 1.0)
                for s in range(6)
            ],
        )
        yield (
            f"{v}: generator options",
            lambda d, v=v: [
                _map_and_plan(d, generate_map(s, 0.6, v, cfg), v)
                for cfg in (
                    GeneratorConfig(obstacle_density=0.4, concave_fraction=1.0, large_fraction=0.0),
                    GeneratorConfig(size=(40.0, 60.0), heading_randomisation=0.0, clear_radius=3.0),
                    GeneratorConfig(serpentine_fraction=0.5, size=(60.0, 40.0)),
                )
                for s in range(4)
            ],
        )
        yield (
            f"{v}: generator objects",
            lambda d, v=v: [_map_and_plan(d, generate_map(np.random.default_rng(s), 0.8, v), v) for s in range(4)],
        )
        yield (
            f"{v}: unexpected obstacles and reset draws at 0.1-0.9",
            lambda d, v=v: [
                _env_reset(d, v, s, map=None, difficulty=diff, unexpected_obstacles=k)
                for diff, k in ((0.1, 0), (0.5, 3), (0.9, 2))
                for s in range(4)
            ],
        )
        yield (
            f"{v}: built-in maps A-E",
            lambda d, v=v: [
                (_map_and_plan(d, builtin_map(name), v, bound=True), _env_reset(d, v, 3, 40, map=name))
                for name in BUILTIN_NAMES
            ],
        )


GROUPS = dict(_groups())

RECORDED = {
    "car: generate_map seeds 0-4 x 7 difficulties": "73faa7c4ccb624e9881d1445",
    "car: generate_map seeds 10,000,000-10,000,009 at 1.0, lower bounds": "a1ffb12d867cb9bee85ff1a3",
    "car: held-out maps drawn at reset (100 seeds from 20,000,000 at 1.0)": "5bf17e85cea2063ac17bd174",
    "car: held-out resets with 40 steps": "337912969f2f892af513fd04",
    "car: serpentines": "52020990624f79dfb1e2b127",
    "car: generator options": "2cd491d8170573850e238b2b",
    "car: generator objects": "c2f38e278d6583c4cca38834",
    "car: unexpected obstacles and reset draws at 0.1-0.9": "a9e94175e66926e8f7690b8e",
    "car: built-in maps A-E": "dbb7af12a3880e7561e9d388",
    "drone: generate_map seeds 0-4 x 7 difficulties": "6172084d4b1b77be0838aa30",
    "drone: generate_map seeds 10,000,000-10,000,009 at 1.0, lower bounds": "37941424f653eb36febb8d75",
    "drone: held-out maps drawn at reset (100 seeds from 20,000,000 at 1.0)": "ca4240af207ca52ea382f1b4",
    "drone: held-out resets with 40 steps": "9d51ca86543e180ac82af439",
    "drone: serpentines": "f4d0c0c4883e0bfa6bc6b820",
    "drone: generator options": "d54f2e611c0af941c223e4ba",
    "drone: generator objects": "062a6f9b9c30e6d8277c7efd",
    "drone: unexpected obstacles and reset draws at 0.1-0.9": "74d9bde03a8cd7d6b9f34003",
    "drone: built-in maps A-E": "face1a9c1071c7baeabcadb5",
}
"""The digests computed on main at commit 70ed7d0, before the reset path was made faster."""


def digest_of(group: str) -> str:
    d = _Digest()
    GROUPS[group](d)
    return d.hexdigest()


def test_every_group_is_recorded() -> None:
    assert set(GROUPS) == set(RECORDED)


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_maps_plans_and_resets_are_unchanged(group: str) -> None:
    assert digest_of(group) == RECORDED[group]
