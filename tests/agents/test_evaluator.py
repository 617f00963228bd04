"""The batched evaluator (demo_rl.agents.evaluator): batched records equal one-at-a-time records, episode by
episode; the spec's seed → map protocols; the stall rule."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from demo_rl.agents import load_agent
from demo_rl.agents.evaluator import episode_tasks, make_env, run_episode, run_spec
from demo_rl.agents.spec import EvaluationSpec
from demo_rl.config import project_file
from demo_rl.envs.mapcache import MapCache
from demo_rl.envs.registration import env_class
from demo_rl.errors import ConfigError, MapError
from demo_rl.maps.generator import generate_map
from demo_rl.policies.ensemble import build_ensemble
from demo_rl.policies.ppo import PPOConfig
from demo_rl.policies.residual import ResidualConfig
from demo_rl.policies.testing import tiny_model, tiny_residual_model

SPEC = EvaluationSpec(maps=("C",), random_maps=3, difficulty=0.3, seed=20_000_000, time_limit_s=6.0)
"""Named map C and three random maps, 120 steps at most: enough steps for a rounding difference to show."""
TINY = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(32, 32), log_std_init=-1.0)


def _one_at_a_time(spec: EvaluationSpec, vehicle: str, agent: Any) -> list[Any]:
    """Today's loop: one env per episode, one agent reset after each reset, one observation per step."""
    rolls = []
    for task in episode_tasks(spec, vehicle):
        env = make_env(spec, vehicle, task)
        rolls.append(run_episode(agent, env, task.reset_seed, trace=True))
        env.close()
    return rolls


def _assert_same(spec: EvaluationSpec, vehicle: str, make_agent: Callable[[], Any]) -> None:
    single = _one_at_a_time(spec, vehicle, make_agent())
    episodes = run_spec(spec, vehicle, make_agent(), trace=lambda t: True)
    assert len(single) == len(episodes) == len(episode_tasks(spec, vehicle))
    for one, ep in zip(single, episodes, strict=True):
        batch = ep.rollout
        assert batch.steps == one.steps > 1
        assert batch.info == one.info
        assert np.array_equal(batch.positions, one.positions)
        assert np.array_equal(batch.drive, one.drive)


def _agent(spec: str, vehicle: str = "car") -> Callable[[], Any]:
    env = env_class(vehicle)(map="C")
    return lambda: load_agent(spec, vehicle, env)


def test_a_learnt_model_gives_the_same_episodes_batched_and_one_at_a_time() -> None:
    _assert_same(SPEC, "car", _agent(str(project_file("models/car.zip"))))


def test_a_residual_model_gives_the_same_episodes_batched_and_one_at_a_time(tmp_path: Path) -> None:
    path = tiny_model(tmp_path / "res.zip", residual=ResidualConfig(base="heuristic", scale=0.5), ppo=TINY)
    _assert_same(SPEC, "car", _agent(str(path)))


def test_a_residual_over_its_start_policy_gives_the_same_episodes_batched_and_one_at_a_time(tmp_path: Path) -> None:
    clone = tiny_model(tmp_path / "clone.zip", ppo=TINY, vehicle="drone")
    path = tiny_residual_model(tmp_path / "res.zip", clone, scale=0.3, correction_std=0.3)
    _assert_same(SPEC, "drone", _agent(str(path), "drone"))


def test_an_ensemble_gives_the_same_episodes_batched_and_one_at_a_time(tmp_path: Path) -> None:
    members = [tiny_model(tmp_path / f"m{k}.zip", ppo=TINY, seed=k, vehicle="drone") for k in range(2)]
    build_ensemble(members, tmp_path / "ens.zip")
    _assert_same(SPEC, "drone", _agent(str(tmp_path / "ens.zip"), "drone"))


@pytest.mark.parametrize(("name", "vehicle"), [("heuristic", "car"), ("human-model", "drone")])
def test_the_drivers_give_byte_identical_episodes_batched_and_one_at_a_time(name: str, vehicle: str) -> None:
    _assert_same(SPEC, vehicle, _agent(name, vehicle))


