"""Tests of the measurement-noise model: seeded, bounded, zero-mean, uniform, non-destructive."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_sim.plant.noise import MeasurementNoise

N = 20_000


def draws(noise, n=N):
    q = np.zeros(18)
    samples = [noise.apply(q, q) for _ in range(n)]
    return np.array([s[0] for s in samples]), np.array([s[1] for s in samples])


def test_same_seed_same_sequence_other_seed_other_sequence():
    a, b, c = MeasurementNoise(seed=42), MeasurementNoise(seed=42), MeasurementNoise(seed=43)
    q, qdot = np.arange(18.0), -np.arange(18.0)
    for _ in range(5):
        qa, qda = a.apply(q, qdot)
        qb, qdb = b.apply(q, qdot)
        qc, _ = c.apply(q, qdot)
        np.testing.assert_array_equal(qa, qb)
        np.testing.assert_array_equal(qda, qdb)
        assert not np.array_equal(qa, qc)
    a.reset(42)
    np.testing.assert_array_equal(a.apply(q, qdot)[0], MeasurementNoise(seed=42).apply(q, qdot)[0])


def test_bounds_mean_and_spread_are_those_of_a_uniform_law():
    noise = MeasurementNoise(seed=1, amplitude=1e-2, rate_amplitude=0.05)
    nq, nqd = draws(noise)
    for values, a in ((nq, 1e-2), (nqd, 0.05)):
        assert np.all(np.abs(values) <= a)
        # It fills the interval (a narrower law, or a Gaussian clipped at a, would fail one of these).
        assert values.max() > 0.999 * a and values.min() < -0.999 * a
        sigma = a / math.sqrt(3.0)
        assert np.all(np.abs(values.mean(axis=0)) < 5 * sigma / math.sqrt(N))
        np.testing.assert_allclose(values.std(axis=0), sigma, rtol=0.03)
        # Uniform: each quarter of [-a, a] holds a quarter of the samples.
        counts = np.histogram(values[:, 0], bins=4, range=(-a, a))[0]
        np.testing.assert_allclose(counts / N, 0.25, atol=0.02)
    assert noise.standard_deviation[0] == pytest.approx(np.full(18, 1e-2 / math.sqrt(3.0)))


def test_white_independent_across_coordinates_and_time():
    nq, nqd = draws(MeasurementNoise(seed=2), n=5000)
    both = np.hstack([nq, nqd])
    correlation = np.corrcoef(both, rowvar=False)
    assert np.abs(correlation - np.eye(36)).max() < 0.07
    lag = np.corrcoef(nq[:-1, 0], nq[1:, 0])[0, 1]
    assert abs(lag) < 0.07


def test_inputs_are_not_modified_and_outputs_are_fresh():
    noise = MeasurementNoise(seed=3)
    q = np.linspace(-1.0, 1.0, 18)
    qdot = np.linspace(2.0, 3.0, 18)
    q_before, qdot_before = q.copy(), qdot.copy()
    noisy_q, noisy_qdot = noise.apply(q, qdot)
    np.testing.assert_array_equal(q, q_before)
    np.testing.assert_array_equal(qdot, qdot_before)
    assert not np.shares_memory(noisy_q, q) and not np.shares_memory(noisy_qdot, qdot)
    assert np.all(noisy_q != q) and np.all(np.abs(noisy_q - q) <= 1e-2)
    noisy_q[:] = 0.0                       # a consumer modifying its copy cannot reach the truth
    np.testing.assert_array_equal(q, q_before)


def test_amplitudes_come_from_the_parameters_and_zero_means_exact():
    params = RobotParameters(noise_amplitude=0.02, rate_noise_amplitude=0.0)
    noise = MeasurementNoise(params, 4)
    np.testing.assert_array_equal(noise.amplitude, np.full(18, 0.02))
    default = MeasurementNoise()
    np.testing.assert_array_equal(default.amplitude, np.full(18, RobotParameters().noise_amplitude))
    np.testing.assert_array_equal(default.rate_amplitude, np.full(18, RobotParameters().rate_noise_amplitude))
    q = np.ones(18)
    noisy_q, noisy_qdot = noise.apply(q, q)
    np.testing.assert_array_equal(noisy_qdot, q)
    assert np.abs(noisy_q - q).max() <= 0.02 and np.abs(noisy_q - q).max() > 0.0


def test_per_coordinate_amplitudes():
    amplitude = np.zeros(18)
    amplitude[:3] = 0.1
    nq, _ = draws(MeasurementNoise(amplitude=amplitude, seed=5), n=2000)
    assert np.all(nq[:, 3:] == 0.0)
    assert np.abs(nq[:, :3]).max() > 0.09


@pytest.mark.parametrize("kwargs", [dict(amplitude=-1e-3), dict(rate_amplitude=float("nan")),
                                    dict(amplitude=np.ones(5))])
def test_bad_amplitudes_are_refused(kwargs):
    with pytest.raises(ValueError):
        MeasurementNoise(**kwargs)
    with pytest.raises(TypeError):
        MeasurementNoise(0.01)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError):
        MeasurementNoise(seed=0).apply(np.zeros(17), np.zeros(18))
