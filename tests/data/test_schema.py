"""Metadata: attributes round trip, Minari-compatible space serialisation, mismatch messages."""

from __future__ import annotations

import json
from dataclasses import replace

import gymnasium
import numpy as np
import pytest

from demo_rl.data.schema import DemoMetadata, ObsField, layout_from_dicts, metadata_mismatch, space_to_dict
from demo_rl.errors import DemoFileError


def test_attrs_round_trip(meta: DemoMetadata) -> None:
    back = DemoMetadata.from_attrs(meta.to_attrs(), where="f.h5")
    assert back == meta
    assert metadata_mismatch(meta, back) is None
    assert {"numpy", "h5py", "gymnasium", "python"} <= set(meta.package_versions)
    assert meta.created_utc.endswith("Z") and meta.schema_version == 1


def test_space_serialisation_matches_minari() -> None:
    serialization = pytest.importorskip("minari.serialization")
    box = gymnasium.spaces.Box(np.array([-np.inf, 0.0]), np.array([np.inf, 0.1]), dtype=np.float32)
    assert space_to_dict(box) == json.loads(serialization.serialize_space(box))


def test_env_config_is_stored_as_json_data(meta: DemoMetadata) -> None:
    m = replace(meta, env_config={"size": (3, 4), "gain": np.float32(0.5), "arr": np.arange(2)})
    assert m.env_config == {"size": [3, 4], "gain": 0.5, "arr": [0, 1]}


def test_layout_from_dicts_and_scale_lists() -> None:
    (f,) = layout_from_dicts([{"name": "lidar", "start": 0, "stop": 3, "scale": [1, 2, 3]}])
    assert f == ObsField("lidar", 0, 3, (1.0, 2.0, 3.0))
    with pytest.raises(DemoFileError, match="empty or negative slice"):
        ObsField("x", 3, 3)
    with pytest.raises(DemoFileError, match=r"observation layout\[0\]: missing required key 'stop'"):
        layout_from_dicts([{"name": "x", "start": 0}])


def test_mismatch_ignores_provenance_but_not_config(meta: DemoMetadata) -> None:
    assert metadata_mismatch(meta, replace(meta, created_utc="2000-01-01T00:00:00Z", description="x")) is None
    assert metadata_mismatch(meta, replace(meta, env_config={"map": "B"})) == (
        'env config differs: {"lidar_rays": 16, "map": "A"} vs {"map": "B"}'
    )
    assert metadata_mismatch(meta, replace(meta, info_keys=("speed",))) == "info keys differ: [] vs ['speed']"