def test_the_held_out_protocol_reproduces_the_committed_driver_records() -> None:
    """The ablations' held-out maps (drawn at reset from seed 20,000,000) and their committed heuristic records:
    the first maps of pipelines/results/car/drivers.json, record for record."""
    from demo_rl.ablate.cell import evaluate_agent

    committed = json.loads(project_file("pipelines/results/car/drivers.json").read_text())["drivers"]["heuristic"]
    out = evaluate_agent(lambda env: load_agent("heuristic", "car", env), "car", ("C",), 3, 1.0, 20_000_000)
    assert out["maps"] == [r for r in committed["maps"] if r["map"] == "C"]
    assert out["random"] == committed["random"][:3]


def test_the_map_seed_protocol_is_evaluates() -> None:
    """``demo-rl evaluate``'s maps: map i generated from seed + i, its episode j reset with seed + i + j."""
    spec = EvaluationSpec(maps=("A",), random_maps=2, difficulty=0.4, seed=10_000_000, episodes=2)
    tasks = episode_tasks(spec, "car")
    assert [t.reset_seed for t in tasks] == [10_000_000, 10_000_001, 10_000_000, 10_000_001, 10_000_001, 10_000_002]
    assert [t.episode for t in tasks] == [0, 1, 0, 1, 0, 1]
    assert tasks[4].maze_map is not None
    assert tasks[4].maze_map.name == generate_map(10_000_001, 0.4, "car").name
    assert tasks[4].map_seed == 10_000_001 and tasks[0].map_seed is None


def test_the_reset_seed_protocol_runs_one_episode_per_map() -> None:
    with pytest.raises(ConfigError, match="one episode per map"):
        EvaluationSpec(random_maps=3, random_draw="reset-seed", episodes=2)
    with pytest.raises(ConfigError, match="no maps"):
        EvaluationSpec()
    with pytest.raises(ConfigError, match="stall"):
        EvaluationSpec(maps=("A",), stall_s=-1.0)


class _Still:
    """Stands still: never reaches a checkpoint."""

    def reset(self, env: Any) -> None:
        pass

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        return np.zeros(2, dtype=np.float32)


def test_the_stall_rule_ends_an_episode_without_a_new_checkpoint_as_not_finished() -> None:
    off = EvaluationSpec(maps=("C",), seed=0, time_limit_s=4.0)
    on = EvaluationSpec(maps=("C",), seed=0, time_limit_s=4.0, stall_s=1.0)
    (still_off,) = run_spec(off, "car", _Still())
    (still_on,) = run_spec(on, "car", _Still())
    assert still_off.rollout.steps == 80 and not still_off.rollout.info["success"]
    assert still_on.rollout.steps == 20 and still_on.rollout.info["stalled"]
    assert not still_on.rollout.info["success"]
    # a driver that keeps passing checkpoints is not stopped by it
    (drives,) = run_spec(
        EvaluationSpec(maps=("C",), seed=0, stall_s=3.0),
        "car",
        load_agent("heuristic", "car", make_env(off, "car", episode_tasks(off, "car")[0])),
    )
    assert drives.rollout.info["success"]


WORKER_SPEC = EvaluationSpec(
    maps=("C",), random_maps=4, difficulty=0.3, seed=20_000_000, time_limit_s=6.0, random_draw="reset-seed"
)
"""A named map and four maps drawn at reset: five episodes, split unevenly across the workers."""


@pytest.mark.parametrize(
    "agent",
    [str(project_file("models/car.zip")), "heuristic"],
)
def test_the_records_do_not_depend_on_the_number_of_worker_processes(agent: str) -> None:
    make = _agent(agent)
    alone = run_spec(WORKER_SPEC, "car", make(), workers=1)
    seen: list[int] = []
    for workers in (2, 3):
        split = run_spec(WORKER_SPEC, "car", make(), workers=workers, on_done=lambda ep: seen.append(ep.task.map_index))
        assert [ep.task for ep in split] == [ep.task for ep in alone]
        for a, b in zip(alone, split, strict=True):
            assert b.rollout.steps == a.rollout.steps > 1
            assert b.rollout.info == a.rollout.info
            assert b.maze_map.to_json() == a.maze_map.to_json()
            assert b.time_limit_s == a.time_limit_s == 6.0
        assert split[0].env is not None and split[1].env is None  # episode 1 ran in a worker
        for ep in split:
            ep.close()
    assert sorted(seen) == sorted(list(range(5)) * 2)  # every episode reported once per run
    assert sum(ep.rollout.info["success"] for ep in alone) >= 1  # not only time-outs


