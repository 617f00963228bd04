"""Episode → imitation TrajectoryWithRew, and map labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from imitation.data.rollout import flatten_trajectories
from imitation.data.types import TrajectoryWithRew

from demo_rl.data import DemoWriter, load_demos, map_label
from demo_rl.data.testing import synthetic_metadata, write_episode


def test_to_trajectories_is_accepted_by_imitation(demo_file: Path) -> None:
    demos = load_demos(demo_file)
    trajs = demos.to_trajectories()
    assert len(trajs) == 3 and all(isinstance(t, TrajectoryWithRew) for t in trajs)
    for traj, ep in zip(trajs, demos.episodes, strict=True):
        assert traj.obs.dtype == np.float32 and traj.obs.shape == (11, 22)
        assert traj.acts.dtype == np.float32 and traj.acts.shape == (10, 2)
        assert traj.rews.dtype == np.float32 and traj.infos is None
        assert traj.terminal == bool(ep.terminations[-1])
        np.testing.assert_array_equal(traj.obs, ep.observations)
    assert [t.terminal for t in trajs] == [True, True, False]  # episode 2 was truncated
    transitions = flatten_trajectories(trajs)
    assert len(transitions) == 30 and transitions.obs.shape == (30, 22)
    np.testing.assert_array_equal(transitions.dones.nonzero()[0], [9, 19])  # truncation is not done


def test_infos_become_one_dict_per_step(tmp_path: Path) -> None:
    path = tmp_path / "i.h5"
    with DemoWriter(path, synthetic_metadata(info_keys=("progress", "speed"))) as w:
        write_episode(w, np.random.default_rng(0), steps=3)
    traj = load_demos(path).episodes[0].to_trajectory()
    assert traj.infos is not None and list(traj.infos) == [
        {"progress": 1.0, "speed": 1.0},
        {"progress": 2.0, "speed": 2.0},
        {"progress": 3.0, "speed": 3.0},
    ]
    assert len(flatten_trajectories([traj])) == 3


def test_map_label() -> None:
    assert map_label("B") == "B"
    assert map_label('{"name": "random-d3", "obstacles": []}') == "random-d3"
    assert map_label('{"obstacles": []}') == "<inline>"
    assert map_label("{broken") == "<inline>"
