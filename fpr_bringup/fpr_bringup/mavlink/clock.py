"""The bridge's simulation clock (lockstep SITL): simulated seconds as the simulator publishes them, and a backstop.

With real vehicles the bridge times everything on `time.monotonic` (the core's default clock). In a
lockstep SITL stack the node gives the core a `SimulationClock` instead, set from the simulator's
clock topic (`use_sim_time`): the setpoint ticks, the command staleness, the link and heartbeat
timeouts, the arming freshness and the command transactions are then counted in simulated seconds,
so they hold at any real-time factor (PX4's heartbeat comes once per simulated second however slow
the simulation runs). The I/O loop sleeps on a socket that `set` wakes once the time it waits for
has come (`wake_at`, `fileno`, `drain`).

The backstop (`heartbeat_seen`): a PX4 in lockstep stops with the simulation (its clock is the
simulator's), so it sends nothing while the simulated time stands still, and waiting then is safe.
A vehicle whose heartbeat still arrives `backstop_s` of wall time after the simulated time last moved
runs on a clock of its own (a real vehicle or PX4 SIH under a bridge given use_sim_time by mistake,
a simulator that died beside a free-running PX4): the clock then runs on the wall clock from where
the simulated time stopped (`on_wall`), so stale commands hover and land that vehicle as they would
on real hardware. When the simulated time moves again the clock follows it, carrying the wall
seconds it ran meanwhile as an offset, so it never steps back.
"""
from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable

__all__ = ["SimulationClock"]


class SimulationClock:
    """Simulated seconds (`set` by the node or a test), plus the wall seconds run while on the backstop.
    Thread-safe: the node sets it, the I/O loop and the command path read it."""

    simulated = True

    def __init__(self, backstop_s: float, *, start_s: float = 0.0, wall: Callable[[], float] = time.monotonic) -> None:
        if not (math.isfinite(backstop_s) and backstop_s > 0.0):
            raise ValueError(f"backstop_s {backstop_s!r}: expected a positive number of wall seconds")
        self.backstop_s = float(backstop_s)
        self._wall = wall
        self._lock = threading.Lock()
        self._simulated = float(start_s)  # the newest simulated time set
        self._offset = 0.0  # wall seconds run on the backstop so far
        self._moved_at = wall()  # wall time the simulated time last moved (or the clock was made)
        self._wall_since: float | None = None  # on the backstop since this wall time
        self._due = math.inf  # wake_at's time, in this clock's seconds
        self.backward_sets = 0  # times set to an earlier time (ignored: the clock never steps back)
        self._reader, self._writer = socket.socketpair()
        self._reader.setblocking(False)
        self._writer.setblocking(False)

    def __call__(self) -> float:
        with self._lock:
            return self._now_locked()

    def _now_locked(self) -> float:
        running = 0.0 if self._wall_since is None else self._wall() - self._wall_since
        return self._simulated + self._offset + running

    @property
    def on_wall(self) -> bool:
        """Whether the backstop runs the clock on the wall clock (the simulated time stopped, a vehicle did not)."""
        return self._wall_since is not None

    @property
    def simulated_s(self) -> float:
        """The newest simulated time set (without the backstop's offset)."""
        return self._simulated

    def set(self, simulated_s: float) -> bool:
        """The simulator's time moved to `simulated_s`; an earlier or equal time changes nothing (counted if
        earlier). Returns whether the clock left the backstop."""
        simulated_s = float(simulated_s)
        with self._lock:
            if not simulated_s > self._simulated:  # NaN too
                self.backward_sets += simulated_s < self._simulated
                return False
            left = self._wall_since is not None
            if left:
                self._offset += self._wall() - self._wall_since
                self._wall_since = None
            self._simulated = simulated_s
            self._moved_at = self._wall()
            self._wake_if_due()
            return left

    def heartbeat_seen(self) -> bool:
        """A vehicle's heartbeat arrived now; returns whether this put the clock on the wall backstop."""
        with self._lock:
            if self._wall_since is not None or self._wall() - self._moved_at < self.backstop_s:
                return False
            self._wall_since = self._wall()
            return True

    def stopped_for_s(self) -> float:
        """Wall seconds since the simulated time last moved."""
        with self._lock:
            return self._wall() - self._moved_at

    # -- waking the I/O loop --
    def wake_at(self, due: float) -> None:
        """Make `fileno()` readable once the clock reaches `due` (at once if it has)."""
        with self._lock:
            self._due = due
            self._wake_if_due()

    def _wake_if_due(self) -> None:
        if self._now_locked() >= self._due:
            self._due = math.inf
            try:
                self._writer.send(b"\0")
            except BlockingIOError:  # already readable
                pass

    def fileno(self) -> int:
        return self._reader.fileno()

    def drain(self) -> None:
        try:
            while self._reader.recv(4096):
                pass
        except BlockingIOError:
            pass

    def close(self) -> None:
        self._reader.close()
        self._writer.close()
