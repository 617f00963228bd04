"""HG-DAgger's data (Kelly et al. 2019): the corrections a person made while a policy drove (the method:
:mod:`demo_rl.pretrain.methods.hg_dagger`).

``demo-rl record --assist MODEL`` lets the policy drive and the person take the wheel where it goes wrong;
every step stores who drove (``interventions``). HG-DAgger's data are the states where the human expert had
the wheel, labelled with the expert's actions: here the applied (keyboard) actions of the intervention steps of
every assisted file, aggregated across sessions, plus, if given, the original demonstrations. The ``--init``
policy (its card and weights, never unpickled) is rebuilt as the PPO model pretraining builds, trained with the
BC loss on the aggregate (:func:`~demo_rl.pretrain.dagger.fit_epochs`), and saved with a card, so the loop is
watch → take over where it fails → retrain → watch.

The last steps of an intervention in which the person held no key are the 1 s hand-back wait (the person has
let go and waits for the agent): they are left out of the labels unless ``keep_handback_wait``; keyless steps
between two key presses of one intervention (coasting) stay in.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import DemoFileError
from demo_rl.runinfo import file_sha256

DATA_NAME = "hg_dagger_data.npz"
"""The run folder's aggregated labels: ``obs`` and ``acts`` (``finetune --demos`` takes it)."""


def label_mask(interventions: np.ndarray, key_states: np.ndarray | None, keep_handback_wait: bool) -> np.ndarray:
    """The steps whose applied action is a label: intervention steps, less the steps of each intervention after
    its last held key (the hand-back wait) unless ``keep_handback_wait`` (or no key states were recorded)."""
    mask = np.asarray(interventions, dtype=bool).copy()
    if keep_handback_wait or key_states is None:
        return mask
    held = np.asarray(np.asarray(key_states).reshape(len(mask), -1).any(axis=1), dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        pressed = np.flatnonzero(held[start:stop])
        mask[start + (pressed[-1] + 1 if pressed.size else 0) : stop] = False
    return mask


@dataclasses.dataclass(frozen=True)
class Corrections:
    """The labelled states of the assisted files."""

    obs: np.ndarray
    """``(N, obs_dim)`` the policy's observations where the person drove."""
    acts: np.ndarray
    """``(N, act_dim)`` the person's actions there."""
    files: list[dict[str, Any]]
    """Per file: path, sha256, episodes, steps, intervention steps, labelled steps."""
    agent_obs: np.ndarray
    """Observations where the agent drove (to measure how much training moved the policy elsewhere)."""


def load_corrections(
    paths: Sequence[str | Path], vehicle: str, observation: Any, keep_handback_wait: bool
) -> Corrections:
    """The intervention steps of assisted demo files, observed as the policy observes (``observation``).

    Raises:
        DemoFileError: a file that cannot be read, is for another env, was not recorded with ``--assist``, or
            holds no intervention step.
    """
    from demo_rl.pretrain.dataset import load_checked, with_clock, zero_lidar

    if not paths:
        raise DemoFileError("hg-dagger needs assisted demo files (--demos), recorded with record --assist")
    obs_parts, act_parts, agent_parts, files = [], [], [], []
    for path in paths:
        demos = load_checked([path], vehicle)
        if not demos.metadata.assisted:
            raise DemoFileError(
                f"{path}: has no interventions (it was not recorded with record --assist); give demos without "
                "interventions with --original-demos"
            )
        layout = demos.metadata.observation_layout
        inter = labelled = 0
        for ep in demos.episodes:
            assert ep.interventions is not None
            traj = with_clock(ep.to_trajectory(), layout, observation)
            obs = np.asarray(traj.obs[:-1], dtype=np.float32)
            if not observation.lidar:
                zero_lidar(obs, layout)
            mask = label_mask(ep.interventions, ep.key_states, keep_handback_wait)
            obs_parts.append(obs[mask])
            act_parts.append(np.asarray(ep.actions, dtype=np.float32)[mask])
            agent_parts.append(obs[~np.asarray(ep.interventions, dtype=bool)])
            inter += int(np.sum(ep.interventions))
            labelled += int(mask.sum())
        if inter == 0:
            raise DemoFileError(f"{path}: holds no intervention step (the person never took the wheel)")
        files.append(
            {
                "path": str(path),
                "sha256": file_sha256(path),
                "episodes": demos.num_episodes,
                "steps": demos.num_steps,
                "intervention_steps": inter,
                "labelled_steps": labelled,
            }
        )
    return Corrections(
        obs=np.concatenate(obs_parts),
        acts=np.concatenate(act_parts),
        files=files,
        agent_obs=np.concatenate(agent_parts),
    )


__all__ = ["DATA_NAME", "Corrections", "label_mask", "load_corrections"]
