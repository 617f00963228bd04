"""Jump-Start RL (Uchendu et al. 2023, "Jump-Start Reinforcement Learning") for the training envs.

A guide policy (here a scripted driver, :func:`demo_rl.agents.scripted_driver`) drives the first part of a share of
the training episodes and hands over to the policy being trained at a random time, so that the policy's
episodes start from states along the guide's routes: hairpin entries, tight spots, the second half of a maze a
policy that crashes early never sees. The paper's curriculum moves the handover earlier as training goes on;
``JSRLConfig.fade`` shrinks the guide's horizon (or the share of guided episodes) linearly over ``fade_steps``.

:class:`JumpStartWrapper` does it inside ``reset``: it resets the env, and with probability ``p`` lets the guide
drive ``k`` steps (``k`` uniform in ``0 … max_guide_s / control_dt``) before it returns the observation at the
handover. PPO never sees the guide's transitions. The env keeps its clocks running through the handover: the
time limit, the stall limit and the observation's standstill clock count the guide's steps as any others, so
the first observation is exactly the one the guide's own episode shows at step ``k``. If the guide's episode ends
before the handover, the same episode is restarted (same map, same start) without the guide.

Every info of an episode carries ``jsrl_guided_s``, the simulated seconds the guide drove (0 for a policy start):
the curriculum counts guided episodes' successes and returns like any others, but the progress log leaves their
times and collision counts out of its means (they include the guide's part) and logs the share of guided
episodes (``guided_rate``).

The draws come from the wrapper's own generator, reseeded from every ``reset(seed=...)``, so the same seed gives
the same handovers and Jump-Start RL never changes which maps the env draws. The fade reads the training's step
count from a :class:`JumpStartSchedule` that all envs of the process share and a callback updates at every
rollout start, as the curriculum's tracker is shared (:class:`~demo_rl.finetune.vec.LessonWrapper`). For
``--resume``, the lesson wrapper keeps the generator's state and the step count of every episode's reset in the
episode's record, and the checkpoint keeps the generators.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from demo_rl.finetune.config import QUANTISED, JSRLConfig

SEED_TAG = 0x4A53524C
"""Mixed into the seed of the wrapper's generator ("JSRL"), so that its draws are not the env's."""


class JumpStartSchedule:
    """The env steps the training has made so far, shared by the envs of a process (:class:`JumpStartCallback`
    sets it at every rollout start)."""

    def __init__(self, steps: int = 0) -> None:
        self.steps = steps


class JumpStartWrapper(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Starts a share of the episodes with the guide driving (module docstring).

    Args:
        env: a maze env (unwrapped or wrapped; the guide drives it through ``env``).
        cfg: the settings (``cfg.guide`` names the driver).
        schedule: the training's step count for the fade (None: a schedule of its own, at step 0).
        seed: the generator's seed until the first ``reset(seed=...)``.
    """

    def __init__(
        self,
        env: gym.Env[np.ndarray, np.ndarray],
        cfg: JSRLConfig,
        schedule: JumpStartSchedule | None = None,
        seed: int = 0,
    ) -> None:
        from demo_rl.agents import scripted_driver

        super().__init__(env)
        self.cfg = cfg
        self.schedule = schedule if schedule is not None else JumpStartSchedule()
        vehicle = str(env.unwrapped.vehicle)  # type: ignore[attr-defined]
        name = cfg.guide.removesuffix(QUANTISED)
        self.guide = scripted_driver(name, vehicle, env, quantise=cfg.guide.endswith(QUANTISED))
        self.rng = np.random.default_rng([seed, SEED_TAG])
        self.guided_s = 0.0
        """Simulated seconds the guide drove in the current episode (0: the policy started it)."""
        self.restarts = 0
        """Episodes restarted unguided because the guide's episode ended before the handover."""
        self._forced_steps: int | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self.rng = np.random.default_rng([seed, SEED_TAG])
        steps = self.schedule.steps if self._forced_steps is None else self._forced_steps
        self._forced_steps = None
        p, horizon = self.cfg.at(steps)
        base = self.env.unwrapped
        dt = float(base.control_dt)  # type: ignore[attr-defined]
        guided = float(self.rng.random()) < p
        k = int(self.rng.integers(0, int(horizon / dt + 1e-9) + 1))
        before = base.np_random.bit_generator.state
        obs, info = self.env.reset(seed=seed, options=options)
        self.guided_s = 0.0
        if guided and k > 0:
            self.guide.reset(self.env)
            ended = False
            for _ in range(k):
                obs, _, te, tr, info = self.env.step(self.guide.act(obs, self.env))
                if te or tr:
                    ended = True
                    break
            if ended:  # the same episode again (same map and start), without the guide
                self.restarts += 1
                if seed is None:
                    gen = np.random.Generator(np.random.PCG64())
                    gen.bit_generator.state = before
                    base._np_random = gen
                obs, info = self.env.reset(seed=seed, options=options)
            else:
                self.guided_s = round(k * dt, 9)
        info["jsrl_guided_s"] = self.guided_s
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, r, te, tr, info = self.env.step(action)
        info["jsrl_guided_s"] = self.guided_s
        return obs, float(r), te, tr, info

    def reset_state(self) -> dict[str, Any]:
        """What the next reset draws from (the generator's state, the step count of the fade): JSON-ready data for
        :meth:`restore_reset_state`, which makes a replayed reset draw the same."""
        return {"rng": self.rng.bit_generator.state, "steps": int(self.schedule.steps)}

    def restore_reset_state(self, state: dict[str, Any]) -> None:
        """Make the next reset draw as the one :meth:`reset_state` was taken before."""
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = state["rng"]
        self.rng = gen
        self._forced_steps = int(state["steps"])


class JumpStartCallback(BaseCallback):
    """Tells the envs' :class:`JumpStartSchedule` the step count at the start of every rollout (for the fade)."""

    def __init__(self, schedule: JumpStartSchedule) -> None:
        super().__init__()
        self.schedule = schedule

    def _on_training_start(self) -> None:
        self.schedule.steps = int(self.num_timesteps)

    def _on_rollout_start(self) -> None:
        self.schedule.steps = int(self.num_timesteps)

    def _on_step(self) -> bool:
        return True


__all__ = ["JumpStartCallback", "JumpStartSchedule", "JumpStartWrapper"]
