"""Settings of a recording session, and the cleaning of user-typed text (participant names, file names)."""

from __future__ import annotations

import dataclasses
import math
import re
import unicodedata
from pathlib import Path

from demo_rl.data.perturb import PerturbConfig
from demo_rl.errors import ConfigError
from demo_rl.record.keyproto import normalize_origin
from demo_rl.vehicles import DEFAULT_VEHICLE, check_vehicle

RANDOM_MAP = "random"
"""``--map`` value for a new random map at every episode."""

MAX_PARTICIPANT_LEN = 64
"""Longest participant name kept (characters)."""

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)
"""The playback speeds of ``demo-rl watch`` (× real time)."""

DEFAULT_OUT_DIR = Path("demos")
"""Folder of the default output file ``demos/<participant>-<vehicle>.h5``."""

_UNSAFE_FILENAME = re.compile(r"[^A-Za-z0-9._-]+")


def clean_participant(name: str) -> str:
    """Normalise a typed participant name for storing in a demo file.

    Unicode is NFC-normalised, control and format characters are dropped, runs of whitespace become one
    space, and the result is cut to :data:`MAX_PARTICIPANT_LEN` characters.

    Args:
        name: The name as typed.

    Returns:
        The cleaned name (possibly empty).
    """
    text = unicodedata.normalize("NFC", str(name))
    text = "".join(" " if ch.isspace() else ch for ch in text if unicodedata.category(ch)[0] != "C")
    return " ".join(text.split())[:MAX_PARTICIPANT_LEN]


def safe_filename(text: str, fallback: str = "anonymous") -> str:
    """Turn user text into a file-name component that cannot leave its folder or surprise a shell.

    Only ASCII letters, digits, ``.``, ``_`` and ``-`` survive (other runs, and runs of dots, become ``_``);
    leading and trailing dots, dashes and underscores are removed, so the result is never ``..``, a hidden
    file, or an option.

    Args:
        text: Any text (e.g. a participant name).
        fallback: Returned when nothing usable is left.

    Returns:
        A non-empty name of at most 64 characters.
    """
    ascii_text = unicodedata.normalize("NFKD", str(text)).encode("ascii", "ignore").decode("ascii")
    name = _UNSAFE_FILENAME.sub("_", ascii_text)
    name = re.sub(r"_{2,}", "_", re.sub(r"\.{2,}", "_", name))
    name = name.strip("._-")[:64].strip("._-")
    return name or fallback


