"""Estimate the robot's 18 generalised coordinates and their rates from measured poses (pure, ROS-free).

On hardware nothing measures q directly. What is measured: the platform's pose (motion capture, or an
odometry source that also gives its twist) and each drone's position, velocity, attitude and body rates
(from PX4 through the MAVLink bridge, or motion capture). Conventions are docs/conventions.md's: world ENU z up,
R = Rx(phi) Ry(theta) Rz(psi) maps local vectors to the world, omega = T(eta) eta_dot in the body frame
(eq. 20), leg tip O_i = R_i + l_leg (cos q_i u_i - sin q_i z_p) in F_p.

Coordinates:
- platform: [x, y, z] = p, the platform centroid; [phi_p, theta_p, psi_p] = bryant_angles(R_p);
- leg i: the leg tip (spherical-joint centre) relative to its revolute joint, in F_p,
      d_i = R_p^T (O_i - p) - R_i,      with R_i = l_r u_i the attachment point,
  is l_leg (cos q_i u_i - sin q_i z_p) for a rigid leg, hence
      q_i = atan2(-d_i . z_p, d_i . u_i).
  Two residuals check that the measurements agree with that rigid geometry: the leg-length residual
  |d_i| - l_leg, and the out-of-plane residual d_i . r_i (the leg turns about r_i, so d_i has no r_i
  part). Either beyond the tolerance means a wrong rigid body in the motion capture, a wrong vehicle,
  a bent leg or a stale sample: the estimate is flagged inconsistent (callers decide whether to use it).
  O_i is the drone's centre of mass minus R_drone @ joint_offset_model: the estimator's own belief of the
  offset (`control.joint_offset_model`, zero in the paper's robot), never the world's `drone.joint_offset`,
  which only the plant reads.
- drone i: eta_i = bryant_angles(R_drone_i) (absolute angles, w.r.t. the world).
Rates:
- platform: the twist when the source gives one (odometry: linear and angular velocity; the angular
  velocity is taken in F_p), else finite differences of successive poses (`PoseDifferentiator`:
  the rotation increment's axis-angle over the time step, i.e. the mean body rate over the step);
  eta_p_dot = T(eta_p)^-1 omega_p.
- legs: the tip velocities obey v = J(q_p) q_p_dot (eq. 10, fpr_control.maths.reduced_model). With the
  platform part of q_p_dot known, the leg part solves, in the least-squares sense over the 9 tip
  velocities, J[:, 6:9] q_leg_dot = v - J[:, :6] q_plat_dot. J[:, 6:9] is block diagonal (leg i moves
  only tip i) with columns of length l_leg, so this is q_i_dot = j_i . b_i / l_leg^2 per leg; what the
  leg cannot produce (|b_i - j_i q_i_dot|, the velocity residual) is reported as a further check.
- drone i: eta_i_dot = T(eta_i)^-1 omega_i, omega_i the body rates (FLU).
T(eta) is singular at theta = +-pi/2 (gimbal lock of the Bryant angles): such a sample is refused.
Angles are unwrapped against the previous estimate (phi and psi by whole turns), so a yaw that crosses
+-pi stays continuous, as the simulator's coordinates do.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from fpr_control.maths.kinematics import leg_directions
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import angular_velocity_matrix, bryant_angles

_TWO_PI = 2.0 * math.pi
_ORTHONORMAL_TOLERANCE = 1e-6
_GIMBAL_LOCK_COS = 1e-6  # |cos theta| below this: T(eta) is not invertible


class EstimatorInputError(ValueError):
    """A measurement is malformed (wrong shape, not finite, not a rotation, gimbal lock); nothing was estimated."""


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix of a quaternion in geometry_msgs order (x, y, z, w); normalised first."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 0.5 or norm > 1.5:
        raise EstimatorInputError(f"quaternion (x, y, z, w) = {(x, y, z, w)} is not a unit quaternion")
    return pin.Quaternion(w / norm, x / norm, y / norm, z / norm).toRotationMatrix()


def _vector(values, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise EstimatorInputError(f"{what} must be 3 finite values, got {np.asarray(values).tolist()}")
    return array


def _rotation(values, what: str) -> np.ndarray:
    matrix = np.asarray(values, dtype=float)
    if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
        raise EstimatorInputError(f"{what} must be a finite 3x3 rotation matrix")
    if (np.max(np.abs(matrix.T @ matrix - np.eye(3))) > _ORTHONORMAL_TOLERANCE
            or np.linalg.det(matrix) < 0.0):
        raise EstimatorInputError(f"{what} is not a rotation (R^T R != I or det R < 0)")
    return matrix


def bryant_rates(eta: np.ndarray, omega_body: np.ndarray, what: str = "attitude") -> np.ndarray:
    """eta_dot = T(eta)^-1 omega (eq. 20 inverted); EstimatorInputError at gimbal lock."""
    if abs(math.cos(eta[1])) < _GIMBAL_LOCK_COS:
        raise EstimatorInputError(f"{what}: theta = {eta[1]:.6f} rad is at gimbal lock, T(eta) is singular")
    return np.linalg.solve(angular_velocity_matrix(eta), omega_body)


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix (Pinocchio's log3, accurate near 0 and pi)."""
    return pin.log3(np.asarray(rotation, dtype=float))


