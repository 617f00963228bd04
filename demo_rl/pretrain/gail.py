"""GAIL with imitation's ``GAIL`` trainer and a PPO generator of the fine-tuning architecture.

Two reward modes:

* ``gail`` — imitation's: the discriminator's reward replaces the environment's for the generator;
* ``mixed`` — ML-Agents': environment reward + ``strength`` × GAIL reward normalised to unit variance by a
  running estimate. imitation's ``NormalizedRewardNet`` would not help here: the generator sees the reward
  through ``predict_processed`` of the *training* net, which is not normalised, so the mixing wrapper keeps its
  own running statistics.

The generator's learning rate is a constant: GAIL calls ``learn()`` once per round, so an SB3 schedule would be
evaluated at progress 0 every time. The environment's own return is what is reported (Monitor sits inside the
reward wrapper), never the mixed one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from imitation.rewards.reward_wrapper import RewardVecEnvWrapper
from stable_baselines3.common.running_mean_std import RunningMeanStd

from demo_rl.errors import ModelError
from demo_rl.pretrain.config import GAILConfig
from demo_rl.pretrain.dataset import fit_batch


class MixedRewardVecEnvWrapper(RewardVecEnvWrapper):
    """Env reward plus ``strength`` × the normalised discriminator reward."""

    def __init__(self, venv: Any, reward_fn: Any, strength: float) -> None:
        super().__init__(venv, reward_fn)
        self.strength = float(strength)
        self.rms = RunningMeanStd(shape=())

    def step_wait(self) -> Any:
        obs, gail_rews, dones, infos = super().step_wait()
        env_rews = np.array([info["original_env_rew"] for info in infos], dtype=np.float64)
        self.rms.update(np.asarray(gail_rews, dtype=np.float64))
        norm = (gail_rews - self.rms.mean) / np.sqrt(self.rms.var + 1e-8)
        for info, g in zip(infos, gail_rews, strict=True):
            info["gail_rew"] = float(g)
        return obs, env_rews + self.strength * norm, dones, infos


def build_gail(
    gen_algo: Any,
    venv: Any,
    demonstrations: Sequence[Any],
    cfg: GAILConfig,
    logger: Any = None,
    echo: Callable[[str], None] = print,
) -> Any:
    """An imitation ``GAIL`` trainer around ``gen_algo`` (whose policy may already be BC-initialised).

    Its discriminator batch (``trainer.demo_batch_size``) is ``cfg.demo_batch_size``, or, when the demos hold fewer
    transitions, the largest power of two that fits (:func:`~demo_rl.pretrain.dataset.fit_batch`; ``echo`` says
    so). imitation needs no other relation between it, the generator's rollout and its replay buffer: the
    generator's samples are drawn from the buffer with replacement.

    Raises:
        ConfigError: fewer demo transitions than :data:`~demo_rl.pretrain.dataset.MIN_BATCH_TRANSITIONS`.
    """
    from imitation.algorithms.adversarial.gail import GAIL

    n_transitions = sum(len(t.acts) for t in demonstrations)
    batch = fit_batch(n_transitions, cfg.demo_batch_size, "GAIL")
    if batch != cfg.demo_batch_size:
        echo(
            f"GAIL: the training demos hold {n_transitions} transitions, fewer than gail.demo_batch_size "
            f"{cfg.demo_batch_size}: using {batch}"
        )
    reward_net = make_reward_net(venv.observation_space, venv.action_space)
    trainer = GAIL(
        demonstrations=list(demonstrations),
        demo_batch_size=batch,
        gen_replay_buffer_capacity=gen_algo.n_steps * venv.num_envs * 2,
        n_disc_updates_per_round=cfg.n_disc_updates_per_round,
        venv=venv,
        gen_algo=gen_algo,
        reward_net=reward_net,
        allow_variable_horizon=True,  # episodes end at the goal (GAILConfig)
        disc_opt_kwargs={"lr": cfg.disc_learning_rate},
        custom_logger=logger,
    )
    if cfg.reward == "mixed":
        wrapped = MixedRewardVecEnvWrapper(trainer.venv_buffering, trainer.reward_train.predict_processed, cfg.strength)
        trainer.venv_wrapped = wrapped
        trainer.venv_train = wrapped
        trainer.gen_callback = wrapped.make_log_callback()
        gen_algo.set_env(wrapped)
    return trainer


def env_return(gen: Any) -> tuple[float, int]:
    """The generator's environment return (Monitor's, never the GAIL reward) and its finished episode count.

    A round is ``n_steps`` steps per env, far shorter than an episode (up to 150 s, 3000 steps), so for the
    first rounds no episode has ended and SB3's ``ep_info_buffer`` (finished episodes only) is empty: its mean
    was NaN for ~20 rounds of the default settings. Then this is the mean return so far of the episodes in
    progress (Monitor's running rewards); once episodes have ended, the mean return of the last 100 of them.

    Args:
        gen: The generator (an SB3 algorithm) whose env's envs are wrapped in ``Monitor``.

    Returns:
        ``(mean return, episodes finished so far)``.
    """
    finished = sum(len(r) for r in gen.env.get_attr("episode_returns"))
    buf = gen.ep_info_buffer
    if buf:
        return float(np.mean([e["r"] for e in buf])), finished
    running = [float(np.sum(r)) for r in gen.env.get_attr("rewards")]
    return float(np.mean(running)), finished


def train_gail(
    trainer: Any, total_timesteps: int, echo: Callable[[str], None] = print, progress_bar: bool = True
) -> dict[str, Any]:
    """Run GAIL rounds; returns the generator's env-return history (from Monitor, not the GAIL reward).

    Each round records ``env_return_mean`` (:func:`env_return`: of the finished episodes, or of the episodes in
    progress while none has finished) and ``env_episodes_finished``.
    """
    rounds: list[dict[str, Any]] = []
    gen = trainer.gen_algo

    n_rounds = max(1, total_timesteps // trainer.gen_train_timesteps)
    bar: Any = None
    if progress_bar:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_rounds, desc="GAIL rounds", unit="round", dynamic_ncols=True)
    for r in range(n_rounds):
        trainer.train_gen(trainer.gen_train_timesteps)
        stats: dict[str, float] = {}
        for _ in range(trainer.n_disc_updates_per_round):
            stats = dict(trainer.train_disc())
        ret, finished = env_return(gen)
        rounds.append(
            {
                "round": r + 1,
                "gen_steps": int(gen.num_timesteps),
                "env_return_mean": ret,
                "env_episodes_finished": finished,
                "disc_loss": float(stats.get("disc_loss", float("nan"))),
                "disc_acc": float(stats.get("disc_acc", float("nan"))),
            }
        )
        trainer.logger.dump(trainer._global_step)
        if bar is not None:
            bar.update(1)
            of = f"{finished} episodes" if finished else "episodes in progress, none finished yet"
            bar.set_postfix_str(f"env return {ret:.2f} ({of})")
    if bar is not None:
        bar.close()
    return {"rounds": rounds}


REWARD_NET_FORMAT = "demo-rl-gail-reward-net"
"""The ``format`` field of a saved reward net (``reward_net.pt``)."""


def make_reward_net(observation_space: Any, action_space: Any) -> Any:
    """GAIL's discriminator: imitation's ``BasicRewardNet`` with running input normalisation."""
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util.networks import RunningNorm

    return BasicRewardNet(observation_space, action_space, normalize_input_layer=RunningNorm)


def save_reward_net(net: Any, path: str | Path) -> None:
    """Save GAIL's reward (``trainer.reward_train``: the discriminator's logit as a reward) as plain tensors and
    numbers (its ``state_dict`` and the spaces' shapes), so that it loads with ``torch.load(weights_only=True)``:
    no pickled module, nothing in the file can run code."""
    import torch as th

    th.save(
        {
            "format": REWARD_NET_FORMAT,
            "version": 1,
            "observation_shape": list(net.observation_space.shape),
            "action_shape": list(net.action_space.shape),
            "state_dict": net.state_dict(),
        },
        path,
    )


MAX_REWARD_NET_BYTES = 64 << 20
"""Largest ``reward_net.pt`` (on disk, and decompressed): a car or drone discriminator is about 50 kB."""


def _read_reward_net(path: Path) -> Any:
    """``torch.load(weights_only=True)`` of ``path`` within :data:`MAX_REWARD_NET_BYTES` (on disk and, for
    torch's zip format, every entry's declared size), with torch's warnings kept off the one-line error."""
    import warnings
    import zipfile

    import torch as th

    from demo_rl.policies.bounded import open_zip

    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the GAIL reward net ({exc.strerror or type(exc).__name__})") from None
    declared = size
    if zipfile.is_zipfile(path):
        with open_zip(path, str(path), max_entries=256) as zf:
            declared = sum(info.file_size for info in zf.infolist())
    if max(size, declared) > MAX_REWARD_NET_BYTES:
        held = max(size, declared)
        raise ModelError(
            f"{path}: the GAIL reward net holds {held:,} bytes, over the limit of {MAX_REWARD_NET_BYTES:,}"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return th.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # unreadable, truncated, or a pickle that weights_only refuses
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ModelError(f"{path}: cannot load the GAIL reward net ({type(exc).__name__}: {first[:160]})") from None


def _shape_field(saved: dict[str, Any], name: str, path: Path) -> tuple[int, ...]:
    value = saved.get(name)
    if not isinstance(value, list | tuple) or not all(isinstance(n, int) and not isinstance(n, bool) for n in value):
        raise ModelError(f"{path}: the GAIL reward net's {name} is not a list of whole numbers")
    return tuple(value)


def load_reward_net_file(path: str | Path, observation_space: Any, action_space: Any) -> Any:
    """A reward net written by :func:`save_reward_net`, rebuilt for these spaces (weights only), read within
    :data:`MAX_REWARD_NET_BYTES`; every field is checked before the net is built, and the tensors' names and
    shapes before they are loaded.

    Raises:
        ModelError: an unreadable, oversized or unsafe file, another format, a missing or mistyped field, or
            spaces or weights that differ from the env's net.
    """
    import torch as th

    p = Path(path)
    saved = _read_reward_net(p)
    if not isinstance(saved, dict) or saved.get("format") != REWARD_NET_FORMAT:
        raise ModelError(f"{p}: not a demo-rl GAIL reward net")
    if saved.get("version") != 1:
        raise ModelError(f"{p}: GAIL reward net version {str(saved.get('version'))[:20]!r}; this demo-rl reads 1")
    shapes = (_shape_field(saved, "observation_shape", p), _shape_field(saved, "action_shape", p))
    if shapes != (observation_space.shape, action_space.shape):
        raise ModelError(
            f"{p}: the reward net scores observations {shapes[0]} and actions {shapes[1]}, the env has "
            f"{observation_space.shape} and {action_space.shape}"
        )
    state = saved.get("state_dict")
    if not isinstance(state, dict) or not all(isinstance(v, th.Tensor) for v in state.values()):
        raise ModelError(f"{p}: the GAIL reward net has no state_dict of tensors")
    from imitation.algorithms.adversarial.gail import RewardNetFromDiscriminatorLogit

    net = RewardNetFromDiscriminatorLogit(make_reward_net(observation_space, action_space))  # GAIL's reward_train
    expected = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    got = {str(k): tuple(v.shape) for k, v in state.items()}
    if got != expected:
        name = next((k for k in expected if got.get(k) != expected[k]), None) or next(
            k for k in got if k not in expected
        )
        raise ModelError(
            f"{p}: the reward net's weights do not fit (entry {name[:60]!r}: {got.get(name)} vs {expected.get(name)})"
        )
    try:
        net.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError) as exc:
        raise ModelError(f"{p}: the reward net's weights do not fit ({str(exc).splitlines()[0][:160]})") from None
    return net
