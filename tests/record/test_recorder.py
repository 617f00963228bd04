"""The recording loop with a real viser server and key bridge, driven by a websocket client (no browser).

A :class:`FakePage` (the page protocol without a browser) holds the keys; the loop runs in real time at
20 Hz, so these tests take a few seconds each.
"""

from __future__ import annotations

import json
import re
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from demo_rl.data import DemoWriter, validate
from demo_rl.errors import DemoFileError, MapError, RecordError
from demo_rl.keymap import KEY_NAMES
from demo_rl.record import commands as cmd
from demo_rl.record.commands import Command
from demo_rl.record.config import RecorderConfig
from demo_rl.record.recorder import Recorder, check_port_free, run_recorder
from demo_rl.record.session import INFO_KEYS
from tests.record.test_keybridge import FakePage

WAIT = 10.0  # s


def wait_until(predicate: object, timeout: float = WAIT) -> bool:
    assert callable(predicate)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


def config(out: Path, **kw: object) -> RecorderConfig:
    base: dict[str, object] = {"out": out, "port": 0, "seed": 3, "participant": "tester", "time_limit_s": 60.0}
    base.update(kw)
    return RecorderConfig(**base)  # type: ignore[arg-type]


@pytest.fixture
def driver_page() -> Iterator[object]:
    """Makes a FakePage (heartbeating) that drives a recorder; closed at the end."""
    pages: list[FakePage] = []

    def make(rec: Recorder) -> FakePage:
        bridge = rec.session.bridge
        page = FakePage(bridge, bridge.new_token("test driver"), heartbeat_s=0.1)
        pages.append(page)
        assert wait_until(lambda: bridge.driver == page.token)
        return page

    yield make
    for page in pages:
        page.close()


def test_episode_flow_discard_stop_and_max_episodes(tmp_path: Path, tiny_map_file: Path, driver_page: object) -> None:
    out = tmp_path / "demos.h5"
    with Recorder(config(out, map=str(tiny_map_file), max_episodes=2)) as rec:
        assert callable(driver_page)
        assert rec.status().paused  # nobody drives yet
        page = driver_page(rec)
        page.send("keys", ["KeyW"])
        assert wait_until(lambda: rec.status().episode_steps >= 10)
        assert rec.status().saved_file == 0  # not recording: nothing is written

        # Starting the recording restarts the episode from its reset.
        rec.submit(Command(cmd.START_RECORDING))
        assert wait_until(lambda: rec.status().recording)
        seed = rec.status().episode_seed
        assert wait_until(lambda: rec.status().episode_steps >= 10)
        # Discard: the same episode (same seed) restarts, nothing is written.
        steps_before = rec.status().episode_steps
        rec.submit(Command(cmd.DISCARD_EPISODE))
        assert wait_until(lambda: rec.status().episode_steps < steps_before)
        assert rec.status().episode_seed == seed
        assert "discarded the episode in progress" in rec.status().message
        # Stopping mid-episode keeps it, as not finished; starting again records from a reset.
        assert wait_until(lambda: rec.status().episode_steps >= 5)
        rec.submit(Command(cmd.STOP_RECORDING))
        assert wait_until(lambda: not rec.status().recording)
        assert rec.status().saved_session == 1
        assert "recording stopped, kept as not finished" in rec.status().message
        rec.submit(Command(cmd.TOGGLE_RECORDING))
        assert wait_until(lambda: rec.status().recording)
        # Holding W reaches the goal: a second episode is written, then the session ends by itself.
        assert rec.wait(WAIT * 2), rec.status()
        summary = rec.summary()
    assert rec.error is None
    assert summary.stop_reason == "max episodes"
    assert summary.episodes_written == 2 == summary.episodes_in_file
    demos = validate(out)
    assert demos.num_episodes == 2
    kept, finished = demos.episodes
    assert not kept.success and kept.truncations[-1] and not kept.truncations[:-1].any()
    assert not kept.terminations.any() and kept.num_steps >= 5
    assert kept.time_s == pytest.approx(kept.infos["time_s"][-1])
    assert finished.success
    meta = demos.metadata
    assert meta.env_id == "demo_rl/CarMaze-v0"
    assert meta.key_names == KEY_NAMES
    assert meta.info_keys == INFO_KEYS
    assert meta.control_rate_hz == pytest.approx(20.0)
    for ep in demos.episodes:
        assert ep.participant == "tester" and ep.driver == "human"
        assert ep.seed is not None and ep.difficulty is None  # a fixed map
        assert json.loads(ep.map_spec)["name"] == "tiny"
        assert ep.observations.shape[0] == ep.num_steps + 1
        # Every episode starts at its reset: at the start pose, at rest, zero wall time.
        assert ep.infos["vehicle_x"][0] == pytest.approx(5.0)
        assert ep.infos["vehicle_y"][0] == pytest.approx(18.0)
        assert ep.infos["time_s"][0] == 0.0 and ep.infos["wall_time_s"][0] == 0.0
        assert ep.key_states is not None
        np.testing.assert_array_equal(ep.key_states[:, KEY_NAMES.index("KeyW")], 1)
        np.testing.assert_array_equal(ep.actions, np.tile([1.0, 0.0], (ep.num_steps, 1)))
        assert np.all(np.diff(ep.infos["vehicle_x"]) >= -1e-9)  # straight ahead along +x
        # Real time: about 50 ms of wall time per step.
        wall = ep.infos["wall_time_s"]
        assert wall[-1] == pytest.approx(0.05 * ep.num_steps, rel=0.25)
    assert finished.terminations[-1] and not finished.truncations.any()
    assert kept.seed == finished.seed  # stopping did not reset; starting again restarted the same map