def test_a_traced_evaluation_keeps_its_envs_in_one_process() -> None:
    episodes = run_spec(WORKER_SPEC, "car", _agent("heuristic")(), workers=2, trace=lambda t: True)
    assert all(ep.env is not None and len(ep.rollout.positions) > 1 for ep in episodes)
    with pytest.raises(ConfigError, match="workers"):
        run_spec(WORKER_SPEC, "car", _agent("heuristic")(), workers=0)


class _FailsInAWorker:
    """Drives like the heuristic in the process that built it, raises a MapError in any other."""

    def __init__(self) -> None:
        import os

        self.pid = os.getpid()

    def reset(self, env: Any) -> None:
        import os

        from demo_rl.errors import MapError

        if os.getpid() != self.pid:
            raise MapError("map 7 is broken")

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        return np.zeros(2, dtype=np.float32)


def test_an_error_in_a_worker_is_raised_in_the_caller_as_itself() -> None:
    from demo_rl.errors import MapError

    with pytest.raises(MapError, match="map 7 is broken"):
        run_spec(WORKER_SPEC, "car", _FailsInAWorker(), workers=2)


def _workers_in_a_child(queue: Any) -> None:
    from demo_rl.agents.evaluator import default_workers

    queue.put(default_workers())


def test_a_worker_process_evaluates_in_one_process_by_default() -> None:
    import multiprocessing as mp
    import os

    from demo_rl.agents.evaluator import default_workers

    assert default_workers() == len(os.sched_getaffinity(0))
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_workers_in_a_child, args=(queue,))
    proc.start()
    assert queue.get(timeout=120) == 1
    proc.join()


class _Sealed(MapCache):
    """A map cache that fails on any new map or plan (in a worker too): what a second evaluation must not make."""

    def _put(self, key: Any, value: Any, *, new: bool = True) -> None:
        if new:
            raise MapError(f"made again: {key[0]}")
        super()._put(key, value, new=new)


@pytest.mark.parametrize(
    "spec",
    [WORKER_SPEC, EvaluationSpec(maps=("C",), random_maps=3, difficulty=0.3, seed=10_000_000, time_limit_s=6.0)],
    ids=["reset-seed", "map-seed"],
)
def test_the_map_cache_changes_no_record_and_makes_each_map_once(spec: EvaluationSpec) -> None:
    """Records with and without the cache are the same, episode by episode (positions too); a second evaluation
    on the same maps, workers included, generates and plans nothing."""
    agents = {"car.zip": _agent(str(project_file("models/car.zip"))), "heuristic": _agent("heuristic")}
    cache = MapCache()
    for k, make in enumerate(agents.values()):
        bare = run_spec(spec, "car", make(), map_cache=None, trace=lambda t: True)
        cached = run_spec(spec, "car", make(), map_cache=cache, workers=2)
        traced = run_spec(spec, "car", make(), map_cache=cache, trace=lambda t: True)
        if k == 0:
            assert len(cache) == 2 * spec.random_maps + 1  # the maps and plans the workers made joined the parent's
            cache.__class__ = _Sealed
        for a, b, c in zip(bare, cached, traced, strict=True):
            assert b.rollout.steps == a.rollout.steps == c.rollout.steps > 1
            assert b.rollout.info == a.rollout.info == c.rollout.info
            assert np.array_equal(c.rollout.positions, a.rollout.positions)
            assert b.maze_map.to_json() == a.maze_map.to_json() == c.maze_map.to_json()
            assert np.array_equal(c.env.unwrapped.checkpoints, a.env.unwrapped.checkpoints)  # type: ignore[union-attr]
        for ep in (*bare, *cached, *traced):
            ep.close()
    assert cache.hits > 0
    with pytest.raises(MapError, match="made again"):  # the seal holds in the workers too
        run_spec(spec, "car", agents["heuristic"](), map_cache=_Sealed(), workers=2)


def test_the_map_cache_is_bounded() -> None:
    cache = MapCache(capacity=3)
    first, _ = cache.generated(1, 0.2, "car")
    for seed in (2, 3):
        cache.generated(seed, 0.2, "car")
    assert len(cache) == 3  # the maps of seeds 2 and 3 and the plan of seed 3's
    again, _ = cache.generated(1, 0.2, "car")
    assert again is not first and again.to_json() == first.to_json()
    with pytest.raises(ConfigError, match="capacity"):
        MapCache(capacity=0)
