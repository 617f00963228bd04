from pathlib import Path

import numpy as np
import pytest

from demo_rl.errors import ConfigError
from demo_rl.finetune.curriculum import Completion, Curriculum, CurriculumTracker, Lesson


def _curriculum(**kw: object) -> Curriculum:
    comp = Completion(measure="success_rate", threshold=0.8, min_lesson_length=10, smoothing=0.5)
    lessons = tuple(Lesson(name=n, difficulty=d, completion=comp) for n, d in (("a", 0.1), ("b", 0.5), ("c", 1.0)))
    return Curriculum(lessons=lessons, **kw)  # type: ignore[arg-type]


def test_promotion_needs_min_length_and_threshold() -> None:
    tr = CurriculumTracker(_curriculum())
    for i in range(9):
        assert tr.record(success=True, episode_return=1.0, lesson_index=0, step=i) is None
    assert tr.record(success=True, episode_return=1.0, lesson_index=0, step=9) == "promote"
    assert tr.state.lesson == 1 and tr.state.episodes_in_lesson == 0
    assert tr.state.history[-1] == {
        "step": 9,
        "episode": 10,
        "from": "a",
        "to": "b",
        "reason": "promote",
        "smoothed": 1.0,
    }


def test_failures_keep_the_lesson_and_the_last_lesson_never_completes() -> None:
    tr = CurriculumTracker(_curriculum())
    for i in range(50):
        assert tr.record(success=i % 2 == 0, episode_return=0.0, lesson_index=0, step=i) is None
    tr.state.lesson = 2
    for i in range(50):
        assert tr.record(success=True, episode_return=0.0, lesson_index=2, step=i) is None


def test_demotion_when_success_collapses() -> None:
    tr = CurriculumTracker(_curriculum(demotion_threshold=0.2))
    tr.state.lesson = 1
    results = [tr.record(success=False, episode_return=0.0, lesson_index=1, step=i) for i in range(10)]
    assert results[-1] == "demote" and tr.state.lesson == 0


def test_episodes_of_other_lessons_do_not_count() -> None:
    tr = CurriculumTracker(_curriculum())
    for i in range(20):
        tr.record(success=True, episode_return=0.0, lesson_index=1, step=i)
    assert tr.state.lesson == 0 and tr.state.episodes_in_lesson == 0 and tr.state.total_episodes == 20


def test_rehearsal_samples_earlier_lessons() -> None:
    tr = CurriculumTracker(_curriculum(rehearsal=0.3))
    tr.state.lesson = 2
    rng = np.random.default_rng(0)
    draws = [tr.sample_lesson(rng) for _ in range(2000)]
    frac = np.mean([d < 2 for d in draws])
    assert 0.25 < frac < 0.35 and set(draws) == {0, 1, 2}


def test_reward_measure() -> None:
    comp = Completion(measure="reward", threshold=5.0, min_lesson_length=3, smoothing=0.0)
    cur = Curriculum(lessons=(Lesson("a", 0.1, completion=comp), Lesson("b", 0.2)))
    tr = CurriculumTracker(cur)
    assert tr.record(success=False, episode_return=4.0, lesson_index=0, step=0) is None
    assert tr.record(success=False, episode_return=4.0, lesson_index=0, step=1) is None
    assert tr.record(success=False, episode_return=6.0, lesson_index=0, step=2) == "promote"


def test_yaml_loading_rejects_unknown_keys(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("lessons:\n  - name: a\n    difficulty: 0.2\n    completion: {measure: success_rate, treshold: 0.8}\n")
    with pytest.raises(ConfigError, match=r"unknown key 'treshold'"):
        Curriculum.from_yaml(p)
    p.write_text("lessons:\n  - name: a\n    difficulty: 1.5\n")
    with pytest.raises(ConfigError, match="difficulty must be in"):
        Curriculum.from_yaml(p)


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_shipped_curricula_load(vehicle: str) -> None:
    from demo_rl.config import project_file

    cur = Curriculum.from_yaml(project_file(f"pipelines/curricula/{vehicle}.yaml"))
    diffs = [lesson.difficulty for lesson in cur.lessons]
    assert diffs == sorted(diffs) and diffs[-1] == 1.0


def test_lessons_can_mix_in_serpentine_maps(tmp_path: Path) -> None:
    from demo_rl.envs.drone import DroneMazeEnv

    p = tmp_path / "c.yaml"
    p.write_text("lessons:\n  - {name: hairpins, difficulty: 0.5, serpentine_fraction: 1.0}\n")
    lesson = Curriculum.from_yaml(p).lessons[0]
    env = DroneMazeEnv(map=None)
    env.set_task(**lesson.task())
    env.reset(seed=3)
    assert env.maze_map.name.startswith("serpentine-d0.50")
    p.write_text("lessons:\n  - {name: hairpins, difficulty: 0.5, serpentine_fraction: 2}\n")
    with pytest.raises(ConfigError, match="serpentine_fraction"):
        Curriculum.from_yaml(p)