@dataclass
class PoseDifferentiator:
    """Velocity (world) and body angular velocity of a body from successive poses (backward differences:
    the mean over the last step, so half a step late; measurement noise is amplified by 1/dt).

    `update` returns (velocity_world, omega_body), or None for the first sample, after a time step that
    is not positive (a repeated or reordered sample), or after a gap longer than max_gap_s (a rate over
    a long gap says nothing about now)."""

    max_gap_s: float = 0.5
    _last: tuple[float, np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)

    def reset(self) -> None:
        self._last = None

    def update(self, stamp_s: float, position: np.ndarray, rotation: np.ndarray):
        last, self._last = self._last, (stamp_s, np.array(position, dtype=float), np.array(rotation, dtype=float))
        if last is None:
            return None
        dt = stamp_s - last[0]
        if dt == 0.0:  # the same sample again: keep the older reference
            self._last = last
            return None
        if dt < 0.0:  # time went backwards (a reset): start again from this sample
            return None
        if dt > self.max_gap_s:
            return None
        velocity = (self._last[1] - last[1]) / dt
        omega_body = rotation_log(last[2].T @ self._last[2]) / dt  # mean body rate over the step
        return velocity, omega_body


@dataclass(frozen=True)
class PlatformMeasurement:
    """Platform pose (world, F_p -> world) and, when known, its velocity (world) and angular velocity (in F_p)."""

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None


@dataclass(frozen=True)
class DroneMeasurement:
    """One drone: centre-of-mass position and velocity (world), attitude (drone -> world), body rates (FLU)."""

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray | None = None
    body_rates: np.ndarray | None = None


@dataclass(frozen=True)
class StateEstimate:
    """The estimated state and its consistency checks."""

    q: np.ndarray  # (18,)
    q_dot: np.ndarray  # (18,), zero where rates_known is False
    rates_known: bool  # every rate was measured (else the unknown ones are zero)
    leg_length_residual: np.ndarray  # (3,) |d_i| - l_leg [m]
    leg_plane_residual: np.ndarray  # (3,) d_i . r_i [m]
    velocity_residual: np.ndarray  # (3,) tip velocity the leg cannot produce [m/s] (zero without rates)
    consistent: bool  # every residual within its tolerance
    problems: tuple[str, ...]  # why not, one line per check that failed

    @property
    def worst_geometry_residual(self) -> float:
        return float(max(np.max(np.abs(self.leg_length_residual)), np.max(np.abs(self.leg_plane_residual))))


