"""From a desired world thrust to a drone attitude and thrust input (fpr_control.controllers.thrust_mapping): eqs.
(27)-(32), saturation."""
import numpy as np

from fpr_control.maths.rotations import bryant_rotation
from fpr_control.controllers.thrust_mapping import (
    attitude_for_thrusts,
    roll_pitch_of,
    thrust_direction_into,
    thrust_input_of,
)


def test_desired_attitude_and_thrust_input_realise_the_thrust_vector(rng):
    """Eq. (32): with the angles of (28)-(29) and u1 of (30), R [0, 0, u1] = t^d whatever the yaw."""
    for _ in range(20):
        desired = rng.normal(size=3) + [0, 0, 5.0]
        desired[2] = abs(desired[2])
        roll, pitch = roll_pitch_of(desired)
        eta = np.array([roll, pitch, rng.uniform(-3, 3)])
        u1 = thrust_input_of(desired, eta)
        np.testing.assert_allclose(u1, np.linalg.norm(desired), rtol=1e-12)  # eq. (31)
        np.testing.assert_allclose(bryant_rotation(eta) @ [0, 0, u1], desired, atol=1e-12)


def test_thrust_direction_is_the_third_column_of_r(rng):
    eta = rng.uniform(-1.5, 1.5, (15, 3))
    directions = np.empty((15, 3))
    for angles, direction in zip(eta, directions):
        thrust_direction_into(angles, direction)
    np.testing.assert_allclose(directions, bryant_rotation(eta)[..., :, 2], atol=1e-15)


def test_saturation_raises_low_vertical_thrust_and_caps_the_norm():
    thrusts = np.array([[1.0, 2.0, -3.0], [0.0, 0.0, 100.0], [1.0, 1.0, 10.0]])
    saturated, flags, angles = attitude_for_thrusts(thrusts, min_thrust_z=1.0, max_thrust=60.0, yaw=0.25)
    np.testing.assert_allclose(saturated[0], [1.0, 2.0, 1.0])
    np.testing.assert_allclose(saturated[1], [0.0, 0.0, 60.0])
    np.testing.assert_allclose(saturated[2], thrusts[2])
    assert flags.tolist() == [True, True, False]
    for thrust, eta in zip(saturated, angles):   # the angles are those of the saturated thrust, with the yaw given
        np.testing.assert_allclose(eta, [*roll_pitch_of(thrust), 0.25])
