import json
import shutil
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch as th

from demo_rl.envs.config import TRAINING_ENV, TRAINING_OBSERVATION, MazeEnvConfig, ObservationConfig
from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.config import FinetuneConfig, PPOConfig, RegulariserConfig, WarmupConfig
from demo_rl.finetune.curriculum import Completion, Curriculum, Lesson
from demo_rl.finetune.train import finetune
from demo_rl.policies.loader import load_policy

TINY = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(32, 32))


def _cfg(**kw: object) -> FinetuneConfig:
    base = {"steps": 512, "seed": 3, "ppo": TINY, "checkpoint_every": 256}
    base.update(kw)
    return FinetuneConfig(**base)  # type: ignore[arg-type]


def _cur() -> Curriculum:
    comp = Completion(threshold=0.5, min_lesson_length=1)
    return Curriculum(lessons=(Lesson("a", 0.0, completion=comp), Lesson("b", 0.5)))


def test_from_scratch_writes_the_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    final = finetune(_cfg(), _cur(), out, progress_bar=False, echo=lambda s: None)
    assert final == out / "model.zip" and final.exists()
    for name in ("config.json", "meta.json", "progress.csv", "progress.jsonl", "curve.png"):
        assert (out / name).exists(), name
    rows = (out / "progress.csv").read_text().splitlines()
    assert rows[0].startswith("steps,episodes,lesson") and len(rows) == 1 + 4
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seed"] == 3 and "torch" in meta["versions"]
    from stable_baselines3 import PPO

    assert PPO.load(final).num_timesteps == 512  # the final model is still a plain SB3 PPO zip
    card = load_policy(final).card
    # Fine-tuning observes the paper's observation plus the standstill clock unless told otherwise.
    assert (card.vehicle, card.observation, card.residual.enabled) == ("car", TRAINING_OBSERVATION, False)
    assert card.policy.net_arch == (32, 32) and card.observation_space.shape == (23,)
    assert (card.recipe["stage"], card.recipe["steps"], card.recipe["init"]) == ("finetune", 512, None)
    # The checkpoints keep the optimiser's moments (a resume needs them); the final model has a fresh optimiser.
    assert _optimiser_state(out / "checkpoints" / "step_512.zip")["state"]
    assert not _optimiser_state(final)["state"]
    assert load_policy(out / "checkpoints" / "step_512.zip").card.recipe["steps"] == 512
    with pytest.raises(ConfigError, match="already holds a run"):
        finetune(_cfg(), _cur(), out, progress_bar=False, echo=lambda s: None)


def _optimiser_state(path: Path) -> dict:
    import io

    with zipfile.ZipFile(path) as zf:
        return th.load(io.BytesIO(zf.read("policy.optimizer.pth")), weights_only=True)


def test_same_seed_same_run(tmp_path: Path) -> None:
    finetune(_cfg(), _cur(), tmp_path / "a", progress_bar=False, echo=lambda s: None)
    finetune(_cfg(), _cur(), tmp_path / "b", progress_bar=False, echo=lambda s: None)
    pa, pb = load_policy(tmp_path / "a" / "model.zip"), load_policy(tmp_path / "b" / "model.zip")
    for (ka, va), (_, vb) in zip(pa.policy.state_dict().items(), pb.policy.state_dict().items(), strict=True):
        assert th.equal(va, vb), ka


def test_resume_restores_lesson_and_step_count(tmp_path: Path) -> None:
    out = tmp_path / "run"
    finetune(_cfg(steps=256), _cur(), out, progress_bar=False, echo=lambda s: None)
    state = json.loads((out / "checkpoints" / "step_256.json").read_text())
    state["curriculum"]["lesson"] = 1  # pretend the run had been promoted before it stopped
    (out / "checkpoints" / "step_256.json").write_text(json.dumps(state))
    (out / "checkpoints" / "step_256.zip").rename(out / "checkpoints" / "step_256.zip")
    msgs: list[str] = []
    finetune(_cfg(), _cur(), out, resume=True, steps=512, progress_bar=False, echo=msgs.append)
    assert any(m.startswith(f"extending {out} from 256 to 512 steps") and "lesson b" in m for m in msgs), msgs
    assert json.loads((out / "config.json").read_text())["finetune"]["steps"] == 512  # its new total
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    steps = [r["steps"] for r in rows]
    assert steps == sorted(steps) and steps[-1] == 512 and steps[0] == 128
    assert rows[-1]["lesson_name"] == "b"