def test_end_and_keep_discard_and_the_events_they_report(
    tmp_path: Path, tiny_map_file: Path, driver_page: object
) -> None:
    out = tmp_path / "keep.h5"
    events: list[str] = []
    with Recorder(config(out, map=str(tiny_map_file), start_recording=True), on_event=events.append) as rec:
        assert callable(driver_page)
        page = driver_page(rec)
        page.send("keys", ["KeyS"])  # reversing never reaches the goal
        assert wait_until(lambda: rec.status().episode_steps >= 6)
        seed = rec.status().episode_seed
        page.send("event", code="KeyE")  # the shortcut: end & keep, then the next episode starts
        assert wait_until(lambda: rec.status().saved_session == 1)
        assert wait_until(lambda: rec.status().episode_steps < 6)
        assert rec.status().recording and rec.status().episode_seed != seed
        assert "ended by the driver, kept as not finished" in rec.status().message
        assert wait_until(lambda: rec.status().episode_steps >= 4)
        page.send("event", code="KeyX")  # discard: says what it dropped
        assert wait_until(lambda: "discarded the episode in progress" in rec.status().message)
        assert rec.status().saved_session == 1
        assert wait_until(lambda: rec.status().episode_steps >= 3)
        rec.stop()  # ends the session: the episode in progress is dropped, and the summary says so
        assert rec.wait(WAIT)
        summary = rec.summary()
    assert summary.episodes_written == 1 and summary.dropped_steps >= 3
    assert "dropped the unfinished episode in progress" in summary.describe()
    assert len(events) == 3, events
    assert events[0].startswith("saved episode 1 of the file: ended by the driver, kept as not finished ("), events
    discarded = r"discarded the episode in progress \(\d+\.\d s, \d+ steps, not saved\): restarted it"
    assert re.fullmatch(discarded, events[1]), events
    assert events[2].startswith("session ended (stopped): dropped the unfinished episode ("), events
    ep = validate(out).episodes[0]
    assert not ep.success and ep.truncations[-1] and ep.seed == seed
    np.testing.assert_array_equal(ep.actions[-1], [-1.0, 0.0])


def test_stop_event_and_time_limit_drop_the_unfinished_episode(
    tmp_path: Path, tiny_map_file: Path, driver_page: object
) -> None:
    out = tmp_path / "demos.h5"
    stop = threading.Event()
    with Recorder(config(out, map=str(tiny_map_file), start_recording=True), stop) as rec:
        assert callable(driver_page)
        driver_page(rec).send("keys", ["KeyS"])  # reversing never reaches the goal
        assert wait_until(lambda: rec.status().episode_steps >= 5)
        stop.set()
        assert rec.wait(WAIT)
        assert rec.summary().stop_reason == "stopped"
    assert rec.removed_empty and not out.exists()  # nothing saved: the new file is not left behind

    summary = run_recorder(config(out, map="A", time_limit_s=0.6, start_recording=True))
    assert summary.stop_reason == "time limit" and summary.removed_empty
    assert summary.episodes_written == 0 and summary.episodes_in_file == 0
    assert "no episode saved" in summary.describe()
    assert summary.timing.ticks >= 8
    assert 15.0 < summary.timing.achieved_hz < 25.0


