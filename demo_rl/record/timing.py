"""A fixed-rate tick clock for the recorder's loop, and statistics of how well it kept the rate.

:class:`TickClock` schedules ticks on an absolute grid (``t0 + k·dt``), so a late tick does not shift the
ones after it; a loop that falls more than :data:`MAX_LAG_S` behind (e.g. after a slow map change) gives up
catching up and restarts the grid. :meth:`TickClock.timing` summarises the recent ticks as
:class:`LoopTiming`.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time

import numpy as np

from demo_rl.text import plural

MAX_LAG_S = 0.25
"""When a tick starts this much (s) after its slot, the schedule restarts from now instead of catching up."""

HISTORY = 20 * 60 * 10
"""Ticks kept for the statistics (10 minutes at 20 Hz)."""


@dataclasses.dataclass(frozen=True)
class LoopTiming:
    """How well the loop kept its rate over the recent ticks."""

    ticks: int
    """Ticks in the window."""
    target_hz: float
    """The rate asked for (Hz)."""
    achieved_hz: float
    """Ticks per second of wall time over the window (Hz)."""
    interval_mean_ms: float
    """Mean time between tick starts (ms), leaving out the intervals across a restart or resync."""
    interval_std_ms: float
    """Standard deviation of the time between tick starts (ms): the jitter."""
    interval_p99_ms: float
    """99th percentile of ``|interval - dt|`` (ms)."""
    late_max_ms: float
    """Largest delay of a tick start behind its slot (ms)."""
    work_mean_ms: float
    """Mean busy time of a tick (ms)."""
    work_max_ms: float
    """Largest busy time of a tick (ms)."""
    overruns: int
    """Ticks whose work took longer than ``dt``."""
    resyncs: int
    """Times the schedule restarted after falling more than :data:`MAX_LAG_S` behind."""

    def summary(self) -> str:
        """One line for logs and the CLI."""
        return (
            f"loop {self.achieved_hz:.2f} Hz (target {self.target_hz:g}), interval "
            f"{self.interval_mean_ms:.2f} ± {self.interval_std_ms:.2f} ms (p99 |error| "
            f"{self.interval_p99_ms:.2f} ms, max late {self.late_max_ms:.1f} ms), work "
            f"{self.work_mean_ms:.2f} ms mean / {self.work_max_ms:.1f} ms max, {plural(self.overruns, 'overrun')}, "
            f"{plural(self.resyncs, 'resync')} over {self.ticks} ticks"
        )


class TickClock:
    """Sleep until the next slot of a fixed-rate grid and record when each tick ran.

    Typical use::

        clock = TickClock(0.05)
        while clock.wait(stop_event):
            ...  # the tick's work
            clock.done()
    """

    def __init__(self, dt: float, history: int = HISTORY) -> None:
        """Start a grid at the current time.

        Args:
            dt: Tick period (s).
            history: How many ticks the statistics keep.
        """
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.dt = float(dt)
        self._next = time.perf_counter()
        self._starts: collections.deque[float] = collections.deque(maxlen=history)
        self._late: collections.deque[float] = collections.deque(maxlen=history)
        self._work: collections.deque[float] = collections.deque(maxlen=history)
        self._fresh: collections.deque[bool] = collections.deque(maxlen=history)  # tick follows a restart
        self._restarted = False
        self._tick_start = 0.0
        self._resyncs = 0
        self._lock = threading.Lock()

    def restart(self) -> None:
        """Put the next slot one period from now (after slow work, e.g. a reset, instead of catching up).

        The interval across a restart is left out of the jitter statistics.
        """
        self._next = time.perf_counter() + self.dt
        self._restarted = True

    def wait(self, stop: threading.Event) -> bool:
        """Sleep until the next slot.

        Args:
            stop: Returns early (``False``) when this event is set.

        Returns:
            ``False`` if ``stop`` is set, else ``True`` at the start of the next tick.
        """
        delay = self._next - time.perf_counter()
        if delay > 0 and stop.wait(delay):
            return False
        if stop.is_set():
            return False
        now = time.perf_counter()
        late = now - self._next
        fresh, self._restarted = self._restarted, False
        if late > MAX_LAG_S:
            self._next = now
            late = 0.0
            self._resyncs += 1
            fresh = True
        self._next += self.dt
        self._tick_start = now
        with self._lock:
            self._starts.append(now)
            self._late.append(late)
            self._fresh.append(fresh)
        return True

    def done(self) -> None:
        """Mark the end of the current tick's work."""
        with self._lock:
            self._work.append(time.perf_counter() - self._tick_start)

    def now(self) -> float:
        """The clock's time base (``time.perf_counter()``, s), for :meth:`timing`'s ``since``."""
        return time.perf_counter()

    def timing(self, since: float | None = None) -> LoopTiming:
        """Statistics of the recent ticks (thread-safe).

        Args:
            since: Only the ticks that started at or after this :meth:`now` value (e.g. while a test floods the
                page); ``None``: all kept ticks. ``resyncs`` always counts the whole run.

        Returns:
            The statistics.
        """
        with self._lock:
            starts = np.array(self._starts)
            late = np.array(self._late)
            work = np.array(self._work)
            fresh = np.array(self._fresh, dtype=bool)
            resyncs = self._resyncs
        if len(work) < len(starts):  # the current tick is still running
            starts, late, fresh = starts[: len(work)], late[: len(work)], fresh[: len(work)]
        if since is not None:
            keep = starts >= since
            starts, late, work, fresh = starts[keep], late[keep], work[keep], fresh[keep]
        dt_ms = self.dt * 1e3
        if len(starts) < 2:
            return LoopTiming(len(starts), 1 / self.dt, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, resyncs)
        iv = (np.diff(starts) * 1e3)[~fresh[1:]]
        if len(iv) == 0:
            iv = np.array([dt_ms])
        return LoopTiming(
            ticks=len(starts),
            target_hz=1.0 / self.dt,
            achieved_hz=float((len(starts) - 1) / (starts[-1] - starts[0])),
            interval_mean_ms=float(iv.mean()),
            interval_std_ms=float(iv.std()),
            interval_p99_ms=float(np.percentile(np.abs(iv - dt_ms), 99)),
            late_max_ms=float(late.max() * 1e3),
            work_mean_ms=float(work.mean() * 1e3) if len(work) else 0.0,
            work_max_ms=float(work.max() * 1e3) if len(work) else 0.0,
            overruns=int(np.sum(work > self.dt)),
            resyncs=resyncs,
        )
