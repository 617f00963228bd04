"""Hostile GAIL ``reward_net.pt`` files: one line naming the file, never a traceback or an unpickled object."""

from __future__ import annotations

import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from demo_rl.errors import ModelError
from demo_rl.pretrain.gail import MAX_REWARD_NET_BYTES, load_reward_net_file, make_reward_net, save_reward_net

OBS = gym.spaces.Box(-1.0, 1.0, (22,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (exec, (f"open({str(self.marker)!r}, 'w').write('ran')",))


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from imitation.algorithms.adversarial.gail import RewardNetFromDiscriminatorLogit

    path = tmp_path_factory.mktemp("rn") / "reward_net.pt"
    save_reward_net(RewardNetFromDiscriminatorLogit(make_reward_net(OBS, ACT)), path)
    blob: dict[str, Any] = th.load(path, weights_only=True)
    return blob


def _drop(key: str) -> Callable[[dict[str, Any]], None]:
    def change(d: dict[str, Any]) -> None:
        del d[key]

    return change


def _drop_first_weight(d: dict[str, Any]) -> None:
    del d["state_dict"][next(iter(d["state_dict"]))]


def _edit(change: Callable[[dict[str, Any]], Any]) -> Callable[[dict[str, Any], Path], Any]:
    def make(good: dict[str, Any], marker: Path) -> Any:
        d = {**good, "state_dict": dict(good["state_dict"])}
        out = change(d)
        return d if out is None else out

    return make


CASES: dict[str, tuple[Callable[[dict[str, Any], Path], Any], str]] = {
    "missing observation_shape": (_edit(_drop("observation_shape")), "observation_shape is not a list"),
    "observation_shape a string": (
        _edit(lambda d: d.update(observation_shape="22")),
        "observation_shape is not a list",
    ),
    "observation_shape of floats": (_edit(lambda d: d.update(observation_shape=[22.0])), "not a list of whole numbers"),
    "missing action_shape": (_edit(_drop("action_shape")), "action_shape is not a list"),
    "missing state_dict": (_edit(_drop("state_dict")), "no state_dict of tensors"),
    "state_dict a list": (_edit(lambda d: d.update(state_dict=[1, 2])), "no state_dict of tensors"),
    "missing weight": (_edit(_drop_first_weight), "do not fit"),
    "huge weight": (
        _edit(lambda d: d["state_dict"].update({next(iter(d["state_dict"])): th.zeros(4000)})),
        "do not fit",
    ),
    "other version": (_edit(lambda d: d.update(version=[2])), "version"),
    "other shapes": (_edit(lambda d: d.update(observation_shape=[35])), "the env has"),
    "not a dict": (lambda good, marker: [1, 2, 3], "not a demo-rl GAIL reward net"),
    "a pickle that runs code": (
        lambda good, marker: {**good, "evil": _Payload(marker)},
        "cannot load the GAIL reward net",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_hostile_reward_net_is_one_line(case: str, saved: dict[str, Any], tmp_path: Path) -> None:
    make, needle = CASES[case]
    marker = tmp_path / "marker.txt"
    path = tmp_path / "reward_net.pt"
    th.save(make(saved, marker), path)
    with pytest.raises(ModelError) as info:
        load_reward_net_file(path, OBS, ACT)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message and needle in message, message
    assert not marker.exists()


def test_a_raw_pickle_and_an_oversized_file_are_refused_before_loading(tmp_path: Path) -> None:
    marker = tmp_path / "marker.txt"
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ModelError, match="cannot load the GAIL reward net"):
        load_reward_net_file(raw, OBS, ACT)
    big = tmp_path / "big.pt"
    with big.open("wb") as f:
        f.truncate(MAX_REWARD_NET_BYTES + 1)  # sparse: no disk spent
    with pytest.raises(ModelError, match="over the limit"):
        load_reward_net_file(big, OBS, ACT)
    assert not marker.exists()


def test_the_saved_reward_net_still_loads(saved: dict[str, Any], tmp_path: Path) -> None:
    path = tmp_path / "reward_net.pt"
    th.save(saved, path)
    net = load_reward_net_file(path, OBS, ACT)
    assert {k: v.shape for k, v in net.state_dict().items()} == {k: v.shape for k, v in saved["state_dict"].items()}