class StateEstimator:
    """q and q_dot from platform and drone measurements. Not thread-safe (one Pinocchio Data, unwrapping state)."""

    def __init__(self, params: RobotParameters, *, leg_length_tolerance_m: float = 0.05,
                 velocity_tolerance_m_s: float = 0.5) -> None:
        if not leg_length_tolerance_m > 0.0 or not velocity_tolerance_m_s > 0.0:
            raise ValueError("tolerances must be positive")
        self.params = params
        self.leg_length_tolerance_m = float(leg_length_tolerance_m)
        self.velocity_tolerance_m_s = float(velocity_tolerance_m_s)
        radial, axis = leg_directions(params)
        self._radial = np.array(radial)  # u_i, rows
        self._axis = np.array(axis)  # r_i, rows
        self._attachments = params.platform_radius * self._radial  # R_i in F_p, rows
        self._joint_offset = np.asarray(params.joint_offset_model, dtype=float)  # the belief, not the world
        self._model = ReducedModel(params)
        self._jacobian = np.empty((9, 9))
        self._previous_q: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous estimate (angle unwrapping starts afresh)."""
        self._previous_q = None

    def _unwrap(self, q: np.ndarray) -> None:
        """Shift phi and psi of the platform and the drones by whole turns towards the previous estimate."""
        if self._previous_q is None:
            return
        for start in (3, 9, 12, 15):
            for k in (start, start + 2):
                q[k] += _TWO_PI * round((self._previous_q[k] - q[k]) / _TWO_PI)

    def _solve_leg_rates(self, q: np.ndarray, q_dot: np.ndarray, tip_velocities: np.ndarray) -> np.ndarray:
        """Fill q_dot[6:9] from the tip velocities, J[:, 6:9] q_leg_dot = v - J[:, :6] q_plat_dot (least
        squares); returns the velocity residual of each leg (what it cannot produce)."""
        jacobian = self._model.jacobian(q[:9], out=self._jacobian)
        rhs = tip_velocities - jacobian[:, :6] @ q_dot[:6]
        legs = jacobian[:, 6:9]
        q_dot[6:9] = np.linalg.lstsq(legs, rhs, rcond=None)[0]
        return np.linalg.norm((rhs - legs @ q_dot[6:9]).reshape(3, 3), axis=1)

    def _problems(self, length_residual: np.ndarray, plane_residual: np.ndarray,
                  velocity_residual: np.ndarray) -> list[str]:
        """One line per residual beyond its tolerance, leg by leg."""
        problems = []
        for i in range(3):
            if abs(length_residual[i]) > self.leg_length_tolerance_m:
                problems.append(f"leg {i + 1}: drone {1000 * length_residual[i]:+.1f} mm from the leg length "
                                f"(tolerance {1000 * self.leg_length_tolerance_m:.1f} mm)")
            if abs(plane_residual[i]) > self.leg_length_tolerance_m:
                problems.append(f"leg {i + 1}: drone {1000 * plane_residual[i]:+.1f} mm out of the leg's plane "
                                f"(tolerance {1000 * self.leg_length_tolerance_m:.1f} mm)")
            if velocity_residual[i] > self.velocity_tolerance_m_s:
                problems.append(f"leg {i + 1}: tip velocity {velocity_residual[i]:.3f} m/s that the leg cannot "
                                f"produce (tolerance {self.velocity_tolerance_m_s:g} m/s)")
        return problems

    def estimate(self, platform: PlatformMeasurement, drones: Sequence[DroneMeasurement]) -> StateEstimate:
        """The state from one platform measurement and the three drones' (EstimatorInputError if malformed)."""
        if len(drones) != 3:
            raise EstimatorInputError(f"need 3 drone measurements, got {len(drones)}")
        p = _vector(platform.position, "platform position")
        rotation_p = _rotation(platform.rotation, "platform rotation")
        platform_rates_known = platform.velocity is not None and platform.angular_velocity is not None
        velocity_p = _vector(platform.velocity, "platform velocity") if platform_rates_known else np.zeros(3)
        omega_p = _vector(platform.angular_velocity, "platform angular velocity") if platform_rates_known \
            else np.zeros(3)
        eta_p = bryant_angles(rotation_p)
        eta_p_dot = bryant_rates(eta_p, omega_p, "platform")

        q = np.empty(18)
        q_dot = np.zeros(18)
        q[0:3], q[3:6] = p, eta_p
        q_dot[0:3], q_dot[3:6] = velocity_p, eta_p_dot
        length_residual, plane_residual = np.empty(3), np.empty(3)
        tip_velocities = np.zeros(9)
        drone_rates_known = True
        for i, drone in enumerate(drones):
            what = f"drone {i + 1}"
            position = _vector(drone.position, f"{what} position")
            rotation = _rotation(drone.rotation, f"{what} rotation")
            tip = position - rotation @ self._joint_offset  # O_i, the spherical-joint centre
            d = rotation_p.T @ (tip - p) - self._attachments[i]
            u, r = self._radial[i], self._axis[i]
            q[6 + i] = math.atan2(-d[2], float(d @ u))  # z_p = (0, 0, 1) in F_p
            length_residual[i] = float(np.linalg.norm(d)) - self.params.leg_length
            plane_residual[i] = float(d @ r)
            eta = bryant_angles(rotation)
            q[9 + 3 * i:12 + 3 * i] = eta
            if drone.velocity is None or drone.body_rates is None:
                drone_rates_known = False
                continue
            velocity = _vector(drone.velocity, f"{what} velocity")
            omega = _vector(drone.body_rates, f"{what} body rates")
            # velocity of the joint centre: v_com - R (omega x offset)
            tip_velocities[3 * i:3 * i + 3] = velocity - rotation @ np.cross(omega, self._joint_offset)
            q_dot[9 + 3 * i:12 + 3 * i] = bryant_rates(eta, omega, what)

        self._unwrap(q)
        rates_known = platform_rates_known and drone_rates_known
        if rates_known:
            velocity_residual = self._solve_leg_rates(q, q_dot, tip_velocities)
        else:
            velocity_residual = np.zeros(3)
            q_dot[:] = 0.0  # a rate built from some measured and some missing parts would mislead
        problems = self._problems(length_residual, plane_residual, velocity_residual)
        self._previous_q = q.copy()
        return StateEstimate(q=q, q_dot=q_dot, rates_known=rates_known, leg_length_residual=length_residual,
                             leg_plane_residual=plane_residual, velocity_residual=velocity_residual,
                             consistent=not problems, problems=tuple(problems))
