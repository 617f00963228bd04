"""Reading demo files: checked loading, concatenation of compatible files, imitation trajectories.

:func:`load_demos` reads a whole file and checks it completely (format, schema version, metadata, every
episode's shapes, lengths, finiteness and action bounds); any problem raises a one-line
:class:`~demo_rl.errors.DemoFileError` naming the file, the episode and the problem. :func:`validate` is the
same check under the name the CLI uses. Episodes of interrupted writes (no ``complete`` attribute) are skipped
and counted in :attr:`DemoFile.skipped_incomplete`.

Pretraining reads several files with :func:`load_many`, which refuses to mix files whose env id, spaces,
observation layout (or other format fields) differ.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from demo_rl.damage import SKIP_DAMAGED_FLAG, skipping
from demo_rl.data.episode import Episode
from demo_rl.data.h5io import ABSENT, open_h5, read_episode, root_counts, scan_episodes
from demo_rl.data.h5io import read_metadata as _read_metadata
from demo_rl.data.schema import DemoMetadata, metadata_mismatch
from demo_rl.errors import DemoFileError

if TYPE_CHECKING:
    from imitation.data.types import TrajectoryWithRew


@dataclass(frozen=True)
class DemoFile:
    """The episodes of one demo file (or of several compatible ones) and their metadata.

    Attributes:
        paths: the file(s) the episodes were read from, in order.
        metadata: the metadata (of the first file when several were concatenated).
        episodes: the complete episodes, in file order then id order.
        skipped_incomplete: episode groups of interrupted writes that were ignored.
        skipped_damaged: damaged finished episodes that were skipped (``--skip-damaged``), as ``FILE: episode_N``.
    """

    paths: tuple[Path, ...]
    metadata: DemoMetadata
    episodes: tuple[Episode, ...]
    skipped_incomplete: int = 0
    skipped_damaged: tuple[str, ...] = ()

    @property
    def num_episodes(self) -> int:
        """The number of episodes."""
        return len(self.episodes)

    @property
    def num_steps(self) -> int:
        """The total number of steps (actions) over all episodes."""
        return sum(ep.num_steps for ep in self.episodes)

    def filter(self, keep: Callable[[Episode], bool]) -> DemoFile:
        """Return a copy with the episodes for which ``keep`` is true (e.g. ``lambda ep: ep.success``)."""
        return replace(self, episodes=tuple(ep for ep in self.episodes if keep(ep)))

    def to_trajectories(self) -> list[TrajectoryWithRew]:
        """Convert every episode to imitation's ``TrajectoryWithRew`` (see :meth:`Episode.to_trajectory`)."""
        return [ep.to_trajectory() for ep in self.episodes]


def read_metadata(path: str | Path) -> DemoMetadata:
    """Read only the metadata of a demo file (fast; the episodes are not checked).

    Raises:
        DemoFileError: if the file cannot be opened or its metadata is missing, newer or malformed.
    """
    with open_h5(path, "r") as f:
        return _read_metadata(f, str(path))