def test_time_limit_stops_and_finalises_a_resumable_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    msgs: list[str] = []
    finetune(_cfg(steps=10**7), _cur(), out, progress_bar=False, echo=msgs.append, max_minutes=0.0)
    assert any("stopped at the 0-minute limit" in m for m in msgs)
    assert (out / "model.zip").exists()
    (stopped,) = [int(p.stem.split("_")[1]) for p in (out / "checkpoints").glob("step_*.json")]
    assert 0 < stopped < 10**7  # it stopped long before --steps
    (out / "model.zip").unlink()
    finetune(_cfg(), _cur(), out, resume=True, steps=stopped + 256, progress_bar=False, echo=msgs.append)
    assert (out / "checkpoints" / f"step_{stopped + 256}.json").exists() and (out / "model.zip").exists()


def test_resume_without_checkpoint_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="nothing to resume"):
        finetune(_cfg(), _cur(), tmp_path / "none", resume=True, progress_bar=False, echo=lambda s: None)


def _scratch_policy(tmp_path: Path) -> Path:
    finetune(_cfg(steps=128), _cur(), tmp_path / "init", progress_bar=False, echo=lambda s: None)
    return tmp_path / "init" / "model.zip"


def test_warmup_freezes_the_actor_and_trains_the_critic(tmp_path: Path) -> None:
    init = _scratch_policy(tmp_path)
    before = load_policy(init).policy.state_dict()
    # 256 steps = 2 rollouts of 128, both inside the 3-rollout warm-up.
    finetune(
        _cfg(steps=256, warmup=WarmupConfig(rollouts=3)),
        _cur(),
        tmp_path / "ft",
        init=init,
        progress_bar=False,
        echo=lambda s: None,
    )
    after = load_policy(tmp_path / "ft" / "model.zip").policy.state_dict()
    actor = [k for k in before if k.startswith(("mlp_extractor.policy_net", "action_net")) or k == "log_std"]
    critic = [k for k in before if k.startswith(("mlp_extractor.value_net", "value_net"))]
    assert actor and critic
    assert all(th.equal(before[k], after[k]) for k in actor)
    assert any(not th.equal(before[k], after[k]) for k in critic)


def test_init_std_sets_the_pretrained_policys_std_and_the_kl_reference_has_it(tmp_path: Path) -> None:
    init = _scratch_policy(tmp_path)
    before = load_policy(init).policy.state_dict()
    assert not np.allclose(before["log_std"].numpy(), np.log(0.05))
    reg = RegulariserConfig(kind="kl", strength=1.0, fade_steps=1000)
    cfg = _cfg(steps=256, warmup=WarmupConfig(rollouts=3), regulariser=reg, init_std=0.05)
    finetune(cfg, _cur(), tmp_path / "ft", init=init, progress_bar=False, echo=lambda s: None)
    after = load_policy(tmp_path / "ft" / "model.zip").policy.state_dict()
    # The warm-up froze the actor: its std is the one init_std set, and every other actor weight the zip's.
    assert np.allclose(np.exp(after["log_std"].numpy()), 0.05)
    assert all(th.equal(before[k], after[k]) for k in before if k.startswith("mlp_extractor.policy_net"))
    from demo_rl.finetune.curriculum import CurriculumTracker
    from demo_rl.finetune.train import build_model
    from demo_rl.finetune.vec import LeanDummyVecEnv, make_env_fns

    fns = make_env_fns("car", 2, CurriculumTracker(_cur()), 0, env_kwargs={"observation": cfg.observation})
    venv = LeanDummyVecEnv(fns)
    model = build_model(cfg, venv, tmp_path / "probe", init, None)
    assert np.allclose(np.exp(model._reference_policy.log_std.detach().numpy()), 0.05)
    with pytest.raises(ConfigError, match="needs --init"):
        finetune(_cfg(init_std=0.05), _cur(), tmp_path / "x", progress_bar=False, echo=lambda s: None)
    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(ConfigError, match="init_std must be a positive number"):
            _cfg(init_std=bad)
    assert not (tmp_path / "x").exists()


