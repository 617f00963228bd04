"""Building the vectorised training envs: one process, many envs, lessons applied per episode."""

from __future__ import annotations

import base64
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from demo_rl.envs.base import MazeEnv
from demo_rl.envs.registration import env_class
from demo_rl.finetune.curriculum import CurriculumTracker
from demo_rl.policies.residual import ResidualConfig, ResidualWrapper


class LessonWrapper(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Applies the curriculum's lesson at every reset and tags the episode's infos with it.

    The tracker is shared by all envs of the process (DummyVecEnv), so a promotion takes effect at each env's
    next reset. ``info["lesson"]`` names the lesson the episode was played on; ``info["episode_return"]`` is the
    undiscounted return at the episode's end.

    The wrapper also keeps what a checkpoint needs to rebuild the episode in progress exactly
    (:meth:`episode_record`, :meth:`replay`): how it was reset (seed or the env's RNG state before the reset, the
    lesson) and the actions since. The envs are deterministic, so replaying those actions after a resume puts the
    physics, the checkpoints passed and the wrappers back where the interrupted run had them.
    """

    def __init__(
        self,
        env: gym.Env[np.ndarray, np.ndarray],
        tracker: CurriculumTracker,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(env)
        self.tracker = tracker
        self.rng = rng
        self.lesson_index = 0
        self._return = 0.0
        self._reset_record: dict[str, Any] | None = None
        self._actions: list[np.ndarray] = []
        self._forced_lesson: int | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        if self._forced_lesson is not None:
            self.lesson_index, self._forced_lesson = self._forced_lesson, None
        else:
            self.lesson_index = self.tracker.sample_lesson(self.rng)
        lesson = self.tracker.curriculum.lessons[self.lesson_index]
        base: MazeEnv = self.env.unwrapped  # type: ignore[assignment]
        base.set_task(**lesson.task(base.config.generator))
        seed = kwargs.get("seed")
        self._reset_record = {
            "seed": None if seed is None else int(seed),
            "np_random": None if seed is not None else base.np_random.bit_generator.state,
            "lesson": self.lesson_index,
        }
        self._actions = []
        self._return = 0.0
        obs, info = self.env.reset(**kwargs)
        info["lesson"] = self.lesson_index
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._actions.append(np.array(action, copy=True))
        obs, r, te, tr, info = self.env.step(action)
        self._return += float(r)
        info["lesson"] = self.lesson_index
        if te or tr:
            info["episode_return"] = self._return
        return obs, float(r), te, tr, info

    def episode_record(self) -> dict[str, Any] | None:
        """The episode in progress as JSON-ready data for :meth:`replay` (None before the first reset)."""
        if self._reset_record is None:
            return None
        acts = np.stack(self._actions) if self._actions else np.zeros((0, 0), dtype=np.float32)
        return {
            **self._reset_record,
            "dtype": acts.dtype.str,
            "shape": list(acts.shape),
            "actions": base64.b64encode(np.ascontiguousarray(acts).tobytes()).decode("ascii"),
        }

    def replay(self, record: dict[str, Any]) -> np.ndarray:
        """Rebuild the episode of :meth:`episode_record`: the same reset, then the same actions; returns the last
        observation. It consumes the env's and the lesson's RNGs, which the caller restores afterwards."""
        base: MazeEnv = self.env.unwrapped  # type: ignore[assignment]
        if record["np_random"] is not None:
            gen = np.random.Generator(np.random.PCG64())
            gen.bit_generator.state = record["np_random"]
            base._np_random = gen
        self._forced_lesson = int(record["lesson"])
        obs, _ = self.reset(**({} if record["seed"] is None else {"seed": int(record["seed"])}))
        raw = base64.b64decode(record["actions"])
        acts = np.frombuffer(raw, dtype=np.dtype(record["dtype"])).reshape(record["shape"])
        for a in acts:
            obs, *_ = self.step(a)
        return obs


class LeanDummyVecEnv(DummyVecEnv):
    """SB3's DummyVecEnv without the deep copy of every step's infos.

    ``DummyVecEnv.step_wait`` returns ``deepcopy(self.buf_infos)`` because an env may hand out the same info dict
    twice; the maze envs build a fresh dict at every step and reset, so a shallow list is the same data. The deep
    copy was 8 % of a profiled training run (16 envs, 20k steps). Everything else is ``DummyVecEnv``'s: SB3's
    ``TimeLimit.truncated`` and ``terminal_observation`` keys, automatic reset, the observation buffers.
    """

    def step_wait(self) -> VecEnvStepReturn:
        for i in range(self.num_envs):
            obs, self.buf_rews[i], terminated, truncated, info = self.envs[i].step(self.actions[i])
            self.buf_dones[i] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[i]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = self.envs[i].reset()
            self.buf_infos[i] = info
            self._save_obs(i, obs)
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), list(self.buf_infos)


def make_env_fns(
    vehicle: str,
    n: int,
    tracker: CurriculumTracker,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    residual: ResidualConfig | None = None,
) -> list[Callable[[], gym.Env]]:
    """Constructors of ``n`` lesson-wrapped envs; env ``i`` draws maps from ``seed * 1000 + i``. With an enabled
    ``residual`` each env is a :class:`~demo_rl.policies.residual.ResidualWrapper` inside the lesson wrapper."""
    cls = env_class(vehicle)
    kwargs = dict(env_kwargs or {})

    def make(i: int) -> Callable[[], gym.Env]:
        def _init() -> gym.Env:
            env: gym.Env[np.ndarray, np.ndarray] = cls(map=None, **kwargs)
            if residual is not None and residual.drives:
                env = ResidualWrapper(env, residual)
            return LessonWrapper(env, tracker, np.random.default_rng([seed, i, 7]))

        return _init

    return [make(i) for i in range(n)]
