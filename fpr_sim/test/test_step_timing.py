"""FreeRunningClock: achieved rate and missed deadlines from tick times with known gaps."""
import math

import pytest

from fpr_sim.loop.step_timing import FreeRunningClock


def test_on_time_ticks_give_the_nominal_rate_and_no_misses():
    clock = FreeRunningClock(0.001)
    for k in range(500):
        clock.tick(10.0 + k * 0.001)
    assert clock.rate_hz() == pytest.approx(1000.0)
    assert clock.missed == 0 and clock.ticks == 500


def test_a_gap_of_n_periods_misses_n_minus_one_deadlines():
    clock = FreeRunningClock(0.001)
    times = [0.0, 0.001, 0.002, 0.007, 0.008, 0.0112]  # gaps of 5 periods (4 missed) and 3.2 periods (2 missed)
    for t in times:
        clock.tick(t)
    assert clock.missed == 4 + 2
    assert clock.rate_hz() == pytest.approx(5 / 0.0112)


def test_jitter_below_one_and_a_half_periods_is_not_a_miss():
    clock = FreeRunningClock(0.01)
    for t in (0.0, 0.014, 0.02, 0.0349):
        clock.tick(t)
    assert clock.missed == 0


def test_the_rate_follows_a_sliding_window():
    clock = FreeRunningClock(0.001, window=10)
    for k in range(100):
        clock.tick(k * 0.002)  # half rate: every tick misses one deadline
    assert clock.rate_hz() == pytest.approx(500.0)
    assert clock.missed == 99


def test_no_rate_before_two_ticks_and_a_bad_period_is_refused():
    clock = FreeRunningClock(0.001)
    assert math.isnan(clock.rate_hz())
    clock.tick(1.0)
    assert math.isnan(clock.rate_hz())
    with pytest.raises(ValueError, match="positive"):
        FreeRunningClock(0.0)