def test_kl_regulariser_and_mismatched_init(tmp_path: Path) -> None:
    init = _scratch_policy(tmp_path)
    finetune(
        _cfg(steps=256, regulariser=RegulariserConfig(kind="kl", strength=1.0, fade_steps=1000)),
        _cur(),
        tmp_path / "kl",
        init=init,
        progress_bar=False,
        echo=lambda s: None,
    )
    big = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(64, 64))
    with pytest.raises(ModelError, match="net_arch differs"):
        finetune(_cfg(ppo=big), _cur(), tmp_path / "bad", init=init, progress_bar=False, echo=lambda s: None)
    from demo_rl.finetune.config import ResidualConfig

    # The init policy's card must fit the run: vehicle, observation, residual setting, action head.
    mixture = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(32, 32), action_head="mixture")
    for i, (cfg, message) in enumerate(
        [
            (_cfg(vehicle="drone"), r"model\.zip: a car model cannot drive the drone$"),
            (
                _cfg(observation=ObservationConfig(lidar=False)),
                r"model\.zip: the model observes lidar, standstill clock \(hold 0\.5 s, scale 8 s\), this run gives "
                r"no lidar \(set observation",
            ),
            (
                _cfg(residual=ResidualConfig(base="heuristic")),
                r"model\.zip: the model is an ordinary policy, this run trains a residual of the heuristic driver "
                r"at scale 0\.5 \(set residual",
            ),
            (_cfg(ppo=mixture), r"model\.zip: the model has a gaussian action head, this run a mixture one"),
        ]
    ):
        with pytest.raises(ModelError, match=message):
            finetune(cfg, _cur(), tmp_path / f"bad{i}", init=init, progress_bar=False, echo=lambda s: None)
    # A zip without a card (SB3's own, or an older demo-rl's) is refused before anything is unpickled.
    uncarded = tmp_path / "uncarded.zip"
    with zipfile.ZipFile(init) as zin, zipfile.ZipFile(uncarded, "w") as zout:
        for info in zin.infolist():
            if info.filename != "card.json":
                zout.writestr(info, zin.read(info.filename))
    with pytest.raises(ModelError, match=r"uncarded\.zip: no card\.json model card"):
        finetune(_cfg(), _cur(), tmp_path / "bad4", init=uncarded, progress_bar=False, echo=lambda s: None)
    assert not (tmp_path / "bad").exists()  # no folder from a failed start
    assert not any((tmp_path / f"bad{i}").exists() for i in range(5))


