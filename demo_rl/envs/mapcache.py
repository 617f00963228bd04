"""A bounded cache of generated maps and planned paths, for a process that runs the same maps more than once.

An ablation cell evaluates its clone and its fine-tuned policy on the same held-out maps, ``demo-rl evaluate
--compare`` several agents, a learning curve the same maps at every point. Generating a map and planning its path
is a pure function of its inputs, so each is done once per process and reused: a generated map is keyed by
everything that determines it (generator seed, difficulty, vehicle, generator configuration), a plan by the map's
exact geometry (size, start, goal, every obstacle vertex) and the clearance. The values are the objects a first
call made, shared by every env that asks again (maps and plans are never modified), so the records do not
depend on the cache (``tests/agents/test_evaluator.py``).

An env uses the cache only when it is handed one (:attr:`demo_rl.envs.base.MazeEnv.map_cache`; the batched
evaluator hands its envs the process's :data:`MAP_CACHE`). Forked worker processes
return what they added (:meth:`MapCache.take_new`), which the parent keeps (:meth:`MapCache.add`), so the next
evaluation's workers inherit it.
"""

from __future__ import annotations

import hashlib
import struct
from collections import OrderedDict
from typing import Any

import numpy as np

from demo_rl.errors import ConfigError
from demo_rl.maps import generator
from demo_rl.maps.generator import GeneratorConfig
from demo_rl.maps.model import MazeMap
from demo_rl.planning.planner import Plan, plan_path
from demo_rl.vehicles import spec_for

DEFAULT_CAPACITY = 1024
"""Entries kept (maps and plans together) before the least recently used go: about 12 MB of held-out maps."""

Key = tuple[Any, ...]


def geometry_key(m: MazeMap) -> bytes:
    """A digest of everything a plan of ``m`` depends on: its size, start and goal positions and the exact bytes of
    every obstacle (the name, the start heading and the description do not matter)."""
    h = hashlib.blake2b(digest_size=20)
    h.update(struct.pack("<6dq", *m.size, m.start.x, m.start.y, *m.goal, len(m.obstacles)))
    for poly in m.obstacles:
        arr = np.ascontiguousarray(poly, dtype=np.float64)
        h.update(struct.pack("<q", arr.shape[0]))
        h.update(arr.tobytes())
    return h.digest()


class MapCache:
    """Generated maps with their plans, and plans of given maps, least recently used dropped beyond ``capacity``."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        if capacity < 1:
            raise ConfigError(f"the map cache's capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self._entries: OrderedDict[Key, Any] = OrderedDict()
        self._new: list[Key] = []
        self.hits = 0
        """Lookups answered from the cache."""
        self.misses = 0
        """Lookups that generated or planned."""

    def __len__(self) -> int:
        return len(self._entries)

    def generated(
        self, seed: int, difficulty: float, vehicle: str, config: GeneratorConfig | None = None
    ) -> tuple[MazeMap, Plan]:
        """:func:`~demo_rl.maps.generator.generate_map_and_plan` of these arguments (``seed`` an integer)."""
        key: Key = ("map", int(seed), float(difficulty), vehicle, config)
        hit = self._get(key)
        if hit is None:
            hit = generator.generate_map_and_plan(int(seed), difficulty, vehicle, config)
            self._put(key, hit)
            # The env plans the map it is handed at the vehicle's clearance: the plan the generator found.
            self._put(("plan", geometry_key(hit[0]), spec_for(vehicle).planning_clearance), hit[1])
        return hit

    def plan(self, m: MazeMap, clearance: float) -> Plan:
        """:func:`~demo_rl.planning.planner.plan_path` of ``m`` at ``clearance`` (a PlanningError is not kept)."""
        key: Key = ("plan", geometry_key(m), float(clearance))
        hit = self._get(key)
        if hit is None:
            hit = plan_path(m, clearance)
            self._put(key, hit)
        return hit

    def take_new(self) -> list[tuple[Key, Any]]:
        """The entries added since the last call (still held), for a worker process to hand to its parent."""
        out = [(k, self._entries[k]) for k in dict.fromkeys(self._new) if k in self._entries]
        self._new = []
        return out

    def add(self, entries: list[tuple[Key, Any]]) -> None:
        """Keep ``entries`` (from :meth:`take_new` of a worker process)."""
        for key, value in entries:
            self._put(key, value, new=False)

    def clear(self) -> None:
        """Drop every entry."""
        self._entries.clear()
        self._new = []

    def _get(self, key: Key) -> Any:
        hit = self._entries.get(key)
        if hit is None:
            self.misses += 1
            return None
        self.hits += 1
        self._entries.move_to_end(key)
        return hit

    def _put(self, key: Key, value: Any, *, new: bool = True) -> None:
        self._entries[key] = value
        self._entries.move_to_end(key)
        if new:
            self._new.append(key)
        while len(self._entries) > self.capacity:
            self._entries.popitem(last=False)


MAP_CACHE = MapCache()
"""The process's generated maps and plans, the batched evaluator's default (``run_spec``, ``episode_tasks``):
reused by every evaluation that runs the same maps again (an ablation cell's two evaluations, ``evaluate
--compare``'s agents, a learning curve's points)."""
