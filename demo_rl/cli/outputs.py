"""The lines the training commands print about what their run folder holds (only what was written)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

FINETUNE_OUTPUTS: tuple[tuple[str, str, str], ...] = (
    ("training curve", "curve.png", ""),
    ("progress", "progress.csv", "one row per rollout; progress.jsonl has every column"),
    ("learning curve", "eval.csv", "held-out maps, deterministic and sampled policy"),
    ("diagnostics", "diagnostics.json", "critic, action std, KL to the start policy, deterministic vs sampled"),
    ("TensorBoard logs", "tb", "tensorboard --logdir {path}"),
    ("checkpoints", "checkpoints", "step_N.zip; finetune --resume continues from the last"),
    ("settings", "config.json", ""),
)
"""``(label, path in the run folder, note)`` of a fine-tuning run (``demo_rl.finetune.train``'s layout);
``{path}`` in a note is the full path."""

PRETRAIN_OUTPUTS: tuple[tuple[str, str, str], ...] = (
    ("metrics", "metrics.json", "BC losses, GAIL rounds, validation maps"),
    ("progress", "tb/progress.csv", ""),
    ("TensorBoard logs", "tb", "tensorboard --logdir {path}"),
    ("GAIL reward net", "reward_net.pt", "for finetune's gail_reward"),
    ("DAgger data", "dagger_data.npz", "finetune --demos takes it for the BC regulariser"),
    ("DAgger rounds", "rounds", "the policy after each round"),
    ("HG-DAgger labels", "hg_dagger_data.npz", "finetune --demos takes it for the BC regulariser"),
    ("settings", "config.json", ""),
)
"""The same for a pretraining run (``demo_rl.pretrain.run``'s layout)."""


def describe_outputs(run_dir: Path, outputs: Sequence[tuple[str, str, str]]) -> list[str]:
    """One indented line per output that exists in ``run_dir``: label, path and note.

    Args:
        run_dir: The run folder.
        outputs: ``(label, relative path, note)`` entries, in the order to print.

    Returns:
        The lines (none for outputs that were not written).
    """
    width = max(len(label) for label, _, _ in outputs) + 1
    lines = []
    for label, relative, note in outputs:
        path = run_dir / relative
        if not path.exists():
            continue
        shown = f"{path}{'/' if path.is_dir() else ''}"
        extra = f"  ({note.format(path=path)})" if note else ""
        lines.append(f"  {label + ':':<{width}} {shown}{extra}")
    return lines


__all__ = ["FINETUNE_OUTPUTS", "PRETRAIN_OUTPUTS", "describe_outputs"]
