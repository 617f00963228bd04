import json
from pathlib import Path

import numpy as np
import pytest

from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.config import FinetuneConfig, GAILRewardConfig, PPOConfig
from demo_rl.finetune.curriculum import Curriculum
from demo_rl.finetune.gail_reward import faded_strength, load_reward_net, wrap_with_gail_reward
from demo_rl.finetune.train import finetune
from demo_rl.pretrain.config import GAILConfig, PretrainConfig
from demo_rl.pretrain.run import pretrain
from demo_rl.pretrain.testing import write_scripted_demos

SMALL = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(32, 32))


@pytest.fixture(scope="module")
def gail_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("gail")
    demos = write_scripted_demos(root / "car.h5", "car", episodes=4)
    cfg = PretrainConfig(
        method="gail",
        ppo=SMALL,
        gail=GAILConfig(total_timesteps=256, demo_batch_size=128, n_disc_updates_per_round=1),
        eval_maps=(),
    )
    pretrain(cfg, [demos], root / "run", progress_bar=False, echo=lambda s: None)
    return root / "run"


def test_strength_fades_linearly_to_zero() -> None:
    cfg = GAILRewardConfig(strength=0.4, fade_steps=1000)
    assert [faded_strength(cfg, s) for s in (0, 500, 1000, 5000)] == pytest.approx([0.4, 0.2, 0.0, 0.0])
    assert faded_strength(GAILRewardConfig(strength=0.3), 10**9) == 0.3  # fade_steps 0: constant


def test_wrapper_adds_the_scaled_normalised_discriminator_reward(gail_run: Path) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.envs.config import TRAINING_OBSERVATION

    def venv() -> DummyVecEnv:  # the observation pretraining observed
        v = DummyVecEnv([lambda: CarMazeEnv(map="C", observation=TRAINING_OBSERVATION)])
        v.seed(5)
        return v

    plain = venv()
    net = load_reward_net(gail_run / "reward_net.pt", plain.observation_space, plain.action_space)
    mixed = wrap_with_gail_reward(venv(), net, strength=0.5)
    plain.reset()
    mixed.reset()
    diffs = []
    for k in range(40):
        a = np.array([[1.0, np.sin(k / 5)]], dtype=np.float32)
        _, r_env, _, _ = plain.step(a)
        _, r_mix, _, infos = mixed.step(a)
        assert infos[0]["original_env_rew"] == pytest.approx(float(r_env[0]))
        g = infos[0]["gail_rew"]
        assert r_mix[0] - r_env[0] == pytest.approx(
            0.5 * (g - mixed.rms.mean) / np.sqrt(mixed.rms.var + 1e-8), abs=1e-5
        )
        diffs.append(r_mix[0] - r_env[0])
    assert np.std(diffs) > 0  # the discriminator's reward really enters


def test_finetune_keeps_a_fading_gail_reward_and_resumes_it(gail_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "ft"
    cfg = FinetuneConfig(
        steps=256,
        seed=1,
        ppo=SMALL,
        checkpoint_every=128,
        gail_reward=GAILRewardConfig(strength=0.5, fade_steps=384),
    )
    msgs: list[str] = []
    finetune(cfg, Curriculum.single(0.2), out, init=gail_run, progress_bar=False, echo=msgs.append)
    assert any("GAIL reward from" in m for m in msgs)
    first = json.loads((out / "checkpoints" / "step_256.json").read_text())["extras"]["gail_reward"]["gail_rms"]
    assert first["count"] > 256 and first["var"] > 0
    # Resume with only --steps: the run keeps its init, its GAIL reward and the running normalisation.
    (out / "model.zip").unlink()
    again = FinetuneConfig(steps=512, ppo=SMALL)
    finetune(again, Curriculum.single(0.2), out, resume=True, steps=512, progress_bar=False, echo=msgs.append)
    second = json.loads((out / "checkpoints" / "step_512.json").read_text())["extras"]["gail_reward"]["gail_rms"]
    assert second["count"] == pytest.approx(first["count"] + 256)


def test_gail_reward_input_errors(gail_run: Path, tmp_path: Path) -> None:
    cfg = FinetuneConfig(steps=128, ppo=SMALL, gail_reward=GAILRewardConfig(strength=0.5))
    with pytest.raises(ConfigError, match="needs a GAIL reward net"):
        finetune(cfg, Curriculum.single(0.2), tmp_path / "a", progress_bar=False, echo=lambda s: None)
    no_net = tmp_path / "bc_like"
    no_net.mkdir()
    (no_net / "policy.zip").write_bytes((gail_run / "policy.zip").read_bytes())
    with pytest.raises(ConfigError, match=r"has no reward_net\.pt"):
        finetune(cfg, Curriculum.single(0.2), tmp_path / "b", init=no_net, progress_bar=False, echo=lambda s: None)
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"not a torch file")
    bad = FinetuneConfig(steps=128, ppo=SMALL, gail_reward=GAILRewardConfig(strength=0.5, reward_net=str(broken)))
    with pytest.raises(ModelError, match="cannot load the GAIL reward net"):
        finetune(bad, Curriculum.single(0.2), tmp_path / "c", progress_bar=False, echo=lambda s: None)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


class _Evil:
    """Unpickling this writes a file: what a hostile pickled "reward net" could do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (Path.write_text, (str(self.marker), "pwned"))  # type: ignore[return-value]


def test_a_pickled_reward_net_is_refused_without_running_it(gail_run: Path, tmp_path: Path) -> None:
    """reward_net.pt holds tensors and numbers only; a file that needs unpickling is refused and never runs."""
    import torch as th

    from demo_rl.envs.car import CarMazeEnv

    saved = th.load(gail_run / "reward_net.pt", weights_only=True)  # the saved net is weights only
    assert saved["format"] == "demo-rl-gail-reward-net" and "state_dict" in saved
    marker = tmp_path / "marker.txt"
    evil = tmp_path / "evil.pt"
    th.save({"format": "demo-rl-gail-reward-net", "net": _Evil(marker)}, evil)
    env = CarMazeEnv(map="C")
    with pytest.raises(ModelError, match="cannot load the GAIL reward net"):
        load_reward_net(evil, env.observation_space, env.action_space)
    assert not marker.exists()
