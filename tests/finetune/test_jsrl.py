"""Jump-Start RL: the handover observation is the guide's own at that step, probability 0 changes nothing, the same
seed gives the same handovers, guided episodes are marked in the logs, and a run with it trains and resumes."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch as th

from demo_rl.drivers import make_driver
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.errors import ConfigError
from demo_rl.finetune.config import FinetuneConfig, JSRLConfig, PPOConfig, ResidualConfig
from demo_rl.finetune.curriculum import Completion, Curriculum, CurriculumTracker, Lesson
from demo_rl.finetune.jsrl import JumpStartSchedule, JumpStartWrapper
from demo_rl.finetune.train import finetune
from demo_rl.policies.loader import load_policy

CLOCK = {"standstill_time": True, "standstill_hold": 0.5, "standstill_scale": 8.0}


@pytest.mark.parametrize(("cls", "guide"), [(CarMazeEnv, "heuristic"), (CarMazeEnv, "heuristic-quantised")])
def test_the_first_observation_is_the_guides_own_at_the_handover(cls: type, guide: str) -> None:
    """With probability 1 the episode starts where the guide's own episode is after k steps: the same observation
    (standstill clock included), time, checkpoints; and it goes on exactly as the guide's episode would."""
    wrapped = JumpStartWrapper(
        cls(map=None, difficulty=0.8, observation=CLOCK), JSRLConfig(guide=guide, probability=1.0, max_guide_s=10.0)
    )
    for seed in range(10):
        obs, info = wrapped.reset(seed=seed)
        if info["jsrl_guided_s"] > 0:
            break
    k = round(info["jsrl_guided_s"] / 0.05)
    assert 0 < k <= 200 and info["time_s"] == info["jsrl_guided_s"]
    ref = cls(map=None, difficulty=0.8, observation=CLOCK)
    ref_obs, _ = ref.reset(seed=seed)
    driver = make_driver("heuristic", cls.vehicle, ref, quantise=guide.endswith("-quantised"))
    driver.reset(ref)
    for _ in range(k):
        ref_obs, *_, ref_info = ref.step(driver.act(ref_obs, ref))
    assert np.array_equal(obs, ref_obs)
    assert {key: info[key] for key in ref_info} == ref_info
    for t in range(40):  # the state behind the observation is the same too
        a = np.array([np.sin(t / 5), 0.5], dtype=np.float32)
        o1, r1, *_ = wrapped.step(a)
        o2, r2, *_ = ref.step(a)
        assert np.array_equal(o1, o2) and r1 == r2


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_probability_zero_changes_nothing_and_the_maps_are_the_envs_own(cls: type) -> None:
    def run(env: object, steps: int = 400) -> list:
        out = []
        obs, info = env.reset(seed=3)  # type: ignore[attr-defined]
        out.append((obs.copy(), info["map"]))
        for t in range(steps):
            obs, r, te, tr, info = env.step(np.array([1.0, np.cos(t / 9)], dtype=np.float32))  # type: ignore[attr-defined]
            out.append((obs.copy(), r))
            if te or tr or t % 100 == 99:
                obs, info = env.reset()  # type: ignore[attr-defined]
                out.append((obs.copy(), info["map"]))
        return out

    plain = run(cls(map=None, difficulty=0.5))
    off = run(JumpStartWrapper(cls(map=None, difficulty=0.5), JSRLConfig(probability=0.0)))
    assert len(plain) == len(off) and all(
        np.array_equal(a[0], b[0]) and a[1] == b[1] for a, b in zip(plain, off, strict=True)
    )
    # With the guide, the episodes start elsewhere, but on the same maps: its draws are not the env's.
    on = JumpStartWrapper(cls(map=None, difficulty=0.5), JSRLConfig(probability=1.0, max_guide_s=2.0))
    ref = cls(map=None, difficulty=0.5)
    maps = [(on.reset(seed=3)[1]["map"], ref.reset(seed=3)[1]["map"])]
    maps += [(on.reset()[1]["map"], ref.reset()[1]["map"]) for _ in range(4)]
    assert all(a == b for a, b in maps) and len({a for a, _ in maps}) == 5


def test_the_same_seed_gives_the_same_handovers_and_the_fade_shrinks_them() -> None:
    def handovers(seed: int, schedule: JumpStartSchedule | None = None) -> list[float]:
        env = JumpStartWrapper(
            CarMazeEnv(map="C"), JSRLConfig(probability=0.5, max_guide_s=4.0, fade_steps=1000), schedule
        )
        out = [env.reset(seed=seed)[1]["jsrl_guided_s"]]
        return out + [env.reset()[1]["jsrl_guided_s"] for _ in range(7)]

    a, b, c = handovers(1), handovers(1), handovers(2)
    assert a == b and a != c and 0 < sum(x > 0 for x in a) < 8 and max(a) <= 4.0
    assert all(x == pytest.approx(round(x / 0.05) * 0.05) for x in a)  # whole control steps
    half = handovers(1, JumpStartSchedule(500))  # halfway through the fade: the same draws, half the horizon
    assert all(x <= 2.0 for x in half) and sum(x > 0 for x in half) == sum(x > 0 for x in a)
    assert handovers(1, JumpStartSchedule(1000)) == [0.0] * 8
    only_p = JSRLConfig(probability=0.5, max_guide_s=4.0, fade_steps=1000, fade="probability")
    assert only_p.at(500) == (0.25, 4.0) and only_p.at(2000) == (0.0, 4.0)


