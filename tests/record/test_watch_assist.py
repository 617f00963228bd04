"""``watch`` and ``record --assist`` without a browser: the hand-over rule, the loop with a websocket page.

A :class:`FakePage` (the page protocol without a browser) holds the keys; the loops run in real time.
"""

from __future__ import annotations

import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from demo_rl.data import validate
from demo_rl.errors import ConfigError
from demo_rl.keymap import keys_from_state_vector, keys_to_action
from demo_rl.record import commands as cmd
from demo_rl.record.commands import Command
from demo_rl.record.config import RecorderConfig
from demo_rl.record.pilot import AssistPilot
from demo_rl.record.recorder import Recorder
from tests.record.test_keybridge import FakePage

WAIT = 20.0  # s
REPO = Path(__file__).resolve().parents[2]
CAR_MODEL = REPO / "models" / "car.zip"
DRONE_MODEL = REPO / "models" / "drone.zip"


def wait_until(predicate: Any, timeout: float = WAIT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


class ConstantAgent:
    def reset(self, env: Any) -> None:
        pass

    def act(self, obs: Any, env: Any) -> np.ndarray:
        return np.array([0.5, -0.25], np.float32)


def test_the_person_takes_over_with_a_key_and_hands_back_after_the_wait() -> None:
    pilot = AssistPilot(ConstantAgent(), "const", handback_steps=3)
    seq = [(), (), ("KeyS",), ("KeyS", "KeyA"), (), (), (), (), (), ("KeyR",)]
    got = [pilot.decide(None, frozenset(k), None, "car") for k in seq]
    flags = [d.intervention for d in got]
    # the key steps, then 3 steps without a key (the person still has the wheel), then the agent
    assert flags == [False, False, True, True, True, True, True, False, False, False]
    for d, keys in zip(got, seq, strict=True):
        np.testing.assert_array_equal(d.proposal, [0.5, -0.25])  # proposed at every step
        expected = keys_to_action(frozenset(keys), "car") if d.intervention else d.proposal
        np.testing.assert_array_equal(d.action, expected)
    # T hands back at once; the keys still held through it count again only after a fresh press
    pilot.decide(None, frozenset({"KeyW"}), None, "car")
    assert pilot.person_drives and pilot.hand_back(frozenset({"KeyW"}))
    assert not pilot.decide(None, frozenset({"KeyW"}), None, "car").intervention
    assert not pilot.decide(None, frozenset(), None, "car").intervention
    assert pilot.decide(None, frozenset({"KeyW"}), None, "car").intervention


def test_watch_and_assist_config_rules(tmp_path: Path) -> None:
    assert RecorderConfig(out=None, agent="heuristic").mode == "watch"
    assert RecorderConfig(out=tmp_path / "a.h5", agent="heuristic").mode == "assist"
    assert RecorderConfig(out=tmp_path / "a.h5").mode == "record"
    with pytest.raises(ConfigError, match="watching needs an agent"):
        RecorderConfig(out=None)
    with pytest.raises(ConfigError, match=r"speed must be one of 0\.25, 0\.5, 1, 2, 4"):
        RecorderConfig(out=None, agent="heuristic", speed=3.0)
    with pytest.raises(ConfigError, match="--speed and --ghost are for watch"):
        RecorderConfig(out=tmp_path / "a.h5", agent="heuristic", ghost="heuristic")


@pytest.fixture
def page() -> Any:
    pages: list[FakePage] = []

    def make(rec: Recorder) -> FakePage:
        bridge = rec.session.bridge
        p = FakePage(bridge, bridge.new_token("test"), heartbeat_s=0.1)
        pages.append(p)
        assert wait_until(lambda: bridge.driver == p.token)
        return p

    yield make
    for p in pages:
        p.close()


def test_watch_drives_at_the_chosen_speed_pauses_and_compares(page: Any) -> None:
    events: list[str] = []
    cfg = RecorderConfig(out=None, agent=str(CAR_MODEL), ghost="heuristic", map="C", port=0, seed=1, time_limit_s=90)
    with Recorder(cfg, on_event=events.append) as rec:
        assert rec.status().paused and rec.status().episode_steps == 0  # nobody watches yet
        page(rec)
        assert wait_until(lambda: rec.status().episode_steps >= 20)
        view = rec.status().agent
        assert view is not None and view.driver == "agent" and view.position[0] > 5.0
        session = rec.session
        assert session.ghost is not None and session.ghost.u._steps == session.u._steps  # lockstep
        # speed: simulated time per wall time follows the setting
        for speed in (4.0, 0.5):
            rec.submit(Command(cmd.SET_SPEED, speed))
            assert wait_until(lambda s=speed: rec.status().agent.speed_factor == s)  # type: ignore[union-attr]
            steps0, t0 = rec.status().episode_steps, time.monotonic()
            time.sleep(2.0)
            steps1, t1 = rec.status().episode_steps, time.monotonic()
            rate = (steps1 - steps0) / (t1 - t0) / 20.0
            if steps1 > steps0:  # not across an episode's end
                assert rate == pytest.approx(speed, rel=0.3), (speed, rate)
        rec.submit(Command(cmd.SET_SPEED, 4.0))
        rec.submit(Command(cmd.TOGGLE_PAUSE))
        assert wait_until(lambda: rec.status().agent.user_paused)  # type: ignore[union-attr]
        frozen = rec.status().episode_steps
        time.sleep(0.5)
        assert rec.status().episode_steps == frozen
        rec.submit(Command(cmd.TOGGLE_PAUSE))
        # the episode ends; its time is set against the heuristic's on map C
        assert wait_until(lambda: bool(events), timeout=60)
        view = rec.status().agent
        assert view is not None and view.reference.endswith(" s") and "heuristic" in events[0]
        rec.stop()
        assert rec.wait(WAIT)
    assert rec.error is None and rec.summary().episodes_driven >= 1
    assert "watched" in rec.summary().describe()


def test_assist_records_who_drove_and_the_agent_proposals(tmp_path: Path, page: Any) -> None:
    out = tmp_path / "assist.h5"
    cfg = RecorderConfig(out=out, agent="heuristic", map="A", port=0, seed=2, time_limit_s=90, start_recording=True)
    with Recorder(cfg) as rec:
        p = page(rec)
        assert wait_until(lambda: rec.status().episode_steps >= 15)
        assert rec.status().agent.driver == "agent"  # type: ignore[union-attr]
        p.send("keys", ["KeyS"])
        assert wait_until(lambda: rec.status().agent.driver == "you")  # type: ignore[union-attr]
        held = rec.status().episode_steps
        assert wait_until(lambda: rec.status().episode_steps >= held + 10)
        p.send("keys", [])
        assert wait_until(lambda: rec.status().agent.driver == "agent")  # type: ignore[union-attr]
        after = rec.status().episode_steps
        assert wait_until(lambda: rec.status().episode_steps >= after + 5)
        rec.submit(Command(cmd.END_EPISODE))
        assert wait_until(lambda: rec.status().saved_session == 1)
        rec.stop()
        assert rec.wait(WAIT)
    demos = validate(out)
    assert demos.metadata.assisted and demos.metadata.schema_version == 2
    ep = demos.episodes[0]
    assert ep.driver == "assist:heuristic" and ep.interventions is not None and ep.agent_actions is not None
    check_interventions(ep, handback_steps=20)


def expected_interventions(held: np.ndarray, handback_steps: int, hand_backs: frozenset[int]) -> np.ndarray:
    """Who should have driven: the person from a step with a key held until ``handback_steps`` steps without
    one have passed, or until a T press took effect (at the steps in ``hand_backs``)."""
    out = np.zeros(len(held), dtype=bool)
    human, idle = False, 0
    for t, h in enumerate(held):
        if t in hand_backs:
            human, idle = False, 0
        if h:
            human, idle = True, 0
        elif human:
            idle += 1
            human = idle <= handback_steps
        out[t] = human
    return out


def check_interventions(ep: Any, handback_steps: int, hand_backs: frozenset[int] = frozenset()) -> None:
    """Who drove follows the keys (see :func:`expected_interventions`), the applied action is the keys' while
    the person drives and the agent's otherwise, and the agent's proposals are stored at every step."""
    assert ep.key_states is not None and ep.interventions is not None and ep.agent_actions is not None
    held = np.array([bool(keys_from_state_vector(k)) for k in ep.key_states])
    flags = ep.interventions.astype(bool)
    assert held.any() and not flags[0] and not flags[-1]  # the agent drove first and last
    np.testing.assert_array_equal(flags, expected_interventions(held, handback_steps, hand_backs))
    for t in range(ep.num_steps):
        if flags[t]:
            keys = keys_from_state_vector(ep.key_states[t])
            np.testing.assert_array_equal(ep.actions[t], keys_to_action(keys, "car"))
        else:
            np.testing.assert_allclose(ep.actions[t], ep.agent_actions[t])
    assert np.abs(ep.agent_actions).sum() > 0 and np.isfinite(ep.agent_actions).all()


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "demo_rl", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def test_bad_models_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    corrupt = tmp_path / "broken.zip"
    with zipfile.ZipFile(corrupt, "w") as zf:
        zf.writestr("card.json", "{not json")
    out = tmp_path / "x.h5"
    cases = [
        (("watch", "--agent", str(corrupt), "--port", "0"), "broken.zip"),
        (("watch", "--agent", "nobody", "--port", "0"), "unknown agent 'nobody'"),
        (("watch", "--agent", "heuristic", "--ghost", str(DRONE_MODEL), "--port", "0"), "drone"),
        (("watch", "--agent", "heuristic", "--speed", "3", "--port", "0"), "speed must be one of"),
        (("record", "--assist", str(DRONE_MODEL), "--out", str(out), "--port", "0"), "drone"),
        (("record", "--assist", str(corrupt), "--out", str(out), "--port", "0"), "broken.zip"),
    ]
    for args, needle in cases:
        assert main(list(args)) == 1, args
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], (args, lines)
    assert not out.exists()  # a bad model fails before the demo file is created
    # and through the console entry point, as a user runs it
    proc = run_cli("watch", "--agent", str(DRONE_MODEL), "--vehicle", "car", "--port", "0", cwd=tmp_path)
    assert proc.returncode == 1 and proc.stderr.strip().splitlines() == [
        f"error: {DRONE_MODEL}: a drone model cannot drive the car"
    ], proc.stderr


