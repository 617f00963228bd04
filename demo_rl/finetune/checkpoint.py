"""A fine-tuning run's checkpoints, written and read without pickle.

A checkpoint is a pair in ``RUN/checkpoints/``:

* ``step_<N>.zip``: a model zip that loads like any agent (``card.json`` and ``policy.pth``, the weights, read with
  ``torch.load(weights_only=True)``), plus ``policy.optimizer.pth``, the optimiser's state (tensors and numbers,
  also read with ``weights_only=True``). It has no SB3 ``data`` entry: nothing in it is a pickle.
* ``step_<N>.json``, written after the zip (the pair counts only once both exist): ``format``, the run's
  resolved config, SB3's counters (``num_timesteps``, ``_n_updates``, the episode-info buffers …), the critic
  warm-up's count, every RNG state (Python's, numpy's, torch's, each env's, each lesson draw's, the BC
  regulariser's), the curriculum state, the episodes in progress (replayed on resume), the
  progress window and the GAIL reward's normaliser.

Checkpoints of a demo-rl from before this format (an SB3 zip whose ``data`` holds pickles, loaded with
``PPO.load``) are refused with one line: resuming a run folder never unpickles anything.
"""

from __future__ import annotations

import io
import json
import random
import zipfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import ModelError

FORMAT = 2
"""The checkpoint format this demo-rl writes (``format`` in ``step_<N>.json``; checkpoints without it are an older
demo-rl's SB3 pickles)."""

MAX_STATE_BYTES = 256 * 1024 * 1024
"""The largest ``step_<N>.json`` read (episodes in progress are a few kB per env)."""


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint pair on disk."""

    zip: Path
    """``step_<N>.zip``: card, weights, optimiser."""
    json: Path
    """``step_<N>.json``: the rest of the run's state."""

    @property
    def step(self) -> int:
        """The env step count it was taken at."""
        return checkpoint_step(self.zip)


def checkpoint_step(path: Path) -> int:
    """The env step count in a checkpoint's name (``step_<N>.zip`` / ``.json``)."""
    return int(path.stem.split("_")[1])


def _is_step_name(path: Path) -> bool:
    parts = path.stem.split("_")
    return len(parts) == 2 and parts[1].isdigit()


def latest_checkpoint(run_dir: Path) -> Checkpoint | None:
    """The run's last whole checkpoint (None if it has none).

    Raises:
        ModelError: the checkpoint was written by an older demo-rl (an SB3 pickle), or its state is unreadable.
    """
    ck = run_dir / "checkpoints"
    if not ck.is_dir():
        return None
    steps = sorted(
        checkpoint_step(p) for p in ck.glob("step_*.zip") if _is_step_name(p) and (ck / f"{p.stem}.json").exists()
    )
    if not steps:
        return None
    found = Checkpoint(ck / f"step_{steps[-1]}.zip", ck / f"step_{steps[-1]}.json")
    fmt = read_state(found).get("format")
    if fmt != FORMAT:
        raise ModelError(
            f"{found.zip}: a checkpoint of an older demo-rl (an SB3 pickle, format {fmt or 1}), which demo-rl never "
            "unpickles; start the run again in a new folder (its config.json has the settings)"
        )
    return found