def test_bc_regulariser_uses_the_demos(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    demos = (rng.normal(size=(300, 23)).astype(np.float32), rng.uniform(-1, 1, size=(300, 2)).astype(np.float32))
    finetune(
        _cfg(steps=256, regulariser=RegulariserConfig(kind="bc", strength=1.0, fade_steps=10_000, batch_size=32)),
        _cur(),
        tmp_path / "bc",
        demos=demos,
        progress_bar=False,
        echo=lambda s: None,
    )
    with pytest.raises(ConfigError, match="needs demonstrations"):
        finetune(
            _cfg(regulariser=RegulariserConfig(kind="bc")),
            _cur(),
            tmp_path / "x",
            progress_bar=False,
            echo=lambda s: None,
        )
    # Once the term has faded to zero a resume needs no demos; before that it does.
    faded = _cfg(steps=256, regulariser=RegulariserConfig(kind="bc", strength=1.0, fade_steps=128, batch_size=32))
    finetune(faded, _cur(), tmp_path / "faded", demos=demos, progress_bar=False, echo=lambda s: None)
    finetune(_cfg(), _cur(), tmp_path / "faded", resume=True, steps=384, progress_bar=False, echo=lambda s: None)
    assert json.loads((tmp_path / "faded" / "progress.jsonl").read_text().splitlines()[-1])["steps"] == 384
    with pytest.raises(ConfigError, match="needs demonstrations"):
        finetune(_cfg(), _cur(), tmp_path / "bc", resume=True, steps=512, progress_bar=False, echo=lambda s: None)


def test_training_envs_end_stalled_episodes_and_old_runs_resume_without(tmp_path: Path) -> None:
    """The config's stall limit reaches the training envs (an untrained policy stalls, progress logs the rate); a run
    whose config.json predates the stall and shaping fields resumes with them off, as it was trained."""
    out = tmp_path / "run"
    cfg = _cfg(steps=1024, env=replace(TRAINING_ENV, stall_timeout_s=2.0, progress_reward=0.0))
    finetune(cfg, _cur(), out, progress_bar=False, echo=lambda s: None)
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    # Without the limit no episode of an untrained car ends within 1024 steps (150 s = 3000 steps each).
    assert rows[-1]["episodes"] >= 10
    assert 0.5 < rows[-1]["stall_rate"] <= 1.0
    assert "stall_rate" in (out / "progress.csv").read_text().splitlines()[0].split(",")
    saved = json.loads((out / "config.json").read_text())
    del saved["finetune"]["env"]
    (out / "config.json").write_text(json.dumps(saved))
    header = "steps,episodes,lesson,lesson_name,success_rate"  # an old run's columns
    (out / "progress.csv").write_text(header + "\n")
    from demo_rl.finetune.train import _resumed_config

    resumed, _, _ = _resumed_config(out, FinetuneConfig(steps=2048), _cur(), None)
    assert (resumed.env.progress_reward, resumed.env.stall_timeout_s, resumed.env.stall_penalty) == (0.0, 0.0, 0.0)
    assert resumed.env == replace(MazeEnvConfig(), **{k: 0.0 for k in FinetuneConfig.MOVED_KEYS})
    assert resumed.steps == 1024  # its own
    finetune(_cfg(), _cur(), out, resume=True, steps=1280, progress_bar=False, echo=lambda s: None)
    lines = (out / "progress.csv").read_text().splitlines()
    assert lines[0] == header and len(lines) > 1 and all(len(x.split(",")) == 5 for x in lines)


def test_the_training_envs_keep_the_papers_crash_penalty() -> None:
    """Fine-tuning does not change the per-crash penalty: the training envs lose the paper's constant per crash."""
    from demo_rl.envs.config import CRASH_PENALTY
    from demo_rl.finetune.curriculum import CurriculumTracker
    from demo_rl.finetune.vec import make_env_fns

    tracker = CurriculumTracker(_cur())
    for vehicle, expected in (("car", 3.0), ("drone", 0.1)):
        cfg = FinetuneConfig(vehicle=vehicle)  # type: ignore[arg-type]
        env = make_env_fns(vehicle, 1, tracker, 0, cfg.train_env_options())[0]()
        assert env.unwrapped.crash_penalty == CRASH_PENALTY[vehicle] == expected
        env.close()


def test_the_progress_bar_says_when_no_episode_has_finished() -> None:
    from demo_rl.finetune.callbacks import success_text

    assert success_text(float("nan")) == "no episode finished yet"
    assert success_text(0.5) == "success 0.50"


def _short_episodes_cfg(**kw: object) -> FinetuneConfig:
    """Tiny rollouts whose episodes end every 20 steps (1 s stall limit), so a checkpoint falls mid-episode and
    between episodes; 16-unit networks."""
    ppo = PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=2, net_arch=(16, 16))
    base: dict[str, object] = {"steps": 384, "seed": 4, "ppo": ppo, "checkpoint_every": 64}
    base["env"] = replace(TRAINING_ENV, stall_timeout_s=1.0)
    base.update(kw)
    return FinetuneConfig(**base)  # type: ignore[arg-type]


def _promoting_cur() -> Curriculum:
    comp = Completion(measure="reward", threshold=-100.0, min_lesson_length=3)
    return Curriculum(lessons=(Lesson("a", 0.0, completion=comp), Lesson("b", 0.2)), rehearsal=0.3)


