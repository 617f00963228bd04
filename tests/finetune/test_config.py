"""The fine-tuning config's env block: one declaration of the env knobs (``MazeEnvConfig``), the training preset
(``TRAINING_ENV``) as its default, and old files with the knobs at the top level loading with the same meaning."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from demo_rl.config import from_dict, to_dict
from demo_rl.envs.config import TRAINING_ENV, MazeEnvConfig
from demo_rl.errors import ConfigError
from demo_rl.finetune.config import FinetuneConfig

RESULTS = Path(__file__).resolve().parents[2] / "pipelines" / "results"
OLD_KEYS = ("progress_reward", "stall_timeout_s", "stall_penalty")


def test_the_default_is_the_training_preset_and_the_env_keeps_the_papers_task() -> None:
    assert FinetuneConfig().env == TRAINING_ENV
    assert (TRAINING_ENV.progress_reward, TRAINING_ENV.stall_timeout_s, TRAINING_ENV.stall_penalty) == (0.3, 8.0, 5.0)
    plain = MazeEnvConfig()
    assert (plain.progress_reward, plain.stall_timeout_s, plain.stall_penalty) == (0.0, 0.0, 0.0)
    assert replace(TRAINING_ENV, **{k: getattr(plain, k) for k in OLD_KEYS}) == plain  # only the three differ


@pytest.mark.parametrize(
    "old",
    [
        {"progress_reward": 0.0, "stall_timeout_s": 0.0, "stall_penalty": 0.0},
        {"stall_timeout_s": 30.0},
        {"progress_reward": 0.1, "stall_penalty": 2.0},
        {},
    ],
)
def test_old_top_level_keys_and_the_env_block_resolve_to_the_same_env(old: dict[str, float]) -> None:
    """A file of before the block (the three keys at the top level) and one with ``env: {...}`` give equal env
    settings and equal training-env options, the keys they leave out at the preset's values."""
    before = from_dict(FinetuneConfig, {"vehicle": "drone", **old})
    after = from_dict(FinetuneConfig, {"vehicle": "drone", "env": dict(old)})
    assert before == after
    assert before.env == replace(TRAINING_ENV, **old)
    assert before.train_env_options() == after.train_env_options()
    # what the trainer gave the envs before the block: the observation and the three knobs; the rest is the
    # env's own defaults
    expected = MazeEnvConfig(observation=before.observation, **{k: getattr(before.env, k) for k in OLD_KEYS})
    options = before.train_env_options()
    assert replace(MazeEnvConfig(), **options) == expected


def test_a_run_folders_config_json_round_trips() -> None:
    cfg = from_dict(FinetuneConfig, {"env": {"stall_timeout_s": 30.0}})
    assert from_dict(FinetuneConfig, json.loads(json.dumps(to_dict(cfg)))) == cfg


def test_two_values_for_one_knob_and_fields_the_run_sets_elsewhere_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"also given as env\.stall_penalty"):
        from_dict(FinetuneConfig, {"stall_penalty": 1.0, "env": {"stall_penalty": 2.0}})
    assert from_dict(FinetuneConfig, {"stall_penalty": 2.0, "env": {"stall_penalty": 2.0}}).env.stall_penalty == 2.0
    with pytest.raises(ConfigError, match=r"env\.observation: .*top-level observation"):
        from_dict(FinetuneConfig, {"env": {"observation": {"standstill_time": True}}})
    with pytest.raises(ConfigError, match=r"env\.difficulty: .*curriculum"):
        from_dict(FinetuneConfig, {"env": {"difficulty": 0.9}})
    with pytest.raises(ConfigError, match="unknown key 'stall_limit'"):
        from_dict(FinetuneConfig, {"env": {"stall_limit": 2.0}})


@pytest.mark.parametrize(
    "path",
    sorted(RESULTS.rglob("finetune/config.json")),
    ids=lambda p: p.relative_to(RESULTS).parent.parent.as_posix(),
)
def test_committed_run_folders_load_with_their_env_settings(path: Path) -> None:
    """Every committed fine-tuning run's config.json loads with the env settings it trained on: the knobs at the top
    level (files from before the ``env`` block) or in its ``env`` block."""
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.finetune.train import _resumed_config

    raw = json.loads(path.read_text())["finetune"]
    started, _, _ = _resumed_config(path.parent, FinetuneConfig(), Curriculum.single(0.5), None)
    for key in OLD_KEYS:
        assert getattr(started.env, key) == raw.get(key, raw.get("env", {}).get(key, 0.0))


def test_a_jsrl_block_that_is_off_loads_and_one_that_turns_it_on_is_refused() -> None:
    """Jump-Start RL was removed: every committed run's block (off, the old defaults) loads as it trained; a block
    that turns it on is one line naming docs/experiments.md."""
    old = {"guide": "heuristic", "probability": 0.0, "max_guide_s": 20.0, "fade_steps": 0, "fade": "max_guide_s"}
    assert from_dict(FinetuneConfig, {"jsrl": old}) == FinetuneConfig()
    assert from_dict(FinetuneConfig, {"jsrl": {"guide": "reference"}}) == FinetuneConfig()  # off all the same
    for on in ({"probability": 0.5}, {**old, "probability": 1.0}, {"guides": "heuristic"}):
        with pytest.raises(ConfigError, match=r"^x\.jsrl: Jump-Start RL was removed.*docs/experiments\.md") as err:
            from_dict(FinetuneConfig, {"jsrl": on}, where="x")
        assert "\n" not in str(err.value)


def test_the_removed_lesson_and_gail_keys_load_at_their_old_defaults_and_refuse_other_values() -> None:
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.pretrain.config import PretrainConfig

    lesson = {"name": "a", "difficulty": 0.2}
    old = from_dict(Curriculum, {"lessons": [{**lesson, "heading_randomisation": None}]})
    assert old == from_dict(Curriculum, {"lessons": [lesson]})
    assert old.lessons[0].task()["generator"].heading_randomisation is None  # derived from the difficulty
    with pytest.raises(ConfigError, match=r"heading_randomisation was removed.*docs/experiments\.md"):
        from_dict(Curriculum, {"lessons": [{**lesson, "heading_randomisation": 0.5}]})
    assert from_dict(PretrainConfig, {"gail": {"allow_variable_horizon": True}}) == PretrainConfig()
    with pytest.raises(ConfigError, match=r"allow_variable_horizon was removed.*docs/experiments\.md"):
        from_dict(PretrainConfig, {"gail": {"allow_variable_horizon": False}})
