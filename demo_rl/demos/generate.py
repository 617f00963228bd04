"""Scripted demonstrations: the heuristic drivers write demo files in the browser recorder's format.

:func:`generate_demos` (``demo-rl demos generate``) drives ``episodes`` episodes with a heuristic driver
(:func:`demo_rl.agents.scripted_driver`) and writes them with :class:`~demo_rl.data.writer.DemoWriter`.

Maps and seeds. With ``map_spec=None`` every attempt gets its own random map: attempt ``j`` of a call uses seed
``s = seed + j`` (seeds already used by episodes of an appended file are skipped), the map
``generate_map(s, difficulty, vehicle)`` and ``env.reset(seed=s)``; the episode stores ``s``, the difficulty
and the map's full JSON, so the same seed gives the same file (except the creation and recording times) and
every episode can be replayed. Seeds must stay below :data:`MAX_DEMO_SEED` (training seeds are small,
evaluation map seeds start at 10,000,000 and above), so no demo map is an evaluation map. With a fixed
map (a built-in name or a JSON file) every episode starts from the same pose; the drivers are deterministic,
so the episodes repeat. The test maps D and E (and copies of their geometry) are refused: training must never
see them.

Quantisation. With ``quantise=True`` the driver's actions are -1, 0 or +1 per axis, like a keyboard
(:class:`demo_rl.drivers.QuantisedDriver`), and every step also stores ``key_states``: the arrow keys a
keyboard would have held to produce the action, in the recorder's :data:`~demo_rl.keymap.KEY_NAMES`
columns. The table is the inverse of :func:`~demo_rl.keymap.keys_to_action`, built from it, so
``keys_to_action(keys_from_state_vector(key_states[t]), vehicle) == actions[t]`` holds by construction.

The human model. ``driver="human-model"`` (:mod:`demo_rl.drivers.human`) is always quantised; its episodes'
``driver`` and (by default) ``participant`` are ``"human-model"``, and its settings (``driver_config``, a
:class:`~demo_rl.drivers.human.HumanModelConfig`) are written as JSON into the file's description, so the file
says how it was driven, and appending needs the same settings.

Format. The metadata is the recorder's where it can be: ``env_config = {}`` (map, difficulty and seed are
per episode, so runs at several difficulties can be appended to one file) and, with quantisation, the
recorder's key names. Per-step infos are off by default: the HDF5 format (``LIBVER`` v1.8) costs about 3 kB
per dataset, and the recorder's eleven info datasets would double the size of these short episodes; a replay
from the stored map and seed recovers them. With ``infos=True`` the recorder's :data:`INFO_KEYS` are stored
(``wall_time_s`` holding the simulated time, so the file stays deterministic), and a quantised file then has
exactly the metadata of a browser file of the same vehicle, so the two load together
(:func:`~demo_rl.data.load_many`).

Successes. By default only successful episodes are written: a failed attempt is discarded and retried with the
next seed, at most ``max_retries`` times in a row; the summary reports a shortfall. ``only_success=False`` writes
failed episodes too (``success=False``). The file description says which, and appending requires a file with
the same description (the same settings).

Perturbation (DART). With ``perturb=LEVEL > 0`` (``--perturb``) the applied action is pushed off the driver's
now and then (:mod:`demo_rl.data.perturb`: the process, its :class:`~demo_rl.data.perturb.PerturbConfig` and its
generator, seeded with each episode's reset seed); the env steps with the applied action, ``actions`` and the key
states hold the driver's own choice from the state it sees (the label behaviour cloning trains on), and every
step also stores ``applied_actions`` and ``perturbed``. The file is schema version 3 and records the settings;
appending needs the same ones. ``perturb=0`` writes exactly the plain file.

Crash safety. Each episode is committed when it ends (the writer's semantics, :mod:`demo_rl.data.writer`): killing
the generator loses at most the episode being driven; running it again with ``--append``, the same seed and the
missing number of episodes completes the file as an uninterrupted run would have (the seeds in the file are
skipped). By default every commit is atomic: a copy of the file is fsynced and renamed over it, so even a kill
during the commit leaves a complete file. That costs about 10 ms plus 2 ms per MB of file per episode, against
0.1–0.3 s of simulation per episode (measured: 100 car episodes, 4.3 MB, took 24.7 s atomic and 21.7 s in place);
the cost grows with the square of the episode count, to about a quarter of the time at 1,000 episodes.
``atomic=False`` (``--in-place``) writes in place for such large files; a kill during a commit (about a millisecond
per episode) can then damage the file, which is regenerated with the same command.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from demo_rl.agents import scripted_driver
from demo_rl.config import to_dict
from demo_rl.data.perturb import PerturbConfig, Perturber, perturb_rng
from demo_rl.data.schema import DemoMetadata
from demo_rl.data.writer import DemoWriter
from demo_rl.demos.arguments import (
    HUMAN_MODEL,
    MAX_DEMO_SEED,
    check_appendable,
    check_arguments,
    check_driver,
    resolve_demo_map,
)
from demo_rl.drivers.human import HumanModelConfig
from demo_rl.envs.registration import ENV_IDS, register_envs
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.keymap import KEY_NAMES, key_state_vector, keys_to_action
from demo_rl.maps.builtin import BUILTIN_NAMES
from demo_rl.maps.generator import generate_map
from demo_rl.maps.model import MazeMap

if TYPE_CHECKING:
    from demo_rl.agents.base import Agent as Driver

DEFAULT_DIFFICULTY = 0.5
"""Difficulty of the random maps when none is given."""
DEFAULT_MAX_RETRIES = 20
"""Failed attempts in a row (with ``only_success``) before the generator gives up."""
DEFAULT_PARTICIPANT = "heuristic"
"""The ``participant`` attribute of generated episodes (the human model's: ``"human-model"``)."""

ENV_INFO_KEYS = ("time_s", "checkpoints_passed", "checkpoints_total", "collisions", "success", "path_length_m")
"""Env info keys recorded per step (as :data:`demo_rl.record.session.ENV_INFO_KEYS`)."""
VEHICLE_INFO_KEYS = ("vehicle_x", "vehicle_y", "vehicle_heading", "vehicle_speed", "wall_time_s")
"""Pose (m, rad), speed (m/s) and time since the reset (s), as the recorder adds them."""
INFO_KEYS = ENV_INFO_KEYS + VEHICLE_INFO_KEYS
"""The ``info_keys`` of generated files: the recorder's (:data:`demo_rl.record.session.INFO_KEYS`; kept equal to
it by a test, so that this module does not import the recorder and viser)."""

ARROW_KEYS = ("ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight")
"""The keys a quantised driver "holds": the arrows (a keyboard driver uses either the arrows or WASD)."""


@dataclass(frozen=True)
class GenerationSummary:
    """What :func:`generate_demos` did.

    Attributes:
        path: the demo file.
        vehicle: "car" or "drone".
        driver: the ``driver`` attribute of the written episodes ("heuristic", "heuristic-quantised",
            "human-model", ...).
        requested: episodes asked for.
        episodes: episodes written by this call.
        successes: successful episodes among them.
        steps: steps written by this call.
        attempts: episodes driven (written ones and discarded failures).
        failures: failed attempts (discarded with ``only_success``, else written).
        seeds: the reset seeds of the attempts, in order.
        file_episodes: episodes in the file afterwards.
        file_steps: steps in the file afterwards.
        elapsed_s: wall-clock duration (s).
    """

    path: Path
    vehicle: str
    driver: str
    requested: int
    episodes: int
    successes: int
    steps: int
    attempts: int
    failures: int
    seeds: tuple[int, ...]
    file_episodes: int
    file_steps: int
    elapsed_s: float

    @property
    def complete(self) -> bool:
        """Whether all requested episodes were written (False when the retries ran out)."""
        return self.episodes == self.requested

    def describe(self) -> str:
        """One line for the CLI, e.g. ``wrote 10 episodes (1234 steps, 100% success) to FILE in 2.1 s; ...``."""
        rate = 100.0 * self.successes / self.episodes if self.episodes else 0.0
        seeds = f"seeds {min(self.seeds)}–{max(self.seeds)}" if self.seeds else "no seeds"
        return (
            f"wrote {_count(self.episodes, 'episode')} ({self.steps} steps, {rate:.0f}% success) to {self.path} "
            f"in {self.elapsed_s:.1f} s; {_count(self.attempts, 'attempt')}, {self.failures} failed; {seeds}; "
            f"the file now holds {_count(self.file_episodes, 'episode')}, {self.file_steps} steps"
        )


def driver_label(driver: str, quantise: bool) -> str:
    """The ``driver`` attribute of generated episodes: ``"heuristic"``, ``"heuristic-quantised"`` or
    ``"human-model"`` (a keyboard driver by nature, never labelled quantised)."""
    return f"{driver}-quantised" if quantise and driver != HUMAN_MODEL else driver


def file_description(
    vehicle: str,
    driver: str,
    *,
    quantise: bool,
    only_success: bool,
    infos: bool,
    driver_config: HumanModelConfig | None = None,
) -> str:
    """The description of a generated file; appending requires the same one (the same settings).

    For the human model it holds its settings (``driver_config``, default :class:`HumanModelConfig`) as JSON.
    """
    label = driver_label(driver, quantise)
    parts = [
        f"Scripted demonstrations ({vehicle}) from the {driver} driver (demo_rl.drivers, episode driver "
        f"{label!r}), written by `demo-rl demos generate`.",
        "Actions quantised to -1/0/+1 per axis like a keyboard (demo_rl.drivers.quantise); key_states are the "
        "arrow keys a keyboard would have held for each action, in the recorder's key columns."
        if quantise
        else "Continuous actions (not quantised); no key_states.",
        "Only successful episodes: a failed attempt was discarded and retried with the next seed."
        if only_success
        else "Successful and failed episodes (see each episode's success attribute).",
        *_human_model_description(driver, driver_config),
        "Every episode stores its map (built-in name or full JSON), difficulty and seed; a random map is "
        "generate_map(seed, difficulty, vehicle), and the episode starts with env.reset(seed=seed).",
        "Infos as the recorder's, except that wall_time_s is the simulated time."
        if infos
        else "No per-step infos (replay an episode from its map and seed to get them).",
    ]
    return " ".join(parts)


def _human_model_description(driver: str, config: HumanModelConfig | None) -> list[str]:
    if driver != HUMAN_MODEL:
        return []
    settings = json.dumps(to_dict(config or HumanModelConfig()))
    return [
        "The human model (demo_rl.drivers.human) is the keyboard-quantised heuristic driver with a person's "
        "imperfections (reaction delay, cruise speed, key holds, late braking); no person drove.",
        f"Human-model parameters (HumanModelConfig): {settings}.",
    ]


def action_key_table(vehicle: str) -> dict[tuple[float, float], np.ndarray]:
    """Keyboard action → key-state vector (:data:`KEY_NAMES` columns) for the nine arrow-key combinations.

    Built by applying :func:`~demo_rl.keymap.keys_to_action` to every combination of at most one key
    per axis, so it is the exact inverse of the recorder's mapping.

    Raises:
        ConfigError: for an unknown vehicle.
    """
    up, down, left, right = ARROW_KEYS
    table: dict[tuple[float, float], np.ndarray] = {}
    for vertical, horizontal in itertools.product((None, up, down), (None, left, right)):
        held = frozenset(k for k in (vertical, horizontal) if k is not None)
        action = keys_to_action(held, vehicle)
        table[(float(action[0]), float(action[1]))] = key_state_vector(held)
    assert len(table) == 9, "each key combination must give its own action"
    return table


def generate_demos(
    out: str | Path,
    *,
    vehicle: str,
    episodes: int,
    difficulty: float | None = None,
    seed: int = 0,
    quantise: bool | None = None,
    map_spec: str | Path | None = None,
    only_success: bool = True,
    max_retries: int = DEFAULT_MAX_RETRIES,
    driver: str = "heuristic",
    driver_config: HumanModelConfig | None = None,
    participant: str | None = None,
    infos: bool = False,
    append: bool = False,
    atomic: bool = True,
    progress: bool = False,
    perturb: float = 0.0,
) -> GenerationSummary:
    """Drive ``episodes`` episodes with a scripted driver and write them to the demo file ``out``.

    Args:
        out: the demo file (.h5) to create, or to append to with ``append``.
        vehicle: "car" or "drone".
        episodes: episodes to write (with ``only_success``: successful ones).
        difficulty: difficulty of the random maps, in [0, 1]; default :data:`DEFAULT_DIFFICULTY`. Not with
            ``map_spec``.
        seed: first seed; attempt ``j`` uses seed ``seed + j`` (skipping seeds the file already has).
        quantise: keyboard-like -1/0/+1 actions, with ``key_states``; None: the driver's way (the human model
            is quantised, the other drivers are not). The human model cannot be unquantised.
        map_spec: a fixed map (built-in name other than D/E, or a JSON file) instead of random maps.
        only_success: write only successful episodes, retrying failures with the next seed.
        max_retries: with ``only_success``, give up after this many failed attempts in a row.
        driver: the driver name for :func:`~demo_rl.agents.scripted_driver`.
        driver_config: the human model's settings (only with ``driver="human-model"``; None: the defaults).
        participant: the ``participant`` attribute of the episodes; None: :data:`DEFAULT_PARTICIPANT`, or
            ``"human-model"`` for the human model.
        infos: also record the recorder's per-step infos (:data:`INFO_KEYS`); about doubles the file size.
        append: add to an existing file (which must have been generated with the same settings).
        atomic: commit every episode through a renamed copy of the file (module docstring); false writes in
            place, faster for files of thousands of episodes, but a kill during a commit can damage the file.
        progress: show a tqdm progress bar (on stderr).
        perturb: the perturb level in [0, 1] (DART, see the module docstring); 0 perturbs nothing.

    Returns:
        What was written; ``summary.complete`` is False if the retries ran out first (the episodes written
        until then are in the file).

    Raises:
        ConfigError: for bad arguments, a test map, or seeds reaching :data:`MAX_DEMO_SEED`.
        DemoFileError: if ``out`` exists and ``append`` is false, or cannot be appended to.
        MapError: if ``map_spec`` cannot be loaded.
    """
    started = time.perf_counter()
    path = Path(out)
    fixed = check_arguments(path, vehicle, episodes, difficulty, seed, map_spec, max_retries, append)
    quantised = check_driver(driver, driver_config, quantise)
    settings = PerturbConfig(level=float(perturb))  # checks the level before anything runs
    participant = _default_participant(driver) if participant is None else participant
    fixed_name = _builtin_name(map_spec) if fixed is not None else None  # stored by name; other maps as JSON
    level = DEFAULT_DIFFICULTY if difficulty is None else float(difficulty)
    label = driver_label(driver, quantised)
    description = file_description(
        vehicle, driver, quantise=quantised, only_success=only_success, infos=infos, driver_config=driver_config
    )
    used = check_appendable(path, description) if path.exists() else set()

    register_envs()
    env = gym.make(ENV_IDS[vehicle], map=fixed, difficulty=level)
    try:
        pilot = scripted_driver(driver, vehicle, env, quantise=quantised, config=driver_config)
        episode = _EpisodeDriver(env, pilot, vehicle, quantised, infos, settings)
        meta = _metadata(env, description, quantised=quantised, infos=infos, perturbation=episode.perturbation)
        tally = _Tally()
        candidates = (s for s in itertools.count(seed) if s not in used)
        with DemoWriter(path, meta, atomic=atomic) as writer, _progress_bar(episodes, label, progress) as bar:
            while tally.written < episodes and (not only_success or tally.in_a_row < max_retries):
                s = next(candidates)
                if s >= MAX_DEMO_SEED:
                    raise ConfigError(f"seed {s} reached {MAX_DEMO_SEED:,}: demo seeds must stay below it")
                m = fixed if fixed is not None else generate_map(s, level, vehicle)
                ok, time_s = episode.drive(
                    writer,
                    m,
                    seed=s,
                    map_spec=fixed_name or m.to_json(),
                    difficulty=None if fixed is not None else level,
                    driver=label,
                    participant=participant,
                )
                keep = ok or not only_success
                tally.attempted(s, ok, keep=keep, writer=writer, time_s=time_s)
                bar.set_postfix(attempts=len(tally.seeds), failed=tally.failures, refresh=False)
                if keep:
                    bar.update(1)
            file_episodes, file_steps = writer.episodes_written, writer.steps_written
    finally:
        env.close()
    return tally.summary(path, vehicle, label, episodes, (file_episodes, file_steps), time.perf_counter() - started)


def _default_participant(driver: str) -> str:
    """The ``participant`` of generated episodes when none is given: the human model's name, or the default."""
    return HUMAN_MODEL if driver == HUMAN_MODEL else DEFAULT_PARTICIPANT


def _metadata(
    env: gym.Env[Any, Any], description: str, *, quantised: bool, infos: bool, perturbation: PerturbConfig | None
) -> DemoMetadata:
    """The file's metadata: the recorder's, with the key names of a quantised driver, the infos if kept and the
    perturbation settings if it perturbs."""
    return DemoMetadata.for_env(
        env,
        env_config={},
        key_names=KEY_NAMES if quantised else (),
        info_keys=INFO_KEYS if infos else (),
        description=description,
        perturbation=perturbation.to_json_dict() if perturbation is not None else None,
    )


@dataclass
class _Tally:
    """What :func:`generate_demos` has done so far."""

    seeds: list[int] = field(default_factory=list)
    """The seed of every attempt."""
    written: int = 0
    """Episodes written."""
    successes: int = 0
    """Successful episodes written."""
    steps: int = 0
    """Steps of the episodes written."""
    failures: int = 0
    """Failed attempts (written or not)."""
    in_a_row: int = 0
    """Failed attempts since the last success."""

    def summary(
        self, path: Path, vehicle: str, driver: str, requested: int, in_file: tuple[int, int], elapsed_s: float
    ) -> GenerationSummary:
        """The :class:`GenerationSummary` of a call that wrote to ``path`` (``in_file``: its episodes and steps)."""
        return GenerationSummary(
            path=path,
            vehicle=vehicle,
            driver=driver,
            requested=requested,
            episodes=self.written,
            successes=self.successes,
            steps=self.steps,
            attempts=len(self.seeds),
            failures=self.failures,
            seeds=tuple(self.seeds),
            file_episodes=in_file[0],
            file_steps=in_file[1],
            elapsed_s=elapsed_s,
        )

    def attempted(self, seed: int, ok: bool, *, keep: bool, writer: DemoWriter, time_s: float) -> None:
        """Count the attempt with ``seed``; end its episode in ``writer`` if ``keep``, else discard it."""
        self.seeds.append(seed)
        self.failures += not ok
        self.in_a_row = 0 if ok else self.in_a_row + 1
        if keep:
            self.steps += writer.episode_steps
            writer.end_episode(success=ok, time_s=time_s)
            self.written += 1
            self.successes += ok
        else:
            writer.discard_episode()


class _EpisodeDriver:
    """Drives one episode into a writer: reset, the driver's actions, key states and infos per step."""

    def __init__(
        self,
        env: gym.Env[Any, Any],
        pilot: Driver,
        vehicle: str,
        quantise: bool,
        infos: bool,
        perturbation: PerturbConfig | None = None,
    ) -> None:
        self.env = env
        self.pilot = pilot
        self.keys = action_key_table(vehicle) if quantise else None
        self.infos = infos
        self.perturbation = perturbation if perturbation is not None and perturbation.active else None

    def _perturber(self, seed: int) -> Perturber | None:
        """The episode's perturbation process (from its reset seed), or None without perturbation."""
        if self.perturbation is None:
            return None
        space = self.env.action_space
        dt = float(self.env.unwrapped.control_dt)  # type: ignore[attr-defined]
        return Perturber(self.perturbation, space.low, space.high, dt, perturb_rng(seed))  # type: ignore[attr-defined]

    def drive(
        self,
        writer: DemoWriter,
        m: MazeMap,
        *,
        seed: int,
        map_spec: str,
        difficulty: float | None,
        driver: str,
        participant: str,
    ) -> tuple[bool, float]:
        """Drive an episode on ``m`` into ``writer`` (left in progress); return its success and time (s)."""
        env = self.env
        obs, info = env.reset(seed=seed, options={"map": m})
        self.pilot.reset(env)
        writer.begin_episode(
            obs,
            map_spec=map_spec,
            driver=driver,
            seed=seed,
            difficulty=difficulty,
            participant=participant,
            info=self._info(info),
        )
        perturber = self._perturber(seed)
        while True:
            action = self.pilot.act(obs, env)  # the label: the driver's own choice from what it sees
            applied = perturber.apply(action)[0] if perturber is not None else None
            obs, reward, terminated, truncated, info = env.step(action if applied is None else applied)
            keys = self._key_states(action) if self.keys is not None else None
            writer.add_step(
                action, obs, reward, terminated, truncated, keys=keys, info=self._info(info), applied_action=applied
            )
            if terminated or truncated:
                return bool(info["success"]), float(info["time_s"])

    def _key_states(self, action: np.ndarray) -> np.ndarray:
        assert self.keys is not None
        try:
            return self.keys[(float(action[0]), float(action[1]))]
        except KeyError:
            raise DemoFileError(f"the quantised driver returned {action.tolist()}, not a keyboard action") from None

    def _info(self, info: Mapping[str, Any]) -> dict[str, float] | None:
        """The recorder's per-step infos (the env's, the vehicle pose and speed, the simulated time), or None."""
        if not self.infos:
            return None
        state = self.env.unwrapped.vehicle_state()  # type: ignore[attr-defined]
        out = {key: float(info[key]) for key in ENV_INFO_KEYS}
        out.update(
            vehicle_x=state["x"],
            vehicle_y=state["y"],
            vehicle_heading=state["heading"],
            vehicle_speed=state["speed"],
            wall_time_s=float(info["time_s"]),
        )
        return out


# --------------------------------------------------------------------------------------------------- helpers
def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _builtin_name(spec: str | Path | None) -> str | None:
    """The built-in map name of ``spec`` (upper case), or None for a file."""
    text = str(spec) if spec is not None else ""
    return text.upper() if text.upper() in BUILTIN_NAMES else None


class _NoBar:
    """Stands in for a tqdm bar when progress is off."""

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix(self, **kwargs: Any) -> None:
        pass

    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def _progress_bar(total: int, label: str, enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=label, unit="ep", dynamic_ncols=True)


__all__ = [
    "ARROW_KEYS",
    "DEFAULT_DIFFICULTY",
    "DEFAULT_MAX_RETRIES",
    "DEFAULT_PARTICIPANT",
    "HUMAN_MODEL",
    "INFO_KEYS",
    "MAX_DEMO_SEED",
    "GenerationSummary",
    "action_key_table",
    "driver_label",
    "file_description",
    "generate_demos",
    "resolve_demo_map",
]