def default_out_path(participant: str, vehicle: str) -> Path:
    """The output file used when ``--out`` is not given: ``demos/<participant>-<vehicle>.h5``.

    Args:
        participant: The participant name (sanitised here).
        vehicle: ``car`` or ``drone``.

    Returns:
        A relative path under :data:`DEFAULT_OUT_DIR`.
    """
    return DEFAULT_OUT_DIR / f"{safe_filename(participant)}-{safe_filename(vehicle)}.h5"


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """One session of the recording page: ``demo-rl record`` (keyboard), ``record --assist`` or ``watch``.

    The mode follows from two fields: without ``agent`` the keyboard drives and ``out`` records (``record``);
    with ``agent`` and ``out`` the agent drives and the person may take the wheel (``record --assist``); with
    ``agent`` and no ``out`` nothing is recorded and the agent drives for the viewers (``watch``).
    """

    out: Path | None
    """The demo file (HDF5); created, or appended to if it exists and matches the env. ``None``: ``watch``."""
    vehicle: str = DEFAULT_VEHICLE
    """``car`` or ``drone``."""
    map: str = RANDOM_MAP
    """A built-in map name (A–E), a map JSON file, or ``random`` for a new random map every episode."""
    difficulty: float = 0.5
    """Difficulty of random maps, in [0, 1] (changeable in the page)."""
    participant: str = ""
    """Pseudonymous name of the driver, stored with every episode (changeable in the page)."""
    host: str = "127.0.0.1"
    """Interface of the web page and the key bridge; keep the loopback default."""
    port: int = 8080
    """TCP port of the web page (0: any free port); the key bridge takes a free port of its own."""
    max_episodes: int | None = None
    """Stop after this many episodes were written in this session (``None``: no limit)."""
    time_limit_s: float | None = None
    """Stop after this many wall-clock seconds (``None``: no limit); an unfinished episode is dropped."""
    seed: int | None = None
    """Seed of the episode seeds (``None``: fresh entropy); with a seed the sequence of maps is reproducible."""
    start_recording: bool = False
    """Record from the first episode without waiting for the start button."""
    show_lidar: bool = True
    """Draw the lidar rays."""
    allowed_origins: tuple[str, ...] = ()
    """Origins (``scheme://host[:port]``) allowed to open the page besides its own (``http://127.0.0.1:PORT``,
    ``localhost`` and ``[::1]``, or ``http://HOST:PORT`` for another ``host``): e.g. the LAN address typed on a
    tablet when serving on ``0.0.0.0``, or a reverse proxy's ``https://`` origin. Connections from any other
    origin are refused."""
    agent: str | None = None
    """The agent that drives (``heuristic``, ``heuristic-quantised``, ``human-model``, a model zip or run folder);
    ``None``: the keyboard drives."""
    speed: float = 1.0
    """``watch``: simulated seconds per wall second, one of :data:`SPEEDS` (changeable in the page)."""
    ghost: str | None = None
    """``watch``: a second agent driving the same map in lockstep, drawn translucent (``None``: none)."""
    handback_s: float = 1.0
    """``record --assist``: the agent takes the wheel back after the person released every driving key this
    long (s of simulated time)."""
    perturb: PerturbConfig = dataclasses.field(default_factory=PerturbConfig)
    """``record --perturb LEVEL`` (DART): push the applied action off the keys' now and then; the file stores
    the keys' action as the label, the applied one and a per-step flag (:mod:`demo_rl.data.perturb`). Level 0
    (the default): no perturbation, a plain file."""

    def __post_init__(self) -> None:
        """Validate and normalise the fields.

        Raises:
            ConfigError: For an unknown vehicle, a difficulty outside [0, 1], a bad port or limit, an allowed
                origin that is not ``scheme://host[:port]``, or options of another mode (no agent to watch, a
                speed or ghost while recording).
        """
        if self.out is not None:
            object.__setattr__(self, "out", Path(self.out))
        elif self.agent is None:
            raise ConfigError("watching needs an agent (--agent)")
        object.__setattr__(self, "participant", clean_participant(self.participant))
        try:
            origins = tuple(dict.fromkeys(normalize_origin(o) for o in self.allowed_origins))
        except ValueError as exc:
            raise ConfigError(f"--allow-origin: {exc}") from None
        object.__setattr__(self, "allowed_origins", origins)
        check_vehicle(self.vehicle)
        if not (math.isfinite(self.difficulty) and 0.0 <= self.difficulty <= 1.0):
            raise ConfigError(f"difficulty must be in [0, 1], got {self.difficulty}")
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"port must be in [0, 65535], got {self.port}")
        if self.seed is not None and self.seed < 0:
            raise ConfigError(f"seed must be ≥ 0, got {self.seed}")
        if self.max_episodes is not None and self.max_episodes < 1:
            raise ConfigError(f"max_episodes must be at least 1, got {self.max_episodes}")
        if self.time_limit_s is not None and not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ConfigError(f"time limit must be a positive number of seconds, got {self.time_limit_s}")
        if not str(self.map).strip():
            raise ConfigError("map must be a built-in name, a map file or 'random'")
        if self.out is not None and self.out.suffix.lower() not in (".h5", ".hdf5"):
            raise ConfigError(f"output file must end in .h5 or .hdf5, got {self.out}")
        if self.speed not in SPEEDS:
            raise ConfigError(f"speed must be one of {', '.join(f'{s:g}' for s in SPEEDS)}, got {self.speed:g}")
        if self.out is not None and (self.speed != 1.0 or self.ghost is not None):
            raise ConfigError("a recording runs at real time without a ghost (--speed and --ghost are for watch)")
        if self.perturb.active and self.mode != "record":
            raise ConfigError("--perturb perturbs a person's keyboard driving: use it with record, without --assist")
        if not (math.isfinite(self.handback_s) and self.handback_s > 0):
            raise ConfigError(f"the hand-back time must be a positive number of seconds, got {self.handback_s}")

    @property
    def mode(self) -> str:
        """``record``, ``assist`` or ``watch``."""
        if self.out is None:
            return "watch"
        return "record" if self.agent is None else "assist"

    @property
    def random_map(self) -> bool:
        """Whether every episode gets a new random map."""
        return self.map.strip().lower() == RANDOM_MAP
