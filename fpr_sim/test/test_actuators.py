"""The rotors (fpr_sim.plant.actuators) against the closed forms of a first-order lag, a gain and a limit."""
import math

import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_sim.plant.actuators import Actuators

DT = 1e-3


def commands(thrust, torque=0.0):
    return np.full(3, float(thrust)), np.full((3, 3), float(torque))


def test_defaults_deliver_the_command_exactly():
    rotors = Actuators(RobotParameters())
    assert not rotors.active
    thrust, torque = np.array([20.0, 21.5, 19.0]), np.arange(9.0).reshape(3, 3) / 7.0
    applied = rotors.apply(0, (thrust, torque))
    np.testing.assert_array_equal(applied[0], thrust)
    np.testing.assert_array_equal(applied[1], torque)


def test_lag_step_response_is_the_exponential_at_every_step():
    taus = (0.04, 0.01, 0.1)
    rotors = Actuators(RobotParameters(actuator_time_constant=taus))
    rotors.apply(0, commands(10.0, 0.1))   # at rest at the first command
    for k in range(1, 300):
        thrust, torque = rotors.apply(k, commands(20.0, -0.2))
        # After a step of the command at step 1, the output at the end of step k is the exponential at k steps.
        decay = np.exp(-k * DT / np.array(taus))
        np.testing.assert_allclose(thrust, 20.0 - 10.0 * decay, rtol=1e-12)
        np.testing.assert_allclose(torque, (-0.2 + 0.3 * decay)[:, None] * np.ones(3), rtol=1e-11)


def test_gains_scale_exactly_and_the_limit_clips():
    rotors = Actuators(RobotParameters(actuator_thrust_gain=(0.9, 1.0, 1.25), actuator_torque_gain=(1.1, 0.5, 1.0),
                                       actuator_max_thrust=(30.0, 0.0, 20.0)))
    thrust, torque = rotors.apply(0, (np.array([20.0, 40.0, 20.0]), np.ones((3, 3))))
    np.testing.assert_array_equal(thrust, [0.9 * 20.0, 40.0, 20.0])   # 1.25 * 20 = 25 clipped to 20
    np.testing.assert_array_equal(torque, np.array([1.1, 0.5, 1.0])[:, None] * np.ones(3))
    thrust, _ = rotors.apply(1, (np.array([40.0, 80.0, 10.0]), np.ones((3, 3))))
    np.testing.assert_array_equal(thrust, [30.0, 80.0, 12.5])


def test_a_clipped_lag_does_not_wind_up():
    rotors = Actuators(RobotParameters(actuator_time_constant=(0.02,) * 3, actuator_max_thrust=(25.0,) * 3))
    rotors.apply(0, commands(20.0))
    for k in range(1, 500):
        rotors.apply(k, commands(60.0))
    thrust, _ = rotors.apply(500, commands(10.0))
    a = math.exp(-DT / 0.02)
    np.testing.assert_allclose(thrust, a * 25.0 + (1.0 - a) * 10.0, rtol=1e-12)


def test_steps_go_one_at_a_time():
    rotors = Actuators(RobotParameters(actuator_time_constant=(0.02,) * 3))
    rotors.apply(5, commands(20.0))
    with pytest.raises(ValueError, match="one step at a time"):
        rotors.apply(7, commands(20.0))