def _weights(path: Path) -> dict[str, th.Tensor]:
    return dict(load_policy(path).policy.state_dict())


def test_a_resumed_run_ends_with_the_uninterrupted_runs_weights(tmp_path: Path) -> None:
    """Stopped at a checkpoint mid-episode and resumed, a run makes the same updates as an uninterrupted one: the
    checkpoint is taken after the rollout's update, numpy's RNG keeps its position, the episodes in progress are
    replayed and the progress window is kept (before, each of these made the resumed run diverge)."""
    quiet = {"progress_bar": False, "echo": lambda s: None}
    finetune(_short_episodes_cfg(), _promoting_cur(), tmp_path / "whole", **quiet)  # type: ignore[arg-type]
    finetune(_short_episodes_cfg(steps=192), _promoting_cur(), tmp_path / "split", **quiet)  # type: ignore[arg-type]
    state = json.loads((tmp_path / "split" / "checkpoints" / "step_192.json").read_text())
    assert any(e["shape"][0] > 0 for e in state["episodes"])  # the checkpoint falls mid-episode
    finetune(_short_episodes_cfg(), _promoting_cur(), tmp_path / "split", resume=True, steps=384, **quiet)  # type: ignore[arg-type]
    for name in ("model.zip", "checkpoints/step_256.zip", "checkpoints/step_384.zip"):
        a, b = _weights(tmp_path / "whole" / name), _weights(tmp_path / "split" / name)
        assert all(th.equal(a[k], b[k]) for k in a), name
    rows = [(tmp_path / d / "progress.csv").read_text().splitlines() for d in ("whole", "split")]
    strip = [[",".join(r.split(",")[:-2]) for r in rs] for rs in rows]  # without fps and wall_s
    assert strip[0] == strip[1] and len(strip[0]) == 1 + 6


def test_resume_cuts_the_logs_back_to_the_checkpoint(tmp_path: Path) -> None:
    """Rows the interrupted session wrote after its last checkpoint, and a row the kill cut off, are dropped
    before the resumed run appends its own: no duplicates, no malformed row."""
    out = tmp_path / "run"
    quiet = {"progress_bar": False, "echo": lambda s: None}
    finetune(_short_episodes_cfg(steps=192), _cur(), out, **quiet)  # type: ignore[arg-type]
    for name in ("step_192.zip", "step_192.json"):  # as if killed before the checkpoint of step 192
        (out / "checkpoints" / name).unlink()
    with open(out / "progress.csv", "a") as f:
        f.write("256,3,0,a,0.5")  # a row cut off by the kill
    with open(out / "progress.jsonl", "a") as f:
        f.write('{"steps": 256, "epis')
    finetune(_short_episodes_cfg(), _cur(), out, resume=True, steps=256, **quiet)  # type: ignore[arg-type]
    csv_steps = [int(r.split(",")[0]) for r in (out / "progress.csv").read_text().splitlines()[1:]]
    jsonl_steps = [json.loads(r)["steps"] for r in (out / "progress.jsonl").read_text().splitlines()]
    assert csv_steps == jsonl_steps == [64, 128, 192, 256]


def test_truncate_logs_drops_later_and_cut_rows(tmp_path: Path) -> None:
    from demo_rl.finetune.callbacks import truncate_logs

    (tmp_path / "progress.csv").write_text("steps,x\n64,1\n128,2\n192,3\n256,4")
    (tmp_path / "progress.jsonl").write_text('{"steps": 64}\n{"steps": 128}\n{"steps": 192}\n')
    (tmp_path / "eval.csv").write_text("steps,succ")  # only a header, cut off
    dropped = truncate_logs(tmp_path, 128)
    assert (tmp_path / "progress.csv").read_text() == "steps,x\n64,1\n128,2\n"
    assert (tmp_path / "progress.jsonl").read_text() == '{"steps": 64}\n{"steps": 128}\n'
    assert not (tmp_path / "eval.csv").exists()  # the resumed run writes it with its header
    assert dropped == {"progress.csv": 2, "progress.jsonl": 1, "eval.csv": 1}
    assert truncate_logs(tmp_path, 128) == {}


