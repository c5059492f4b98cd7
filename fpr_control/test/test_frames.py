"""ENU/FLU <-> NED/FRD conversions of fpr_control.interface.frames against known vectors, quaternions and matrices."""
import math

import numpy as np
import pytest

from fpr_control.interface import frames

SQRT_HALF = math.sqrt(0.5)
# Built here from the axis definitions, independently of frames: columns are the images of x, y, z.
NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # N = y_enu, E = x_enu, D = -z_enu
FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])


def rx(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def bryant(eta):
    return rx(eta[0]) @ ry(eta[1]) @ rz(eta[2])


def same_rotation(q_a, q_b, atol=1e-12):
    q_a, q_b = np.asarray(q_a), np.asarray(q_b)
    return np.allclose(q_a, q_b, atol=atol) or np.allclose(q_a, -q_b, atol=atol)


@pytest.fixture
def rng():
    return np.random.default_rng(20240601)


def random_eta(rng):
    return np.array([rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-math.pi, math.pi)])


def test_constant_quaternions_are_the_documented_half_turns():
    assert np.allclose(frames.quat_to_rotation(frames.Q_NED_ENU), NED_FROM_ENU)
    assert np.allclose(frames.quat_to_rotation(frames.Q_FLU_FRD), FRD_FROM_FLU)


@pytest.mark.parametrize(("psi_enu", "q_ned_frd"), [
    (0.0, (SQRT_HALF, 0.0, 0.0, SQRT_HALF)),  # facing east: NED yaw +90 deg
    (math.pi / 2, (1.0, 0.0, 0.0, 0.0)),  # facing north: NED yaw 0
    (math.pi, (SQRT_HALF, 0.0, 0.0, -SQRT_HALF)),  # facing west: NED yaw -90 deg
    (-math.pi / 2, (0.0, 0.0, 0.0, 1.0)),  # facing south: NED yaw 180 deg
])
def test_level_headings_map_to_known_ned_quaternions(psi_enu, q_ned_frd):
    assert same_rotation(frames.bryant_to_quat_ned_frd([0.0, 0.0, psi_enu]), q_ned_frd)


def test_setpoint_quaternion_matches_the_frame_change_of_the_rotation_matrix(rng):
    for _ in range(200):
        eta = random_eta(rng)
        expected = NED_FROM_ENU @ bryant(eta) @ FRD_FROM_FLU.T
        assert np.allclose(frames.quat_to_rotation(frames.bryant_to_quat_ned_frd(eta)), expected, atol=1e-12)


def test_nose_up_pitch_is_nose_up_in_both_frames():
    # Rotating FLU about y (left) by -0.3 rad lifts the nose; in NED/FRD the nose must point up (z < 0).
    q_ned_frd = frames.bryant_to_quat_ned_frd([0.0, -0.3, 0.0])
    nose_ned = frames.quat_to_rotation(q_ned_frd) @ np.array([1.0, 0.0, 0.0])
    assert nose_ned[2] == pytest.approx(-math.sin(0.3))
    assert nose_ned[1] == pytest.approx(math.cos(0.3))  # heading east
    nose_enu = bryant([0.0, -0.3, 0.0]) @ np.array([1.0, 0.0, 0.0])
    assert np.allclose(frames.enu_to_ned(nose_enu), nose_ned)


def test_body_vectors_agree_in_the_world_after_conversion(rng):
    for _ in range(50):
        eta = random_eta(rng)
        omega_flu = rng.normal(size=3)
        world_enu = bryant(eta) @ omega_flu
        world_ned = frames.quat_to_rotation(frames.bryant_to_quat_ned_frd(eta)) @ frames.flu_to_frd(omega_flu)
        assert np.allclose(frames.enu_to_ned(world_enu), world_ned)


def test_vector_maps():
    assert np.allclose(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert np.allclose(frames.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    assert np.allclose(frames.flu_to_frd([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])
    assert np.allclose(frames.frd_to_flu([0.1, -0.2, -0.3]), [0.1, 0.2, 0.3])


def test_round_trips(rng):
    for _ in range(200):
        eta = random_eta(rng)
        q_enu_flu = frames.bryant_to_quat_enu_flu(eta)
        back = frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q_enu_flu))
        assert same_rotation(back, q_enu_flu)
        assert np.allclose(frames.quat_enu_flu_to_bryant(q_enu_flu), eta, atol=1e-9)
        vector = rng.normal(size=3)
        assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(vector)), vector)
        assert np.allclose(frames.frd_to_flu(frames.flu_to_frd(vector)), vector)


def test_quaternions_are_canonical_and_unit(rng):
    for _ in range(100):
        q = frames.bryant_to_quat_ned_frd(random_eta(rng))
        assert q[0] >= 0.0
        assert np.linalg.norm(q) == pytest.approx(1.0)


@pytest.mark.parametrize("axis", [np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]),
                                  np.array([1.0, 1.0, 0]) / math.sqrt(2), np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)])
def test_rotation_to_quat_is_exact_near_half_turns(axis):
    for angle in (math.pi, math.pi - 1e-7, 1e-9):
        q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
        assert same_rotation(frames.rotation_to_quat(frames.quat_to_rotation(q)), q, atol=1e-9)


def test_quat_multiply_composes_rotations(rng):
    a = frames.bryant_to_quat_enu_flu(random_eta(rng))
    b = frames.bryant_to_quat_enu_flu(random_eta(rng))
    assert np.allclose(frames.quat_to_rotation(frames.quat_multiply(a, b)),
                       frames.quat_to_rotation(a) @ frames.quat_to_rotation(b))


def test_heading_of_level_and_tilted_attitudes():
    assert frames.heading_enu(bryant([0.0, 0.0, 0.7])) == pytest.approx(0.7)
    # tilted: heading is that of the body x axis projected on the ground
    eta = [0.4, -0.3, 1.1]
    nose = bryant(eta)[:, 0]
    assert frames.heading_enu(bryant(eta)) == pytest.approx(math.atan2(nose[1], nose[0]))


@pytest.mark.parametrize("call", [
    lambda: frames.enu_to_ned([1.0, 2.0]),
    lambda: frames.flu_to_frd(np.zeros((3, 1))),
    lambda: frames.bryant_to_quat_ned_frd([0.0, 0.0]),
    lambda: frames.quat_enu_flu_to_ned_frd([1.0, 0.0, 0.0]),
    lambda: frames.quat_ned_frd_to_enu_flu([0.0, 0.0, 0.0, 0.0]),
    lambda: frames.quat_to_rotation([math.nan, 0.0, 0.0, 0.0]),
    lambda: frames.rotation_to_quat(np.eye(2)),
])
def test_malformed_input_is_a_clear_error(call):
    with pytest.raises(ValueError):
        call()
