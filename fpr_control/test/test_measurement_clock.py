"""The measurement clock: intervals from stamps, the control period where a stamp's rounding hides it, and what it
refuses to integrate (repeated, older, far-future stamps)."""
import pytest

from fpr_control.controllers.measurement_clock import NANOSECONDS, Interval, MeasurementClock


def stamps_of_steps(steps, rate_hz):
    """The simulator's stamps: step / rate rounded to the nanosecond (simulator_node.set_stamp)."""
    return [round(step * NANOSECONDS / rate_hz) for step in steps]


@pytest.mark.parametrize("rate_hz", [1000.0, 300.0, 977.0])
def test_stamps_one_period_apart_give_the_period_itself(rate_hz):
    """In lockstep the stamps are one period apart up to their rounding: the interval is then 1 / rate exactly,
    bit for bit what the in-process loop integrates."""
    clock = MeasurementClock(1.0 / rate_hz, 0.05)
    intervals = [clock.elapsed(stamp) for stamp in stamps_of_steps(range(2000), rate_hz)]
    assert intervals[0] == 0.0 and clock.last_interval is Interval.NEXT
    assert all(dt == 1.0 / rate_hz for dt in intervals[1:])
    assert clock.repeated == clock.gaps == 0


def test_skipped_and_uneven_stamps_give_the_time_that_elapsed():
    clock = MeasurementClock(1e-3, 0.05)
    clock.elapsed(10_000_000)
    assert clock.elapsed(13_000_000) == pytest.approx(3e-3, abs=1e-15)   # two states skipped
    assert clock.elapsed(13_400_000) == pytest.approx(4e-4, abs=1e-15)   # a measurement of its own rate
    assert clock.last_interval is Interval.NEXT


def test_a_repeated_or_older_stamp_integrates_nothing_and_is_counted():
    clock = MeasurementClock(1e-3, 0.05)
    clock.elapsed(5_000_000)
    assert clock.elapsed(5_000_000) == 0.0 and clock.last_interval is Interval.REPEATED
    assert clock.elapsed(4_000_000) == 0.0 and clock.repeated == 2
    assert clock.elapsed(6_000_000) == 1e-3   # measured from the last stamp used, 5 ms


def test_a_source_whose_clock_went_back_is_followed_after_two_older_stamps():
    """One lying older stamp cannot move the clock; two in a row (a restarted source) do."""
    clock = MeasurementClock(1e-3, 0.05)
    clock.elapsed(900_000_000)
    assert clock.elapsed(1_000_000) == 0.0 and clock.elapsed(2_000_000) == 0.0
    assert clock.elapsed(3_000_000) == 1e-3 and clock.last_interval is Interval.NEXT


def test_a_gap_beyond_the_limit_is_not_learnt_from_and_the_clock_goes_on_from_it():
    clock = MeasurementClock(1e-3, 0.05)
    clock.elapsed(0)
    assert clock.elapsed(50_000_000) == pytest.approx(0.05)   # at the limit: used
    assert clock.elapsed(50_000_000 + 50_000_001) == 0.0 and clock.last_interval is Interval.GAP
    assert clock.gaps == 1
    assert clock.elapsed(100_000_001 + 1_000_000) == 1e-3


def test_reset_makes_the_next_measurement_the_first_and_the_limit_spans_at_least_a_period():
    clock = MeasurementClock(1e-3, 0.05)
    clock.elapsed(7_000_000)
    clock.reset()
    assert clock.elapsed(1_000) == 0.0 and clock.last_interval is Interval.FIRST
    slow = MeasurementClock(0.1, 0.05)   # a 10 Hz loop with the default limit: a period is never a gap
    slow.elapsed(0)
    assert slow.elapsed(100_000_000) == 0.1
    with pytest.raises(ValueError):
        MeasurementClock(0.0, 0.05)
