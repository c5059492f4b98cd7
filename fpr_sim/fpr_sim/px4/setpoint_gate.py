"""The HIL physics' wait for the MAVLink bridge: integrate past a state only once its setpoints have reached every PX4.

In a lockstep SITL stack the plant already waits for PX4's motor outputs (hil_link.HilLockstep); this
is the other half of "the parties advance together". The bridge streams its setpoints on the
simulation's ticks (fpr_bringup.mavlink.setpoints, "Paced") and reports how far it has come
(fpr_msgs/SetpointProgress: every state stamped before `clear_until` has had its setpoint sent to
every vehicle that forwards commands). The plant says which state it has published (`published`);
before it integrates past state k it calls `wait(k)`, which returns at once when the last report
clears k's stamp, and otherwise blocks until one does, calling `resend` every `resend_after_s`
(the simulator publishes state k again: a command the bridge lost is sent again by the
controllers, which answer a repeated state with the same command).

What cannot hang the physics:
- no report yet: the plant does not wait (no bridge in the loop; a stack with one hears from it
  while the plant is still held before arming, so the flight is waited for from its first step);
- a report with `forwarding` false (no vehicle forwards: failsafe, emergency stop): nothing to wait for;
- a report with `clear_until` 0 (a vehicle forwards but has been sent nothing yet): it clears nothing;
- a lie, counted and ignored: a report of a step the plant has not published (from the future), a
  `clear_until` at or before that step's own stamp, or more than `max_lead_s` after it (PX4 needs
  setpoints at more than 2 Hz, so no honest tick is further ahead than 0.5 s);
- a bridge silent, or reporting but behind, for `timeout_s` of wall time: the wait ends with a
  diagnostic naming which (`last_problem`), the plant goes on, and it stops waiting (`bypassed`)
  until a report clears the newest state again; PX4 then meets what a vehicle meets when its
  companion computer stops (its own offboard-loss failsafe, COM_OF_LOSS_T), and the run is no
  longer repeatable.
Thread-safe: `report` comes from a ROS subscription's thread, `wait` from the plant's.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["SetpointGate", "GateStats", "MAX_LEAD_S"]

MAX_LEAD_S = 0.5  # PX4 takes offboard setpoints at more than 2 Hz: no honest tick is further ahead


@dataclass
class GateStats:
    """Counters for /diagnostics."""

    reports: int = 0
    lies: int = 0
    waits: int = 0  # waits that had to block
    resends: int = 0
    timeouts: int = 0
    worst_wait_s: float = 0.0


class SetpointGate:
    def __init__(self, timeout_s: float, resend_after_s: float, step_ns: Callable[[int], int], *,
                 max_lead_s: float = MAX_LEAD_S, wall: Callable[[], float] = time.monotonic) -> None:
        """`step_ns(step)`: the stamp of a step in integer nanoseconds, as the simulator stamps its states."""
        self.timeout_s = float(timeout_s)
        self.resend_after_s = float(resend_after_s)
        self._step_ns = step_ns
        self._max_lead_ns = round(max_lead_s * 1e9)
        self._wall = wall
        self._changed = threading.Condition()
        self._newest_step = 0  # the newest state the plant has published
        self._report: tuple[bool, int, int] | None = None  # (forwarding, step, clear_until_ns) of the last valid one
        self.bypassed = False
        self.last_problem = ""
        self.stats = GateStats()

    @property
    def engaged(self) -> bool:
        """Whether a bridge has reported (the plant waits for it from then on)."""
        return self._report is not None

    def report(self, forwarding: bool, step: int, clear_until_ns: int) -> bool:
        """A report from the bridge; False (counted, ignored) for a lie (module docstring)."""
        with self._changed:
            self.stats.reports += 1
            if forwarding and clear_until_ns != 0:  # 0: a forwarding vehicle has been sent nothing yet (clears nothing)
                stamp = self._step_ns(step)
                lie = ("a step not published yet" if step > self._newest_step else
                       "clear_until at or before its step" if clear_until_ns <= stamp else
                       f"clear_until more than {self._max_lead_ns * 1e-9:g} s after its step"
                       if clear_until_ns - stamp > self._max_lead_ns else "")
                if lie:
                    self.stats.lies += 1
                    self.last_problem = (f"the bridge lied: step {step}, clear_until {clear_until_ns * 1e-9:.6f} s "
                                         f"({lie}; the plant has published step {self._newest_step}); ignored")
                    return False
            self._report = (bool(forwarding), int(step), int(clear_until_ns))
            if self.bypassed and self._clears(self._newest_step):
                self.bypassed = False  # caught up: wait for it again
            self._changed.notify_all()
            return True

    def _clears(self, step: int) -> bool:
        report = self._report
        return report is None or not report[0] or report[2] > self._step_ns(step)

    def published(self, step: int) -> None:
        """The plant published the state of `step` (a report of a later one is a lie)."""
        with self._changed:
            self._newest_step = int(step)

    def wait(self, step: int, resend: Callable[[], None]) -> str:
        """Return once the setpoints of state `step` have reached every PX4, or when the wait ends (module
        docstring); returns '' or the problem that ended it."""
        with self._changed:
            if self.bypassed or self._clears(step):
                return ""
            return self._block(step, resend)

    def _block(self, step: int, resend: Callable[[], None]) -> str:
        self.stats.waits += 1
        start = self._wall()
        reports_before = self.stats.reports
        next_resend = start + self.resend_after_s
        while not self._clears(step):
            now = self._wall()
            if now - start >= self.timeout_s:
                self.stats.timeouts += 1
                self.bypassed = True
                heard = self.stats.reports - reports_before
                assert self._report is not None  # engaged, else _clears
                self.last_problem = (
                    f"no setpoint progress from the MAVLink bridge for step {step} "
                    f"({self._step_ns(step) * 1e-9:.3f} s) within {self.timeout_s:g} s: "
                    + (f"it reported {heard} times, last clear_until {self._report[2] * 1e-9:.3f} s (behind)"
                       if heard else "it is silent")
                    + "; the plant goes on without waiting for it until it catches up (the run is no longer "
                      "repeatable)")
                return self.last_problem
            if now >= next_resend:
                self.stats.resends += 1
                next_resend = now + self.resend_after_s
                self._changed.release()  # the resend publishes: never hold the lock across it
                try:
                    resend()
                finally:
                    self._changed.acquire()
                continue
            self._changed.wait(min(next_resend, start + self.timeout_s) - now)
        self.stats.worst_wait_s = max(self.stats.worst_wait_s, self._wall() - start)
        return ""
