"""Named slices of an observation vector: the one definition shared by the envs and the demo files."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demo_rl.errors import DemoFileError


@dataclass(frozen=True)
class ObsField:
    """One named slice ``obs[start:stop]`` of the observation vector.

    Attributes:
        name: short identifier, e.g. ``"lidar"`` or ``"speed"``.
        start: first index of the slice.
        stop: one past the last index of the slice.
        scale: the normalisation the env applied to the raw quantity (one factor or one per element), as the
            env documents it.
        description: free text, ideally with the unit of the raw quantity.
    """

    name: str
    start: int
    stop: int
    scale: float | tuple[float, ...] = 1.0
    description: str = ""

    def __post_init__(self) -> None:
        """Normalise ``scale`` to floats; reject empty names and empty or negative slices."""
        if isinstance(self.scale, (list, tuple, np.ndarray)):
            object.__setattr__(self, "scale", tuple(float(s) for s in self.scale))
        else:
            object.__setattr__(self, "scale", float(self.scale))
        if not self.name:
            raise DemoFileError("observation layout: a field has an empty name")
        if not 0 <= self.start < self.stop:
            raise DemoFileError(
                f"observation layout: field {self.name!r} has an empty or negative slice [{self.start}, {self.stop})"
            )