def read_state(ck: Checkpoint) -> dict[str, Any]:
    """The checkpoint's ``.json`` (a dict), or a one-line :class:`ModelError`."""
    try:
        if ck.json.stat().st_size > MAX_STATE_BYTES:
            raise ModelError(f"{ck.json}: larger than {MAX_STATE_BYTES >> 20} MB; not a demo-rl checkpoint")
        state = json.loads(ck.json.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise ModelError(f"{ck.json}: cannot read the checkpoint's state ({type(exc).__name__})") from None
    if not isinstance(state, dict):
        raise ModelError(f"{ck.json}: the checkpoint's state is not a JSON object")
    return state


def read_tensors(ck: Checkpoint) -> tuple[dict[str, Any], dict[str, Any]]:
    """The policy's and the optimiser's state dicts in the checkpoint's zip (``torch.load(weights_only=True)``)."""
    from demo_rl.policies.loader import OPTIMIZER_NAME, WEIGHTS_NAME, read_state_dict

    try:
        with zipfile.ZipFile(ck.zip) as zf:
            return read_state_dict(zf, WEIGHTS_NAME, str(ck.zip)), read_state_dict(zf, OPTIMIZER_NAME, str(ck.zip))
    except (zipfile.BadZipFile, OSError) as exc:
        raise ModelError(f"{ck.zip}: not a checkpoint zip ({type(exc).__name__})") from None


def write_zip(path: Path, model: Any, card_json: str) -> Path:
    """Write ``step_<N>.zip`` atomically: the card, the weights and the optimiser's state, each a ``torch.save``
    of tensors (loadable with ``weights_only=True``)."""
    import torch as th

    from demo_rl.policies.card import CARD_NAME
    from demo_rl.policies.loader import OPTIMIZER_NAME, WEIGHTS_NAME
    from demo_rl.runinfo import atomic_output

    entries = {}
    for name, sd in ((WEIGHTS_NAME, model.policy.state_dict()), (OPTIMIZER_NAME, model.policy.optimizer.state_dict())):
        buf = io.BytesIO()
        th.save(sd, buf)
        entries[name] = buf.getvalue()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp, zipfile.ZipFile(tmp, "w") as out:
        out.writestr(CARD_NAME, card_json, compress_type=zipfile.ZIP_DEFLATED)
        for name, blob in entries.items():  # float32 weights compress by ~10 %, at twice the writing time
            out.writestr(name, blob, compress_type=zipfile.ZIP_STORED)
    return path


def model_counters(model: Any) -> dict[str, Any]:
    """What SB3 (and :class:`~demo_rl.finetune.ppo.DemoPPO`) keep between ``learn()`` calls besides weights and
    optimiser: the counters and the episode-info buffers (``_total_timesteps`` and ``_num_timesteps_at_start``
    are set again by ``learn``)."""

    def infos(buf: Any) -> list[Any]:
        return [] if buf is None else [_plain(x) for x in buf]

    return {
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "rollouts_trained": int(model._rollouts_trained),
        "progress_remaining": float(model._current_progress_remaining),
        "ep_info_buffer": infos(model.ep_info_buffer),
        "ep_success_buffer": infos(model.ep_success_buffer),
    }


def restore_counters(model: Any, state: dict[str, Any]) -> None:
    """Restore what :func:`model_counters` saved."""
    model.num_timesteps = int(state["num_timesteps"])
    model._n_updates = int(state["n_updates"])
    model._episode_num = int(state["episode_num"])
    model._rollouts_trained = int(state["rollouts_trained"])
    model._current_progress_remaining = float(state["progress_remaining"])
    window = model._stats_window_size
    model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=window)
    model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=window)


def _plain(x: Any) -> Any:
    """``x`` (an episode-info entry: a dict of numbers, or a bool) as JSON data."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, np.generic):
        return x.item()
    return x


def rng_state(wrappers: list[Any]) -> dict[str, Any]:
    """Every global RNG and every env wrapper's: Python's, numpy's and torch's global ones (whole: numpy's position
    in its key and cached Gaussian too, which SB3's minibatch permutations depend on), each env's, each lesson
    draw's."""
    import torch as th

    _, key, pos, has_gauss, gauss = np.random.get_state(legacy=True)  # noqa: NPY002 (SB3 uses it)
    _, py_state, py_gauss = random.getstate()
    return {
        "python": list(py_state),
        "python_gauss": py_gauss,
        "numpy": np.asarray(key).tolist(),
        "numpy_pos": int(pos),
        "numpy_gauss": [int(has_gauss), float(gauss)],
        "torch": th.get_rng_state().tolist(),
        "envs": [w.unwrapped.np_random.bit_generator.state for w in wrappers],
        "lesson_rngs": [w.rng.bit_generator.state for w in wrappers],
    }


def _generator(state: dict[str, Any]) -> np.random.Generator:
    gen = np.random.Generator(np.random.PCG64())
    gen.bit_generator.state = state
    return gen


def restore_rng(state: dict[str, Any], wrappers: list[Any]) -> None:
    """Restore what :func:`rng_state` saved."""
    import torch as th

    th.set_rng_state(th.tensor(state["torch"], dtype=th.uint8))
    has_gauss, gauss = state["numpy_gauss"]
    key = np.array(state["numpy"], dtype=np.uint32)
    np.random.set_state(("MT19937", key, int(state["numpy_pos"]), int(has_gauss), float(gauss)))  # noqa: NPY002
    random.setstate((3, tuple(state["python"]), state["python_gauss"]))
    for w, s, ls in zip(wrappers, state["envs"], state["lesson_rngs"], strict=True):  # (older: also jsrl_rngs)
        w.unwrapped._np_random = _generator(s)
        w.rng = _generator(ls)


__all__ = [
    "FORMAT",
    "Checkpoint",
    "checkpoint_step",
    "latest_checkpoint",
    "model_counters",
    "read_state",
    "read_tensors",
    "restore_counters",
    "restore_rng",
    "rng_state",
    "write_zip",
]
