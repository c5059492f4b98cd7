"""The prediction over a believed delay and rotor lag (fpr_control.controllers.delay_compensation), on closed forms."""
import math

import numpy as np

from fpr_control.controllers.delay_compensation import (delay_steps, delivered_history, lag_decay,
                                                         predict_over_delay_into, remember_delivered_into)

DT = 1e-3


def test_a_constant_acceleration_delayed_by_k_steps_is_predicted_back_exactly():
    steps = 12
    acceleration, start, speed = np.array([0.7, -2.0, 9.81]), np.array([0.1, 0.2, -0.3]), np.array([1.0, 0.0, -0.5])
    delivered = delivered_history(steps * DT, DT, 3)
    for _ in range(steps + 2):
        remember_delivered_into(delivered, acceleration, 0.0, True)
    measured_at = 40 * DT   # the state measured k steps before now, on x = x0 + v0 t + a t^2 / 2
    now = measured_at + steps * DT
    position, rate = np.empty(3), np.empty(3)
    measured = start + speed * measured_at + 0.5 * acceleration * measured_at ** 2
    predict_over_delay_into(delivered, np.zeros(3), DT, measured, speed + acceleration * measured_at, position, rate)
    np.testing.assert_allclose(position, start + speed * now + 0.5 * acceleration * now ** 2, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rate, speed + acceleration * now, rtol=0, atol=1e-14)


def test_a_lagged_step_command_is_predicted_exactly():
    """Rotors at c0 step to c1 behind a lag tau: y_j = c1 + (c0 - c1) a^j, and the double integrator's state
    after n steps of it has the geometric series' closed form."""
    tau, steps, c0, c1 = 0.04, 25, 2.0, -3.0
    a = math.exp(-DT / tau)
    assert lag_decay(tau, DT) == a and lag_decay(0.0, DT) == 0.0
    delivered = delivered_history(steps * DT, DT, 1)
    remember_delivered_into(delivered, np.array([c0]), a, False)   # the first command is delivered as it is
    for _ in range(steps - 1):
        remember_delivered_into(delivered, np.array([c1]), a, True)
    np.testing.assert_allclose(delivered[: steps, 0], [c1 + (c0 - c1) * a ** j for j in range(steps)][::-1],
                               rtol=1e-13)
    disturbance, x0, v0 = 0.5, 0.3, -0.2
    position, rate = np.empty(1), np.empty(1)
    predict_over_delay_into(delivered, np.array([disturbance]), DT, np.array([x0]), np.array([v0]), position, rate)
    n, delta, c = steps, c0 - c1, c1 + disturbance   # k = steps: the whole lagged response since the measurement
    speed_sum = n * c + delta * (1.0 - a ** n) / (1.0 - a)
    double_sum = c * n * (n - 1) / 2.0 + delta * (n * (1.0 - a) - (1.0 - a ** n)) / (1.0 - a) ** 2
    np.testing.assert_allclose(rate, v0 + DT * speed_sum, rtol=1e-12)
    np.testing.assert_allclose(position, x0 + n * v0 * DT + DT ** 2 * (double_sum + 0.5 * speed_sum), rtol=1e-12)


def test_no_belief_predicts_nothing():
    assert delay_steps(0.0, DT) == 0 and delay_steps(0.0104, DT) == 10
    delivered = delivered_history(0.0, DT, 2)
    remember_delivered_into(delivered, np.array([5.0, -1.0]), 0.0, True)
    position, rate = np.empty(2), np.empty(2)
    predict_over_delay_into(delivered, np.array([1.0, 1.0]), DT, np.array([1.0, 2.0]), np.array([3.0, 4.0]),
                            position, rate)
    assert position.tolist() == [1.0, 2.0] and rate.tolist() == [3.0, 4.0]
