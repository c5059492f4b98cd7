"""The wind (fpr_sim.plant.wind): the Dryden turbulence's statistics against the model's closed forms, the seed, and
the steady wind's force through the plant's drag against its closed form."""
import numpy as np
import pinocchio as pin
import pytest

from fpr_control.common.parameters import ParameterError, RobotParameters
from fpr_sim.plant.plant import Plant
from fpr_sim.plant.wind import Wind

RATE_HZ, STEPS = 100.0, 400_000          # 4000 s: about 10^4 correlation times of each component
MEAN = (6.0, 8.0, 0.0)                   # V = 10 m/s, u along (0.6, 0.8, 0)
SIGMA, LENGTH = (1.0, 0.5, 0.3), (2.0, 3.0, 1.0)   # T = L / V = 0.2, 0.3, 0.1 s
AXES = np.array([[0.6, 0.8, 0.0], [-0.8, 0.6, 0.0], [0.0, 0.0, 1.0]])   # rows u, v, w


def turbulent(seed=0):
    return Wind(RobotParameters(control_rate_hz=RATE_HZ, wind_velocity=MEAN, turbulence_intensity=SIGMA,
                                turbulence_length=LENGTH), seed)


def draw(wind, steps=STEPS):
    rows, k = [], 0
    while k < steps:
        block = wind.draws.rows(k, steps - k)
        rows.append(block)
        k += len(block)
    return np.concatenate(rows)


@pytest.fixture(scope="module")
def components():
    """The turbulence along u, v, w (steps, 3)."""
    return (draw(turbulent()) - np.array(MEAN)) @ AXES.T


def autocorrelation(signal, lags):
    signal = signal - signal.mean()
    return np.array([np.dot(signal[:len(signal) - lag], signal[lag:]) / (len(signal) - lag) for lag in lags]) \
        / signal.var()


def test_variances_are_the_intensities(components):
    np.testing.assert_allclose(components.std(axis=0), SIGMA, rtol=0.03)
    assert np.all(np.abs(components.mean(axis=0)) < 0.05 * np.array(SIGMA))


def test_correlations_are_the_dryden_forms(components):
    dt = 1.0 / RATE_HZ
    for axis, order in ((0, 1), (1, 2), (2, 2)):
        scale = LENGTH[axis] / np.linalg.norm(MEAN)
        lags = np.arange(0, int(round(6 * scale / dt)))
        tau = lags * dt
        expected = np.exp(-tau / scale) if order == 1 else (1.0 - tau / (2.0 * scale)) * np.exp(-tau / scale)
        np.testing.assert_allclose(autocorrelation(components[:, axis], lags), expected, atol=0.03)
        # The integral time scale: T for u, T / 2 for v and w.
        integral = autocorrelation(components[:, axis], np.arange(0, int(round(30 * scale / dt)))).sum() * dt \
            - dt / 2.0
        assert integral == pytest.approx(scale if order == 1 else scale / 2.0, rel=0.1)


def test_the_same_seed_gives_the_same_draw():
    first, again, other = draw(turbulent(3), 5000), draw(turbulent(3), 5000), draw(turbulent(4), 5000)
    np.testing.assert_array_equal(first, again)
    assert np.any(first != other)
    wind = turbulent(3)
    np.testing.assert_array_equal(wind.velocity(0), first[0])
    np.testing.assert_array_equal(wind.velocity(1), first[1])


def test_steady_wind_is_steady_and_turbulence_needs_it():
    wind = Wind(RobotParameters(wind_velocity=(2.0, 0.0, -0.5)), seed=0)
    np.testing.assert_array_equal(draw(wind, 3000), np.tile([2.0, 0.0, -0.5], (3000, 1)))
    assert not Wind(RobotParameters(), seed=0).active
    with pytest.raises(ParameterError, match="needs a steady wind"):
        Wind(RobotParameters(turbulence_intensity=(0.5, 0.5, 0.5)), seed=0)


def test_steady_wind_adds_the_closed_form_drag_force():
    """From rest, the whole robot's momentum changes by the drag of the relative air velocity -w: each drone gets
    R_i A R_i^T w in the world, whatever its attitude and joint offset."""
    drag = np.array([0.7, 1.3, 2.0])
    plant = Plant(RobotParameters(drag=tuple(drag), joint_offset=(0.01, -0.005, 0.02)))
    q = np.array([0.1, -0.2, 1.0, 0.1, -0.05, 0.2, -0.5, -0.6, -0.4, 0.3, -0.2, 0.5, -0.25, 0.1, -1.0, 0.15, 0.3, 2.0])
    state = plant.to_internal(q)
    thrust, torque, wind, h = np.full(3, 20.0), np.zeros((3, 3)), np.array([2.0, -1.0, 0.5]), 1e-5

    def momentum(x):
        pin.centerOfMass(plant.model, plant.data, x[:18], x[18:36])
        return pin.computeTotalMass(plant.model) * plant.data.vcom[0]

    rotations = plant.ground_truth(state).drone_rotations
    expected = sum(r @ np.diag(drag) @ r.T @ wind for r in rotations)
    still = plant.step(state, thrust, torque, dt=h)
    windy = plant.step(state, thrust, torque, dt=h, wind=wind)
    np.testing.assert_allclose((momentum(windy) - momentum(still)) / h, expected, rtol=1e-4)
    np.testing.assert_array_equal(plant.step(state, thrust, torque, dt=h, drag=False, wind=wind),
                                  plant.step(state, thrust, torque, dt=h, drag=False))
