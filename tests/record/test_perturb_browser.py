"""``record --perturb`` in headless Chromium: the page says when it perturbs, the file keeps the keys as labels.

A :class:`Recorder` on map A at a high perturbation rate (so the test does not wait long for one); one tab
drives with W held. The HUD heading must say PERTURBING while a perturbation is applied (and not between
perturbations), and the HUD show the session's level; the kept episode must validate, with the held keys as the
labels and the applied action different from them exactly at the flagged steps.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.record.browser import CHROMIUM
from tests.record.test_recorder_browser import WAIT, browser, click_scene, new_context, open_tab, wait_until

pytestmark = [
    pytest.mark.browser,
    pytest.mark.timeout(300),
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"browser test needs Chromium at {CHROMIUM}"),
]

from demo_rl.data import validate  # noqa: E402
from demo_rl.data.perturb import PerturbConfig  # noqa: E402
from demo_rl.keymap import keys_from_state_vector, keys_to_action  # noqa: E402
from demo_rl.record.config import RecorderConfig  # noqa: E402
from demo_rl.record.recorder import Recorder  # noqa: E402

__all__ = ["browser", "new_context"]  # the fixtures, shared with the recorder's browser tests

OFTEN = PerturbConfig(level=1.0, rate_hz=4.0, min_duration_s=0.5, max_duration_s=1.0)


def test_the_page_says_when_it_perturbs(new_context: Any, tmp_path: Path) -> None:
    out = tmp_path / "perturbed.h5"
    cfg = RecorderConfig(out=out, map="A", port=0, time_limit_s=120, seed=4, start_recording=True, perturb=OFTEN)
    with Recorder(cfg) as rec:
        tab = open_tab(new_context(viewport={"width": 1024, "height": 640}), rec.url, "driver")
        tab.get_by_role("heading", name=re.compile("REC")).wait_for()
        tab.get_by_text(re.compile(r"level 1")).wait_for()  # the session's level
        click_scene(tab)
        tab.keyboard.down("KeyW")
        tab.get_by_role("heading", name=re.compile("PERTURBING")).wait_for(timeout=WAIT * 1e3)
        tab.get_by_role("heading", name=re.compile("^(?!.*PERTURBING).*REC")).wait_for()  # and goes when it ends
        tab.get_by_role("heading", name=re.compile("PERTURBING")).wait_for()
        assert wait_until(lambda: sum(s.perturbed for s in rec.step_log() if s.recording) >= 5)
        tab.keyboard.up("KeyW")
        tab.keyboard.press("KeyR")  # stop recording: keeps the episode as not finished
        tab.get_by_text(re.compile("recording stopped, kept as not finished")).wait_for()
        rec.stop()
        assert rec.wait(WAIT)
    assert rec.error is None
    demos = validate(out)
    assert demos.num_episodes == 1 and demos.metadata.perturbation == OFTEN.to_json_dict()
    ep = demos.episodes[0]
    assert ep.applied_actions is not None and ep.perturbed is not None and ep.key_states is not None
    assert ep.perturbed.sum() >= 5
    for keys, label in zip(ep.key_states, ep.actions, strict=True):  # the labels are the keys' actions
        np.testing.assert_array_equal(keys_to_action(keys_from_state_vector(keys), "car"), label)
    differs = np.any(ep.applied_actions != ep.actions, axis=1)
    assert differs.tolist() == ep.perturbed.astype(bool).tolist()