def test_random_maps_new_map_and_difficulty(tmp_path: Path) -> None:
    with Recorder(config(tmp_path / "r.h5", map="random", difficulty=0.2)) as rec:
        s = rec.session
        first_map, first_seed = s.u.maze_map.to_json(), rec.status().episode_seed
        assert rec.status().difficulty == pytest.approx(0.2)
        rec.submit(Command(cmd.SET_DIFFICULTY, 0.8))
        rec.submit(Command(cmd.NEW_MAP))
        assert wait_until(lambda: rec.status().episode_seed != first_seed)
        assert rec.status().difficulty == pytest.approx(0.8)
        assert s.u.maze_map.to_json() != first_map
        seed = rec.status().episode_seed
        rec.submit(Command(cmd.DISCARD_EPISODE))  # restarts the same random map
        time.sleep(0.2)
        assert rec.status().episode_seed == seed
        rec.submit(Command(cmd.SET_MAP, "B"))
        assert wait_until(lambda: rec.status().map_label == "B")
        assert s.u.maze_map.name == "B" and rec.status().difficulty is None
        rec.submit(Command(cmd.SET_MAP, "no such map"))  # not a choice of the page: ignored
        rec.submit(Command(cmd.SET_PARTICIPANT, "  Ada\x00 \n Lovelace "))
        assert wait_until(lambda: rec.status().participant == "Ada Lovelace")


def test_same_seed_same_maps(tmp_path: Path) -> None:
    maps = []
    for i in range(2):
        with Recorder(config(tmp_path / f"s{i}.h5", map="random", seed=11)) as rec:
            maps.append(rec.session.u.maze_map.to_json())
    assert maps[0] == maps[1]


def test_port_in_use_is_a_record_error(tmp_path: Path) -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        with pytest.raises(RecordError, match=f"port {port} .* in use"):
            check_port_free("127.0.0.1", port)
        with pytest.raises(RecordError, match="in use"):
            Recorder(config(tmp_path / "p.h5", port=port)).start()
    assert not (tmp_path / "p.h5").exists()  # failed before touching the output file


def test_bad_map_and_mismatched_file(tmp_path: Path) -> None:
    with pytest.raises(MapError):
        Recorder(config(tmp_path / "m.h5", map=str(tmp_path / "missing.json"))).start()
    out = tmp_path / "car.h5"
    with Recorder(config(out, map="A", time_limit_s=0.2)) as rec:
        DemoWriter(tmp_path / "empty.h5", rec.session.writer.metadata).close()  # an empty car file
    (tmp_path / "empty.h5").rename(out)
    with pytest.raises(DemoFileError, match="cannot append"):
        Recorder(config(out, vehicle="drone", map="A")).start()
    # Appending a second car session is fine, and the file it appended to stays even if it saved nothing.
    with Recorder(config(out, map="B", time_limit_s=0.2)) as rec:
        assert rec.episodes_at_start == 0
        assert rec.wait(WAIT)
    assert not rec.removed_empty and validate(out).num_episodes == 0


def test_drone_moves_along_both_axes(tmp_path: Path, driver_page: object) -> None:
    out = tmp_path / "drone.h5"
    with Recorder(config(out, vehicle="drone", map="random", difficulty=0.0, start_recording=True)) as rec:
        assert callable(driver_page)
        u = rec.session.u
        x0, y0 = u.vehicle_state()["x"], u.vehicle_state()["y"]
        driver_page(rec).send("keys", ["KeyD", "ArrowUp"])  # right (+x) and up (+y)
        assert wait_until(lambda: rec.status().episode_steps >= 8)
        rec.submit(Command(cmd.STOP_RECORDING))  # keeps the episode
        assert wait_until(lambda: rec.status().saved_session == 1)
        rec.stop()
        assert rec.wait(WAIT)
        log = [s for s in rec.step_log() if s.keys]
        assert log and all(s.action == (1.0, 1.0) for s in log)
        state = u.vehicle_state()
        assert state["x"] > x0 + 0.2 and state["y"] > y0 + 0.2
    demos = validate(out)
    assert demos.metadata.env_id == "demo_rl/DroneMaze-v0" and demos.num_episodes == 1
