"""The demo file format: one self-describing HDF5 file holds many episodes of keyboard or scripted driving.

Modules, in data-flow order: :mod:`~demo_rl.data.schema` (the metadata), :mod:`~demo_rl.data.episode` (one
episode in memory), :mod:`~demo_rl.data.writer` (crash-safe recording), :mod:`~demo_rl.data.reader` (checked
loading, concatenation, imitation trajectories), :mod:`~demo_rl.data.compat` (demos vs. an env),
:mod:`~demo_rl.data.assist` (interventions), :mod:`~demo_rl.data.perturb` (perturbed driving),
:mod:`~demo_rl.data.stats` (``demos info``),
:mod:`~demo_rl.data.minari_export` (``demos export``), :mod:`~demo_rl.data.h5io` (the HDF5 details) and
:mod:`~demo_rl.data.testing` (synthetic files for tests).

File layout (schema version 1; version 2 adds assisted driving, :mod:`~demo_rl.data.assist`; version 3
perturbed driving, :mod:`~demo_rl.data.perturb`) — Minari's HDF5 layout plus demo-rl's self-description::

    /                                   root attributes:
        format = "demo_rl.demos"        marks a demo-rl file
        schema_version = 1, 2 or 3      readers refuse newer versions; the lowest that describes the file
        assisted = True                 only in assisted files (record --assist), schema version 2
        perturbation                    JSON of the PerturbConfig; only in perturbed files (--perturb), version 3
        env_id                          e.g. "demo_rl/CarMaze-v0"
        env_config                      JSON of the env kwargs
        observation_space, action_space JSON, Minari's serialisation {"type": "Box", dtype, shape, low, high}
        observation_layout              JSON list of {name, start, stop, scale, description}
        control_rate_hz                 env steps per simulated second
        key_names                       JSON list, the K recorded keys in column order ([] if none)
        info_keys                       JSON list of the recorded info keys ([] if none)
        description                     free text
        demo_rl_version, package_versions (JSON), created_utc (ISO 8601, UTC)
        total_episodes, total_steps     counters of the finished episodes; readers check them against the groups
    /episode_{id}/                      id = 0, 1, ... contiguous; one group per finished episode
        observations   (T+1, *obs_shape)  obs dtype; row 0 is the reset observation
        actions        (T, *act_shape)    action dtype, finite, within the action space
        rewards        (T,) float64
        terminations   (T,) bool
        truncations    (T,) bool
        infos/<key>    (T+1, ...) float64 per recorded info key (row 0 from reset); the group may be empty
        key_states     (T, K) uint8, 1 = pressed; absent when the driver used no keys (has_key_states=False)
        interventions  (T,) uint8, 1 = the person drove; assisted files only
        agent_actions  (T, *act_shape)    the agent's proposed action at every step; assisted files only
        applied_actions (T, *act_shape)   the action the env stepped with (actions: the label); perturbed only
        perturbed      (T,) uint8, 1 exactly where applied_actions != actions; perturbed files only
        attributes: id, total_steps, seed (if any), success, time_s (simulated s), map (name or full JSON),
            difficulty (if any), participant, driver, recorded_utc, has_key_states,
            complete = True (written last; an unmarked group after the counted ones is an interrupted write and
            is ignored; a counted one that is unmarked or unreadable is damage)

A demo file is a Minari ``main_data.hdf5`` as it is; :func:`export_minari` adds the ``metadata.json`` Minari
needs (see :mod:`~demo_rl.data.minari_export`).
"""

from __future__ import annotations

from demo_rl.data.compat import check_compatible
from demo_rl.data.episode import Episode, map_label
from demo_rl.data.minari_export import default_dataset_id, export_minari
from demo_rl.data.reader import DemoFile, concat_demos, load_demos, load_many, read_metadata, validate
from demo_rl.data.schema import SCHEMA_VERSION, DemoMetadata, ObsField, layout_from_dicts, metadata_mismatch
from demo_rl.data.stats import DemoStats, format_stats, summarize
from demo_rl.data.writer import DemoWriter

__all__ = [
    "SCHEMA_VERSION",
    "DemoFile",
    "DemoMetadata",
    "DemoStats",
    "DemoWriter",
    "Episode",
    "ObsField",
    "check_compatible",
    "concat_demos",
    "default_dataset_id",
    "export_minari",
    "format_stats",
    "layout_from_dicts",
    "load_demos",
    "load_many",
    "map_label",
    "metadata_mismatch",
    "read_metadata",
    "summarize",
    "validate",
]
