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

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from demo_rl.data.episode import Episode
from demo_rl.data.h5io import episode_ids, iter_episodes, open_h5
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
    """

    paths: tuple[Path, ...]
    metadata: DemoMetadata
    episodes: tuple[Episode, ...]
    skipped_incomplete: int = 0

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


def load_demos(path: str | Path) -> DemoFile:
    """Read and check every episode of a demo file.

    Raises:
        DemoFileError: a one-line message naming the file (and episode) and the first problem found.
    """
    where = str(path)
    with open_h5(path, "r") as f:
        meta = _read_metadata(f, where)
        ids, incomplete = episode_ids(f)
        if ids != list(range(len(ids))):
            missing = next(i for i in range(len(ids) + 1) if i not in ids)
            raise DemoFileError(f"{where}: episode ids are not contiguous (episode_{missing} is missing)")
        episodes = tuple(iter_episodes(f, meta, where))
    return DemoFile(paths=(Path(path),), metadata=meta, episodes=episodes, skipped_incomplete=len(incomplete))


def validate(path: str | Path) -> DemoFile:
    """Check a demo file completely and return its contents (the same checks as :func:`load_demos`).

    Raises:
        DemoFileError: a one-line message naming the file (and episode) and the first problem found.
    """
    return load_demos(path)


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
