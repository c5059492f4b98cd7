"""The one place where the suite's ENU/FLU frames meet PX4's NED/FRD frames on the MAVLink side.

Conventions (docs/conventions.md): world ENU z up, drone body FLU (x forward, y left, z up), drone
attitude as absolute Bryant angles eta = (phi, theta, psi) with R = Rx(phi) Ry(theta) Rz(psi)
mapping body vectors to the world. Quaternions are numpy arrays (w, x, y, z), Hamilton product,
and a quaternion q "of a body frame" rotates body vectors into the world: v_world = R(q) v_body.

PX4/MAVLink side, as relied on here:
- SET_ATTITUDE_TARGET.q and ATTITUDE_QUATERNION.q are (w, x, y, z), the rotation from
  MAV_FRAME_LOCAL_NED to MAV_FRAME_BODY_FRD (MAVLink common.xml, messages #82 and #31), i.e. in
  the sense above v_ned = R(q) v_frd (PX4 builds its Dcm from the same quaternion).
- LOCAL_POSITION_NED positions and velocities are NED; body rates are FRD.

The conversion, the composition MAVROS applies before sending SET_ATTITUDE_TARGET
(setpoint_raw: ftf::transform_orientation_enu_ned(ftf::transform_orientation_baselink_aircraft(q))):
    q_ned_frd = Q_NED_ENU * q_enu_flu * Q_FLU_FRD
with Q_NED_ENU = (0, sqrt(1/2), sqrt(1/2), 0) (a half turn about the bisector of x and y: swaps
x and y, flips z) and Q_FLU_FRD = (0, 1, 0, 0) (a half turn about x). World vectors map
ENU (x, y, z) -> NED (y, x, -z); body vectors FLU (x, y, z) -> FRD (x, -y, -z). Both vector maps
are their own inverse.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from fpr_control.maths.rotations import bryant_angles, bryant_rotation

_HALF_SQRT2 = np.sqrt(0.5)
Q_NED_ENU = np.array([0.0, _HALF_SQRT2, _HALF_SQRT2, 0.0])
Q_FLU_FRD = np.array([0.0, 1.0, 0.0, 0.0])


def _vector3(vector: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(vector, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {array.shape}")
    return array


def _quaternion(quaternion: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(quaternion, dtype=float)
    if array.shape != (4,):
        raise ValueError(f"{name} must be a quaternion (w, x, y, z) of shape (4,), got {array.shape}")
    norm = np.linalg.norm(array)
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"{name} must be a finite non-zero quaternion, got {array}")
    return array / norm


def canonical_quat(quaternion: np.ndarray) -> np.ndarray:
    """Unit quaternion with w >= 0: q and -q are the same rotation, this picks one of them."""
    unit = _quaternion(quaternion, "quaternion")
    return -unit if unit[0] < 0.0 else unit


def _pin_quaternion(quaternion: np.ndarray) -> pin.Quaternion:
    w, x, y, z = quaternion
    return pin.Quaternion(w, x, y, z)


def _wxyz(quaternion: pin.Quaternion) -> np.ndarray:
    x, y, z, w = quaternion.coeffs()
    return np.array([w, x, y, z])


def quat_multiply(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Hamilton product left * right of (w, x, y, z) quaternions: apply `right` first (Pinocchio/Eigen)."""
    return _wxyz(_pin_quaternion(np.asarray(left, dtype=float)) * _pin_quaternion(np.asarray(right, dtype=float)))


def quat_conjugate(quaternion: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion)."""
    w, x, y, z = np.asarray(quaternion, dtype=float)
    return np.array([w, -x, -y, -z])


def quat_to_rotation(quaternion: np.ndarray) -> np.ndarray:
    """Rotation matrix R(q) with v_world = R(q) v_body; q is normalised first."""
    return _pin_quaternion(_quaternion(quaternion, "quaternion")).toRotationMatrix()


def rotation_to_quat(rotation: np.ndarray) -> np.ndarray:
    """Canonical unit quaternion (w >= 0) of a rotation matrix (Eigen's conversion, accurate for half turns)."""
    matrix = np.asarray(rotation, dtype=float)
    if matrix.shape != (3, 3):
        raise ValueError(f"rotation must have shape (3, 3), got {matrix.shape}")
    return canonical_quat(_wxyz(pin.Quaternion(matrix)))


def quat_enu_flu_to_ned_frd(q_enu_flu: np.ndarray) -> np.ndarray:
    """Attitude of an FLU body in ENU -> the same attitude as an FRD body in NED (canonical)."""
    unit = _quaternion(q_enu_flu, "q_enu_flu")
    return canonical_quat(quat_multiply(quat_multiply(Q_NED_ENU, unit), Q_FLU_FRD))


def quat_ned_frd_to_enu_flu(q_ned_frd: np.ndarray) -> np.ndarray:
    """Inverse of `quat_enu_flu_to_ned_frd` (canonical)."""
    unit = _quaternion(q_ned_frd, "q_ned_frd")
    return canonical_quat(quat_multiply(quat_multiply(quat_conjugate(Q_NED_ENU), unit),
                                        quat_conjugate(Q_FLU_FRD)))


def enu_to_ned(vector_enu: np.ndarray) -> np.ndarray:
    """World vector ENU (x, y, z) -> NED (y, x, -z)."""
    east, north, up = _vector3(vector_enu, "vector_enu")
    return np.array([north, east, -up])


def ned_to_enu(vector_ned: np.ndarray) -> np.ndarray:
    """World vector NED (x, y, z) -> ENU (y, x, -z)."""
    north, east, down = _vector3(vector_ned, "vector_ned")
    return np.array([east, north, -down])


def flu_to_frd(vector_flu: np.ndarray) -> np.ndarray:
    """Body vector FLU (x, y, z) -> FRD (x, -y, -z); body rates (p, q, r) map the same way."""
    forward, left, up = _vector3(vector_flu, "vector_flu")
    return np.array([forward, -left, -up])


def frd_to_flu(vector_frd: np.ndarray) -> np.ndarray:
    """Body vector FRD (x, y, z) -> FLU (x, -y, -z)."""
    forward, right, down = _vector3(vector_frd, "vector_frd")
    return np.array([forward, -right, -down])


def bryant_to_quat_enu_flu(eta: np.ndarray) -> np.ndarray:
    """Absolute Bryant angles (phi, theta, psi) of a drone -> its canonical quaternion in ENU/FLU."""
    return rotation_to_quat(bryant_rotation(_vector3(eta, "eta")))


def bryant_to_quat_ned_frd(eta: np.ndarray) -> np.ndarray:
    """Absolute Bryant angles (ENU/FLU) -> the SET_ATTITUDE_TARGET quaternion (NED/FRD, canonical)."""
    return quat_enu_flu_to_ned_frd(bryant_to_quat_enu_flu(eta))


def quat_enu_flu_to_bryant(q_enu_flu: np.ndarray) -> np.ndarray:
    """ENU/FLU quaternion -> absolute Bryant angles (phi, theta, psi), theta in [-pi/2, pi/2]."""
    return bryant_angles(quat_to_rotation(q_enu_flu))


def heading_enu(rotation_enu_flu: np.ndarray) -> float:
    """Heading of the body x axis projected on the horizontal plane, from ENU x towards y [rad],
    of an attitude given as its rotation matrix. A level attitude with this heading is
    eta = (0, 0, heading): R = Rz(heading)."""
    return float(np.arctan2(rotation_enu_flu[1, 0], rotation_enu_flu[0, 0]))
