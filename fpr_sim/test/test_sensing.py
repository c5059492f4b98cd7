"""The sensing (fpr_sim.plant.sensing): delay lines, zero-order holds at a frame rate, drops and outliers, seeded."""
import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_sim.plant.sensing import Sensing

STEPS = 2000


def truth(k):
    """A state whose every entry names its step and coordinate: q[j] = k + j / 100, rates the negatives."""
    q = k + np.arange(18) / 100.0
    return q, -q


def run(sensing, steps=STEPS):
    out = []
    for k in range(steps):
        measured = sensing.measure(k, *truth(k))
        out.append((measured, sensing.latest))
    return out


def step_of(value, coordinate):
    return int(round(value - coordinate / 100.0))


def test_defaults_pass_the_measurement_unchanged():
    sensing = Sensing(RobotParameters(), seed=0)
    assert not sensing.active
    for k, (measured, _) in enumerate(run(sensing, 50)):
        np.testing.assert_array_equal(measured[0], truth(k)[0])
        np.testing.assert_array_equal(measured[1], truth(k)[1])


def test_delay_line_returns_the_sample_of_k_steps_before():
    sensing = Sensing(RobotParameters(sensing_latency=0.010, sensing_drone_latency=0.003), seed=0)
    for k, (_, (q, q_dot)) in enumerate(run(sensing, 100)):
        np.testing.assert_array_equal(q[:9], truth(max(k - 10, 0))[0][:9])
        np.testing.assert_array_equal(q_dot[:9], truth(max(k - 10, 0))[1][:9])
        np.testing.assert_array_equal(q[9:], truth(max(k - 3, 0))[0][9:])


def test_zero_order_hold_repeats_between_frames_and_updates_at_the_frame_rate():
    rate = 120.0
    sensing = Sensing(RobotParameters(sensing_rate=rate), seed=0)
    held = [step_of(q[0], 0) for _, (q, _) in run(sensing)]
    frames = sorted(set(held))
    # A frame at the first step at or after each instant n / rate, held until the next one.
    expected = sorted({int(np.ceil(n * 1000.0 / rate - 1e-9)) for n in range(int(STEPS * rate / 1000.0) + 1)
                       if n * 1000.0 / rate < STEPS})
    assert frames == expected
    for k, source in enumerate(held):
        assert source == max(f for f in expected if f <= k)
    assert sensing.counts()["platform and legs"]["frames"] == len(expected)
    assert sensing.counts()["drones"]["frames"] == STEPS   # at the control rate: a frame at every step


def test_hold_then_delay():
    sensing = Sensing(RobotParameters(sensing_rate=100.0, sensing_latency=0.004), seed=0)
    for k, (_, (q, _)) in enumerate(run(sensing, 200)):
        assert step_of(q[0], 0) == 10 * (max(k - 4, 0) // 10)


def test_no_new_frame_is_none():
    sensing = Sensing(RobotParameters(sensing_rate=250.0, sensing_drone_rate=500.0), seed=0)
    fresh = [measured is not None for measured, _ in run(sensing, 40)]
    assert fresh == [k % 2 == 0 for k in range(40)]


def test_drops_hold_the_last_frame_and_are_counted():
    sensing = Sensing(RobotParameters(sensing_drop_probability=0.3), seed=4)
    outputs = run(sensing)
    counts = sensing.counts()
    for name, first in (("platform and legs", 0), ("drones", 9)):
        sources = [step_of(latest[0][first], first) for _, latest in outputs]
        dropped = sum(1 for k in range(1, STEPS) if sources[k] != k)
        for k in range(1, STEPS):   # a dropped step holds the frame before it
            assert sources[k] in (k, sources[k - 1])
        assert counts[name]["dropped"] == dropped
        assert counts[name]["frames"] + dropped == STEPS
        assert abs(dropped / STEPS - 0.3) < 0.05
    assert counts["platform and legs"]["outliers"] == 0


def test_outliers_have_their_size_and_probability():
    size = 0.05
    sensing = Sensing(RobotParameters(sensing_outlier_probability=0.1, sensing_outlier_size=size), seed=2)
    offsets = np.array([latest[0] - truth(k)[0] for k, (_, latest) in enumerate(run(sensing))])
    rates = np.array([latest[1] - truth(k)[1] for k, (_, latest) in enumerate(run(Sensing(
        RobotParameters(sensing_outlier_probability=0.1, sensing_outlier_size=size), seed=2)))])
    spiked = np.abs(offsets[:, 0]) > size / 2
    np.testing.assert_allclose(np.abs(offsets[spiked, :9]), size, rtol=1e-9)
    assert np.all(np.abs(offsets[~spiked, :9]) < 1e-12)
    assert np.all(rates == 0.0)
    assert sensing.counts()["platform and legs"]["outliers"] == spiked.sum()
    assert abs(spiked.mean() - 0.1) < 0.03


def test_the_same_seed_gives_the_same_run_and_another_another():
    params = RobotParameters(sensing_drop_probability=0.2, sensing_outlier_probability=0.1, sensing_outlier_size=0.1)
    first, again, other = (np.array([latest[0] for _, latest in run(Sensing(params, seed))]) for seed in (7, 7, 8))
    np.testing.assert_array_equal(first, again)
    assert np.any(first != other)


def test_steps_go_one_at_a_time():
    sensing = Sensing(RobotParameters(sensing_rate=100.0), seed=0)
    sensing.measure(0, *truth(0))
    with pytest.raises(ValueError, match="one step at a time"):
        sensing.measure(2, *truth(2))