def test_a_guide_that_finishes_before_the_handover_restarts_the_same_episode_unguided() -> None:
    env = JumpStartWrapper(CarMazeEnv(map="C"), JSRLConfig(probability=1.0, max_guide_s=150.0))
    ref = CarMazeEnv(map="C")
    for seed in range(20):  # the heuristic finishes map C in about 12 s: most handovers come after that
        obs, info = env.reset(seed=seed)
        if env.restarts:
            break
    assert env.restarts == 1 and info["jsrl_guided_s"] == 0.0 and info["time_s"] == 0.0
    assert np.array_equal(obs, ref.reset(seed=seed)[0])


def test_guided_episodes_count_for_success_but_not_for_the_time_means() -> None:
    from demo_rl.finetune.callbacks import CurriculumCallback

    cur = Curriculum(lessons=(Lesson("a", 0.0),))
    cb = CurriculumCallback(CurriculumTracker(cur))
    done = {"success": True, "episode_return": 5.0, "lesson": 0, "collisions": 1}
    cb.locals = {
        "dones": [True, True, True],
        "infos": [
            {**done, "time_s": 12.0, "jsrl_guided_s": 8.0},
            {**done, "time_s": 20.0, "jsrl_guided_s": 0.0},
            {**done, "success": False, "time_s": 30.0, "collisions": 3},
        ],
    }
    cb._on_step()
    s = cb.summary()
    assert s["success_rate"] == pytest.approx(2 / 3) and s["guided_rate"] == pytest.approx(1 / 3)
    assert s["episode_time_s"] == 25.0 and s["episode_collisions"] == 2.0
    assert cb.tracker.state.total_episodes == 3


def test_the_settings_are_checked() -> None:
    assert JSRLConfig(guide="heuristic-quantised").guide == "heuristic-quantised"
    assert JSRLConfig(guide="reference-quantised").enabled is False
    for bad, message in (
        ({"guide": "human"}, "unknown driver 'human'"),
        ({"probability": 1.5}, r"probability must be in \[0, 1\]"),
        ({"max_guide_s": 0.0}, "max_guide_s must be a positive"),
        ({"fade_steps": -1}, "fade_steps must be"),
    ):
        with pytest.raises(ConfigError, match=message):
            JSRLConfig(**bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"residual\.base and jsrl"):
        FinetuneConfig(jsrl=JSRLConfig(probability=0.5), residual=ResidualConfig(base="heuristic"))


def _cfg(**kw: object) -> FinetuneConfig:
    """Tiny rollouts, episodes that end every few seconds (stall limit 3 s), guided starts of up to 2 s that fade
    out by the end."""
    ppo = PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=2, net_arch=(16, 16), gamma=0.995)
    base: dict[str, object] = {
        "steps": 384,
        "seed": 4,
        "ppo": ppo,
        "checkpoint_every": 64,
        "stall_timeout_s": 3.0,
        "jsrl": JSRLConfig(probability=0.7, max_guide_s=2.0, fade_steps=600),
        "observation": {"standstill_time": True},
    }
    base.update(kw)
    from demo_rl.config import from_dict, to_dict

    return from_dict(FinetuneConfig, {k: to_dict(v) for k, v in base.items()})


def test_a_run_with_jump_starts_trains_and_resumes_exactly(tmp_path: Path) -> None:
    """Stopped at a checkpoint and resumed, a Jump-Start RL run makes the same updates as an uninterrupted one: the
    episodes in progress are replayed with the same handovers (the fade included) and the guides' generators are
    restored."""
    quiet = {"progress_bar": False, "echo": lambda s: None}
    comp = Completion(measure="reward", threshold=-100.0, min_lesson_length=3)
    cur = Curriculum(lessons=(Lesson("a", 0.3, completion=comp), Lesson("b", 0.5)), rehearsal=0.3)
    finetune(_cfg(), cur, tmp_path / "whole", **quiet)  # type: ignore[arg-type]
    finetune(_cfg(steps=192), cur, tmp_path / "split", **quiet)  # type: ignore[arg-type]
    state = json.loads((tmp_path / "split" / "checkpoints" / "step_192.json").read_text())
    assert all(e["jsrl"] is not None for e in state["episodes"]) and all(state["rng"]["jsrl_rngs"])
    finetune(_cfg(), cur, tmp_path / "split", resume=True, steps=384, **quiet)  # type: ignore[arg-type]
    for name in ("model.zip", "checkpoints/step_256.zip", "checkpoints/step_384.zip"):
        a, b = (dict(load_policy(tmp_path / d / name).policy.state_dict()) for d in ("whole", "split"))
        assert all(th.equal(a[k], b[k]) for k in a), name
    rows = [(tmp_path / d / "progress.csv").read_text().splitlines() for d in ("whole", "split")]
    strip = [[",".join(r.split(",")[:-2]) for r in rs] for rs in rows]  # without fps and wall_s
    assert strip[0] == strip[1] and "guided_rate" in rows[0][0].split(",")
    guided = [json.loads(r)["guided_rate"] for r in (tmp_path / "whole" / "progress.jsonl").read_text().splitlines()]
    assert max(g for g in guided if g == g) > 0  # some episodes did start with the guide
    saved = json.loads((tmp_path / "whole" / "config.json").read_text())["finetune"]
    assert saved["jsrl"]["probability"] == 0.7
