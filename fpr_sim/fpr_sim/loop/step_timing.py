"""Free-running step timing: the step rate a wall-clock timer achieves and the deadlines it misses."""
from __future__ import annotations

import math
from collections import deque

# A tick later than this many periods after the previous one missed the deadlines in between.
LATE_PERIODS = 1.5


class FreeRunningClock:
    """Ticks of a timer meant to fire every `period_s`: achieved rate over a sliding window, deadlines missed.

    A gap of g periods (g >= LATE_PERIODS) between two ticks means round(g) - 1 steps came late:
    the plant then runs slower than real time, which the free-running mode must report rather
    than hide.
    """

    def __init__(self, period_s: float, window: int = 1000) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period {period_s} s must be positive")
        self.period = float(period_s)
        self.missed = 0
        self.ticks = 0
        self._times: deque[float] = deque(maxlen=max(2, int(window)))

    def tick(self, now_s: float) -> None:
        if self._times:
            periods = (now_s - self._times[-1]) / self.period
            if periods >= LATE_PERIODS:
                self.missed += int(round(periods)) - 1
        self._times.append(float(now_s))
        self.ticks += 1

    def rate_hz(self) -> float:
        """Ticks per second over the window (nan before two ticks)."""
        if len(self._times) < 2 or self._times[-1] <= self._times[0]:
            return math.nan
        return (len(self._times) - 1) / (self._times[-1] - self._times[0])