def test_assist_records_from_the_first_step_and_keeps_a_corrected_episode_at_the_end(tmp_path: Path, page: Any) -> None:
    """The README's assist loop as written: no R, take over, release, stop (Ctrl-C) -> a file with the episode."""
    out = tmp_path / "fix.h5"
    cfg = RecorderConfig(out=out, agent="heuristic", map="A", port=0, seed=4, time_limit_s=90)
    events: list[str] = []
    with Recorder(cfg, on_event=events.append) as rec:
        p = page(rec)
        assert wait_until(lambda: rec.status().episode_steps >= 10)
        assert rec.status().recording  # from the first step, without R
        p.send("keys", ["KeyW"])
        assert wait_until(lambda: rec.status().agent.driver == "you")  # type: ignore[union-attr]
        held = rec.status().episode_steps
        assert wait_until(lambda: rec.status().episode_steps >= held + 5)
        p.send("keys", [])
        assert wait_until(lambda: rec.status().agent.driver == "agent")  # type: ignore[union-attr]
        rec.stop()
        assert rec.wait(WAIT)
    summary = rec.summary()
    assert summary.episodes_written == 1 and summary.dropped_steps == 0, summary.describe()
    assert any("with your corrections" in e for e in events), events
    ep = validate(out).episodes[0]
    assert not ep.success and ep.interventions is not None and ep.interventions[0] == 0
    assert ep.interventions.sum() >= 5 and ep.num_steps >= held + 5


