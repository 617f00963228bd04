"""Every hostile model zip kind of issue 34, through every command that loads an agent: one line naming the
file, exit 1, no traceback, no output written, no code run (:mod:`tests.policies.hostile_zips` builds them)."""

from __future__ import annotations

from pathlib import Path

import pytest

from demo_rl.cli.app import main
from demo_rl.errors import ModelError
from demo_rl.policies.ensemble import load_model
from demo_rl.policies.testing import tiny_model
from tests.policies.hostile_zips import KINDS, build

REPO = Path(__file__).resolve().parents[2]
DEMOS = REPO / "demos" / "car_heuristic.h5"

COMMANDS = {
    "evaluate": ["evaluate", "--agent", "{zip}", "--vehicle", "car", "--maps", "D", "--quiet"],
    "finetune --init": ["finetune", "--vehicle", "car", "--init", "{zip}", "--out", "{out}", "--steps", "64"],
    "watch": ["watch", "--agent", "{zip}", "--port", "0"],
    "record --assist": ["record", "--assist", "{zip}", "--out", "{out}.h5", "--port", "0"],
    "pretrain --init": [
        "pretrain",
        "--method",
        "hg-dagger",
        "--init",
        "{zip}",
        "--demos",
        str(DEMOS),
        "--out",
        "{out}",
    ],
    "pretrain --expert": ["pretrain", "--method", "dagger", "--vehicle", "car", "--expert", "{zip}", "--out", "{out}"],
    "ensemble": ["ensemble", "{zip}", "{good}", "--out", "{out}.zip"],
}
"""Each command that loads an agent, with ``{zip}`` the hostile file."""


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every kind's zip (built once), the valid model they come from (``good``) and the payloads' marker."""
    root = tmp_path_factory.mktemp("hostile")
    good = tiny_model(root / "good.zip", "car")
    files = {kind: build(kind, good, root / f"{kind}.zip", root / "marker.txt") for kind in KINDS}
    assert all(p.stat().st_size <= 20 << 20 for p in files.values())
    return {**files, "good": good, "marker": root / "marker.txt"}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_loader_refuses_each_kind_with_one_line_naming_the_file(kind: str, made: dict[str, Path]) -> None:
    with pytest.raises(ModelError) as info:
        load_model(made[kind])
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(made[kind])), message
    assert not made["marker"].exists()


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_command_refuses_each_kind(
    kind: str, command: str, made: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = [a.format(zip=made[kind], good=made["good"], out=out) for a in COMMANDS[command]]
    assert main(args) == 1, args
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {made[kind]}"), (kind, command, captured.err)
    assert "Traceback" not in captured.err + captured.out
    assert not made["marker"].exists()  # nothing from the file ran
    assert not any(p.exists() for p in (out, out.with_suffix(".h5"), out.with_suffix(".zip")))


@pytest.mark.parametrize(
    ("net_arch", "head", "n_obs"),
    [((8,), "gaussian", 22), ((), "gaussian", 22), ((64, 32, 16), "mixture", 23), ((512, 512, 512), "mixture", 25)],
)
def test_the_shapes_checked_before_building_are_the_built_policys(
    net_arch: tuple[int, ...], head: str, n_obs: int
) -> None:
    """:func:`expected_shapes` (what the budget and the weights are checked against) is what SB3 builds."""
    import gymnasium as gym
    import numpy as np

    from demo_rl.envs.config import ObservationConfig
    from demo_rl.policies.card import BoxSpec, ModelCard
    from demo_rl.policies.loader import build_policy, card_parameters, expected_shapes
    from demo_rl.policies.ppo import PPOConfig

    ppo = PPOConfig(net_arch=net_arch, action_head=head, mixture_components=3)  # type: ignore[arg-type]
    obs = gym.spaces.Box(-1.0, 1.0, (n_obs,), np.float32)
    act = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    card = ModelCard("car", ObservationConfig(), ppo, BoxSpec.of(obs), BoxSpec.of(act))
    built = {k: tuple(v.shape) for k, v in build_policy(ppo, obs, act).state_dict().items()}
    assert expected_shapes(card) == built
    assert card_parameters(card) == sum(int(np.prod(s)) for s in built.values())