def test_resume_before_the_first_checkpoint_starts_again(tmp_path: Path) -> None:
    """A run stopped before its first checkpoint cannot be started again without --resume (its folder holds a
    run); --resume starts it over from step 0 with the settings it started with. A folder with no run at all
    still has nothing to resume."""
    out = tmp_path / "run"
    msgs: list[str] = []
    finetune(_short_episodes_cfg(steps=128, checkpoint_every=1000), _cur(), out, progress_bar=False, echo=msgs.append)
    shutil.rmtree(out / "checkpoints")  # as if killed before the first checkpoint
    (out / "model.zip").unlink()
    with pytest.raises(ConfigError, match="already holds a run"):
        finetune(_short_episodes_cfg(steps=128), _cur(), out, progress_bar=False, echo=msgs.append)
    finetune(_short_episodes_cfg(steps=128), _cur(), out, resume=True, progress_bar=False, echo=msgs.append)
    assert any("no checkpoint yet" in m and "from step 0" in m for m in msgs)
    rows = [json.loads(r)["steps"] for r in (out / "progress.jsonl").read_text().splitlines()]
    assert rows == [64, 128]
    assert json.loads((out / "config.json").read_text())["finetune"]["checkpoint_every"] == 1000  # its settings
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="nothing to resume"):
        finetune(_short_episodes_cfg(), _cur(), tmp_path / "empty", resume=True, progress_bar=False, echo=msgs.append)


def test_cli_init_takes_the_cards_observation_without_an_observation_block(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.cli.app import main
    from demo_rl.policies.testing import tiny_model

    plain = tiny_model(tmp_path / "plain.zip", "car", ppo=TINY, observation=ObservationConfig())
    cfg = tmp_path / "ft.yaml"
    cfg.write_text("ppo: {n_envs: 2, n_steps: 64, batch_size: 64, n_epochs: 2, net_arch: [32, 32]}\n")
    args = ["finetune", "--init", str(plain), "--steps", "128", "--config", str(cfg), "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert "observation from the --init policy's card: lidar" in capsys.readouterr().out
    assert load_policy(tmp_path / "a" / "model.zip").card.observation == ObservationConfig()
    # With an observation block the file decides, and a mismatch is one line.
    cfg.write_text(cfg.read_text() + "observation: {standstill_time: true}\n")
    assert main([*args, "--out", str(tmp_path / "b")]) == 1
    err = capsys.readouterr().err
    assert "the model observes lidar, this run gives lidar, standstill clock" in err and "\n" not in err.strip()


def test_fade_steps_has_one_meaning_and_old_run_folders_are_told_the_change(tmp_path: Path) -> None:
    from demo_rl.finetune.config import GAILRewardConfig, fade_weight
    from demo_rl.finetune.gail_reward import faded_strength

    assert fade_weight(0, 10**9) == 1.0 and fade_weight(100, 50) == 0.5 and fade_weight(100, 200) == 0.0
    assert faded_strength(GAILRewardConfig(strength=0.4, fade_steps=0), 10**9) == 0.4
    for bad in ("regulariser", "gail_reward"):
        with pytest.raises(ConfigError, match="fade_steps must be ≥ 0"):
            from demo_rl.config import from_dict

            from_dict(FinetuneConfig, {bad: {"fade_steps": -1}}, where="x")
    # A run folder of an older demo-rl whose regulariser had fade_steps 0 (then: gone after one step).
    out = tmp_path / "run"
    finetune(_short_episodes_cfg(steps=64, checkpoint_every=1000), _cur(), out, progress_bar=False, echo=print)
    saved = json.loads((out / "config.json").read_text())
    assert saved["format"] == 2
    del saved["format"]
    saved["finetune"]["regulariser"].update(kind="kl", fade_steps=0)
    (out / "config.json").write_text(json.dumps(saved))
    shutil.rmtree(out / "checkpoints")
    (out / "model.zip").unlink()
    with pytest.raises(ConfigError, match="fade_steps 0 meant 'gone after one step'"):
        finetune(_cfg(), _cur(), out, resume=True, progress_bar=False, echo=lambda s: None)
