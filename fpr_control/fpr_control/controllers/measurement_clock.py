"""The time that elapsed between the measurements a controller uses, from their stamps: what its filters integrate.

A controller on a loaded computer, or fed by a sensor at its own rate, does not see its
measurements exactly one control period apart: they come late, bunched, or with some skipped
(a free-running stack keeps only the newest). Its observers and filters integrate over the
interval between the stamps of the measurements they use (`disturbance_observer`,
`passive_controller.feedback_low_pass_into`), so their estimates are the same whatever the
spacing. Intervals within a nanosecond of the control period (a stamp is rounded to the
nanosecond: step / rate at a rate that does not divide 1e9) are the period itself, so a lockstep
run integrates exactly what the in-process loop does.

What is not a usable interval is said so, counted, and integrates nothing (elapsed 0: every
estimate held, the history restarted at this measurement):
- a stamp equal to or older than the last one used (a repeated or out-of-order measurement): it
  changes no estimate twice. Two older ones in a row (a source whose clock was set back, e.g. a
  restarted simulator) move the clock back to them;
- an interval longer than `max_gap_s` (a stall, or a stamp far in the future): too long to learn
  a disturbance from; the estimates hold and start again from this measurement.
"""
from __future__ import annotations

import enum

NANOSECONDS = 1_000_000_000
BACKWARD_CONFIRMATIONS = 2  # older stamps in a row that move the clock back to them


class Interval(enum.Enum):
    FIRST = "first"          # no measurement before: the filters start here
    NEXT = "next"            # a usable interval
    REPEATED = "repeated"    # the stamp does not advance (repeated, or older than the last one used)
    GAP = "gap"              # longer than max_gap_s


class MeasurementClock:
    """The interval to integrate over at each measurement, from its stamp (integer nanoseconds)."""

    def __init__(self, period_s: float, max_gap_s: float) -> None:
        """period_s: the control period; max_gap_s: the longest usable interval (at least 1.5 periods)."""
        if not (period_s > 0.0 and max_gap_s > 0.0):
            raise ValueError(f"period ({period_s} s) and max_gap ({max_gap_s} s) must be positive")
        self.period = float(period_s)
        self.max_gap = max(float(max_gap_s), 1.5 * self.period)
        self._period_ns = round(period_s * NANOSECONDS)
        self.last_ns: int | None = None
        self.repeated = 0   # measurements whose stamp did not advance
        self.gaps = 0       # intervals beyond max_gap_s
        self.last_interval = Interval.FIRST
        self._older_in_a_row = 0

    def elapsed(self, stamp_ns: int) -> float:
        """Seconds to integrate over since the last measurement used; 0.0 for a FIRST, REPEATED or GAP one
        (`last_interval` says which)."""
        stamp_ns = int(stamp_ns)
        if self.last_ns is None:
            return self._take(stamp_ns, Interval.FIRST)
        interval_ns = stamp_ns - self.last_ns
        if interval_ns <= 0:
            self._older_in_a_row = self._older_in_a_row + 1 if interval_ns < 0 else 0
            self.repeated += 1
            self.last_interval = Interval.REPEATED
            if self._older_in_a_row >= BACKWARD_CONFIRMATIONS:
                self.last_ns, self._older_in_a_row = stamp_ns, 0
            return 0.0
        if interval_ns > self.max_gap * NANOSECONDS:
            self.gaps += 1
            return self._take(stamp_ns, Interval.GAP)
        self._take(stamp_ns, Interval.NEXT)
        if abs(interval_ns - self._period_ns) <= 1:
            return self.period
        return interval_ns / NANOSECONDS

    def _take(self, stamp_ns: int, interval: Interval) -> float:
        self.last_ns, self.last_interval, self._older_in_a_row = stamp_ns, interval, 0
        return 0.0

    def reset(self) -> None:
        """Forget the last stamp (a new sequence): the next measurement is FIRST."""
        self.last_ns, self.last_interval, self._older_in_a_row = None, Interval.FIRST, 0


def stamp_nanoseconds(stamp) -> int:
    """A builtin_interfaces/Time (anything with sec and nanosec) as integer nanoseconds."""
    return int(stamp.sec) * NANOSECONDS + int(stamp.nanosec)