def load_demos(path: str | Path, *, skip_damaged: bool | None = None) -> DemoFile:
    """Read and check every episode of a demo file, and the file's own counters against what it holds.

    A finished episode (one the root counter ``total_episodes`` counts) that is unmarked, unreadable, missing
    or fails its checks (shapes, values, its stored map) is damage: the file is refused, naming the episode,
    unless ``skip_damaged`` (default: the command's ``--skip-damaged``, :mod:`demo_rl.damage`), which drops it
    and says so on stderr. The unfinished group of an interrupted write (after the counted ones) is ignored and counted.

    Raises:
        DemoFileError: a one-line message naming the file (and episode) and the first problem found.
    """
    where = str(path)
    skip = skipping() if skip_damaged is None else skip_damaged
    with open_h5(path, "r") as f:
        meta = _read_metadata(f, where)
        counted, counted_steps = root_counts(f, where)
        scan = scan_episodes(f, counted)
        damaged = dict(scan.damaged)
        episodes = []
        for i in scan.complete:
            try:
                episodes.append(
                    read_episode(f[f"episode_{i}"], meta, where=f"{where}: episode_{i}", index=i, source=where)
                )
            except DemoFileError as exc:
                damaged[f"episode_{i}"] = str(exc).removeprefix(f"{where}: episode_{i}: ")
    present = [_episode_number(n) for n, why in damaged.items() if why != ABSENT]
    ids = sorted([ep.index for ep in episodes] + present)
    if ids != list(range(len(ids))):
        missing = next(i for i in range(len(ids) + 1) if i not in ids)
        raise DemoFileError(f"{where}: episode ids are not contiguous (episode_{missing} is missing)")
    if damaged:
        _report_damage(where, damaged, counted, counted_steps, episodes, skip)
    else:
        steps = sum(ep.num_steps for ep in episodes if ep.index < counted)
        if steps != counted_steps:
            raise DemoFileError(
                f"{where}: the file counts {counted_steps:,} steps in its {counted} finished episodes, they hold "
                f"{steps:,}: the file is damaged"
            )
    return DemoFile(
        paths=(Path(path),),
        metadata=meta,
        episodes=tuple(episodes),
        skipped_incomplete=len(scan.unfinished),
        skipped_damaged=tuple(f"{where}: {name}" for name in sorted(damaged, key=_episode_number)),
    )


def _episode_number(name: str) -> int:
    return int(name.removeprefix("episode_"))


def _report_damage(
    where: str, damaged: dict[str, str], counted: int, steps: int, episodes: list[Episode], skip: bool
) -> None:
    """Refuse a file with damaged episodes (one line naming them), or, when skipping, say what was skipped."""
    names = sorted(damaged, key=_episode_number)
    first = names[0]
    listed = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
    readable = f"{len(episodes)} episodes and {sum(ep.num_steps for ep in episodes):,} steps are readable"
    if not skip:
        raise DemoFileError(
            f"{where}: {len(names)} damaged episode(s) ({listed}): {first}: {damaged[first]}; the file counts "
            f"{counted} episodes and {steps:,} steps, {readable}; pass {SKIP_DAMAGED_FLAG} to train on the others"
        )
    print(
        f"warning: {where}: skipped {len(names)} damaged episode(s) ({listed}; {first}: {damaged[first][:120]}); "
        f"{readable}",
        file=sys.stderr,
    )


def validate(path: str | Path) -> DemoFile:
    """Check a demo file completely and return its contents (the same checks as :func:`load_demos`; a damaged
    episode is always an error here, whatever ``--skip-damaged`` says).

    Raises:
        DemoFileError: a one-line message naming the file (and episode) and the first problem found.
    """
    return load_demos(path, skip_damaged=False)


def concat_demos(files: Sequence[DemoFile]) -> DemoFile:
    """Concatenate demo files whose format fields match (env id, env config, spaces, layout, rate, keys).

    Raises:
        DemoFileError: if ``files`` is empty or two files are incompatible (naming both and the difference).
    """
    if not files:
        raise DemoFileError("no demo files given")
    first = files[0]
    for other in files[1:]:
        mismatch = metadata_mismatch(first.metadata, other.metadata)
        if mismatch is not None:
            raise DemoFileError(f"{_name(other)} is incompatible with {_name(first)}: {mismatch}")
    return DemoFile(
        paths=tuple(p for f in files for p in f.paths),
        metadata=first.metadata,
        episodes=tuple(ep for f in files for ep in f.episodes),
        skipped_incomplete=sum(f.skipped_incomplete for f in files),
        skipped_damaged=tuple(name for f in files for name in f.skipped_damaged),
    )


def load_many(paths: Sequence[str | Path]) -> DemoFile:
    """Load and check several demo files and concatenate them (see :func:`concat_demos`).

    Raises:
        DemoFileError: if a file is invalid or the files are incompatible.
    """
    return concat_demos([load_demos(p) for p in paths])


def _name(f: DemoFile) -> str:
    return ", ".join(str(p) for p in f.paths)


__all__ = ["DemoFile", "concat_demos", "load_demos", "load_many", "read_metadata", "validate"]