def test_assist_drops_an_uncorrected_episode_at_the_end(tmp_path: Path, page: Any) -> None:
    out = tmp_path / "none.h5"
    cfg = RecorderConfig(out=out, agent="heuristic", map="A", port=0, seed=4, time_limit_s=90)
    with Recorder(cfg) as rec:
        page(rec)
        assert wait_until(lambda: rec.status().episode_steps >= 10)
        rec.stop()
        assert rec.wait(WAIT)
    summary = rec.summary()
    assert summary.episodes_written == 0 and summary.dropped_steps >= 10 and not out.exists()


def test_the_result_line_gets_the_heuristic_time_once_it_is_known() -> None:
    from demo_rl.record.agent_session import AgentDriving
    from demo_rl.record.ghost import Reference

    class Refs:
        def __init__(self) -> None:
            self.known: dict[Any, Reference] = {}

        def get(self, key: Any) -> Reference | None:
            return self.known.get(key)

    class Label:
        agent_label = "car.zip"

    session: Any = AgentDriving()
    refs = Refs()
    session.config = RecorderConfig(out=None, agent="heuristic")
    session.reference, session.pilot, session.episodes_driven, session._message = refs, Label(), 0, ""
    session._seed, session._result = 0, ""
    events: list[str] = []
    session._event = lambda text: (events.append(text), setattr(session, "_message", text))
    session._reference = lambda: None  # the heuristic still drives this map
    import demo_rl.record.agent_session as agent_session

    key = ("map", None)
    original = agent_session.ReferenceTimes.key
    agent_session.ReferenceTimes.key = staticmethod(lambda env, seed: key)  # type: ignore[method-assign]
    try:
        session.u = None
        session._episode_result({"time_s": 21.3, "success": True})
    finally:
        agent_session.ReferenceTimes.key = original  # type: ignore[method-assign]
    assert "still computing" in session._result and "still computing" in events[-1]
    session._refresh_result()
    assert "still computing" in session._result  # not known yet
    refs.known[key] = Reference(time_s=19.5, success=True)
    session._refresh_result()
    assert session._result == "21.3 s (heuristic 19.5 s, +1.8 s)"
    assert events[-1] == "car.zip: 21.3 s (heuristic 19.5 s, +1.8 s)" and session._message == events[-1]
