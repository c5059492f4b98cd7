"""The plant: the full 18-DoF multibody model of the flying parallel robot, built with Pinocchio.

Platform, three legs on revolute joints at R_i, three quadrotors on spherical joints at
the leg tips O_i (paper section II; conventions of docs/conventions.md). It is built from
`RobotParameters` alone and shares nothing with `fpr_control`'s reduced model (the
passive architecture with point-mass drones) but the parameters, so that a test can
hold one against the other.

Public coordinates (the paper's, docs/conventions.md):
    q    = [x, y, z, phi_p, theta_p, psi_p, q1, q2, q3, phi1, theta1, psi1, ..., psi3]
    qdot = dq/dt
Platform and drone angles are Bryant angles, R = Rx(phi) Ry(theta) Rz(psi); the drone
angles are absolute (w.r.t. the world), not relative to the leg.

Internal state (what `step` integrates), a plain array of shape (40,):

    state[0:18]   xq, the Pinocchio configuration, a plain R^18 (no quaternion):
        xq[0:3]   platform position (a translation joint) = x, y, z
        xq[3:6]   platform angles (a, b, c) of a spherical ZYX joint (Pinocchio's
                  JointModelSphericalZYX: R = Rz(a) Ry(b) Rx(c), velocity = the angle rates)
                  placed by a fixed rotation P_k: R_p = P_k Rz(a) Ry(b) Rx(c) P_0^T. In chart
                  0, P_0 = [[0,0,1],[0,-1,0],[1,0,0]] and Rx(phi) Ry(theta) Rz(psi) =
                  P_0 Rz(phi) Ry(-theta) Rx(psi) P_0^T, so (a, b, c) = (phi_p, -theta_p, psi_p)
                  exactly, with the paper's own singularity (theta_p = +-pi/2: z_p along the
                  world x). Chart 1 (P_1 = Rx(-pi/2)) is singular only for z_p along the world y.
        xq[6:9]   leg angles q1..q3 (revolute joints about r_i), as in the paper.
        xq[9:18]  per drone, the angles (a, b, c) of a spherical ZYX joint relative to its
                  leg: R_drone = R_leg F_k Rz(a) Ry(b) Rx(c) G^T, with fixed rotations G
                  (the drone's z axis is the joint's x axis) and F_k (chart k). Chart 0 is
                  singular (b = +-pi/2) only when the drone's z axis lies along the leg's
                  revolute axis r_i -- the drone tilted 90 deg sideways relative to the
                  platform, whatever the leg angle; chart 1 only when it lies along the leg.
    state[18:36]  xv = d(xq)/dt exactly, so RK4 is the textbook method on R^36.
    state[36:40]  the chart (0.0 or 1.0) of the platform's and of each drone's angles.

A flying robot stays in charts 0. A tumbling body (free fall, a dead controller) is moved
to its other chart at the start of a step when its |cos b| < 1/2 (the other chart then has
|cos b| >= sqrt(3)/2): an exact change of coordinates between two RK4 steps, so the plant
integrates any motion without meeting a chart singularity and each step stays plain RK4.

Drone angles are converted to the paper's absolute Bryant angles only on request
(`to_paper`, `ground_truth`, `forward_dynamics`; `to_internal` the other way). The paper's
conventions come from `fpr_control.maths.rotations` (its compiled kernels in `to_paper`, which
runs every control step): R = Rx Ry Rz (eq. 1) and its inverse, omega = T(eta) eta_dot
(eq. 20), its inverse and dT/dt (eq. 21); the plant's own math is only that of its ZYX joint
charts. The RK4 step itself runs in C++ (`fpr_sim.plant.plant_step`, built from fpr_sim/src/plant_step.cpp
by colcon) on a serialised copy of this model: four stages of Pinocchio's forward kinematics and
ABA with the drone wrenches, with no Python between them; the drone wrenches (with the drag of
eq. 42) are built there only, `forward_dynamics` included. So is the contact of the tool (`tool.*`) with the
scene (`fpr_sim.plant.scene`, moved by `scene.offset`): a wrench on the platform at every stage
(src/contact.hpp); without a tool or with an empty scene the step does not evaluate it at all.

Inputs: thrusts u1 (3,) >= 0 along each drone's +z through its centre of mass, torques
tau (3, 3) in the drone frames (row i = drone i), and optionally the drag of eq. (42):
a force -A v_i in the drone frame at the drone's centre of mass, v_i the centre of
mass's velocity expressed in the drone frame, A = params.drag_matrix. All enter ABA as
external wrenches in the drone joints' local frames; thrust and torques are held
constant in the drone frames over a step (zero-order hold of the command), drag is
re-evaluated at every RK4 stage.

Not thread-safe: one Pinocchio `Data` serves every call of a `Plant`.
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fpr_control.common.parameters import RobotParameters
from fpr_control.common.compiled import kernel
from fpr_control.maths.pinocchio_bridge import contiguous
from fpr_control.maths.reduced_model import platform_body_inertia
from fpr_control.maths.rotations import (angle_rates, angle_rates_into, angles_into, angular_velocity_matrix,
                                   angular_velocity_matrix_rate, bryant_angles, bryant_rotation)

from fpr_sim.plant.plant_step import accelerations_c, contact_wrench_c, frames_c, plant_handle, rk4_step_c
from fpr_sim.plant.scene import EMPTY_SCENE, Scene

__all__ = ["Plant", "PlantError", "GroundTruth", "COORDINATE_NAMES", "STATE_SIZE"]

COORDINATE_NAMES = ("x", "y", "z", "phi_p", "theta_p", "psi_p", "q1", "q2", "q3",
                    "phi1", "theta1", "psi1", "phi2", "theta2", "psi2", "phi3", "theta3", "psi3")

NQ = 18
STATE_SIZE = 2 * NQ + 4
_CHART = slice(2 * NQ, STATE_SIZE)

# Platform: Rx(phi) Ry(theta) Rz(psi) = P Rz(phi) Ry(-theta) Rx(psi) P^T (P symmetric, P @ P = I).
# The platform frame is R_p = R_J P^T in both charts; chart k places the joint by P_CHARTS[k].
_P_PLATFORM = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
_P_CHARTS = (_P_PLATFORM, np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]))
# Drone frame D in the drone joint's child frame J: x_D = y_J, y_D = z_J, z_D = x_J, so that
# R_D = R_J G = R_J[:, [1, 2, 0]] and omega_D = G^T omega_J = omega_J[[1, 2, 0]].
_G_DRONE_BODY = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_BODY_FROM_JOINT = np.array([1, 2, 0])
_DRONE_OMEGA = 3 + _BODY_FROM_JOINT    # omega_D within a drone joint's spatial velocity (v, omega_J)
# Drone charts: the joint's parent frame in the leg frame (x_leg along the leg, y_leg = r_i).
# A ZYX joint is singular when x_J (= z_D) is along the parent's z axis: z_P = y_leg = r_i for
# chart 0, z_P = x_leg for chart 1; the two singular directions are perpendicular.
_F_CHARTS = (np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),   # (z_leg, x_leg, y_leg)
             np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))   # (y_leg, z_leg, x_leg)
_SWITCH_BELOW = 0.5   # |cos b| under which a body changes chart (the other one has >= sqrt(3)/2)
# Chart slots: 0 = platform, 1..3 = drones; first joint angle index and parent rotations.
_SLOT_ANGLE = (3, 9, 12, 15)
_SLOT_PARENTS = (_P_CHARTS, _F_CHARTS, _F_CHARTS, _F_CHARTS)
_TWO_PI = 2.0 * math.pi


# A plant as a compiled loop steps it: the step's handle (address), the wrench per unit input (input_map, 4 x 6), the
# inputs' wrenches (3 x 6), the drag map (6 x 6), the step's result (2 x 18), the frames' scratch (4 x 3 x 3, 4 x 6),
# zeros for `near` and the charts the handle has loaded (4,).
PlantKernel = namedtuple("PlantKernel", "address input_map wrenches drag_map_t new rotations velocities no_near "
                                        "loaded_charts")


class PlantError(RuntimeError):
    """The plant cannot continue: the step produced a non-finite or huge state."""


@dataclass(frozen=True)
class GroundTruth:
    """What a simulator publishes about one state; world frame unless stated, fresh arrays.

    Drone arrays have one row per drone. Drone positions are the centres of mass
    (= the spherical-joint centres O_i when joint_offset is zero).
    """

    q: np.ndarray                          # (18,) paper coordinates
    qdot: np.ndarray                       # (18,) their rates
    platform_position: np.ndarray          # (3,) O_p
    platform_rotation: np.ndarray          # (3, 3) R_p (F_p -> world)
    platform_velocity: np.ndarray          # (3,) dO_p/dt
    platform_angular_velocity: np.ndarray  # (3,) in F_p
    joint_positions: np.ndarray            # (3, 3) spherical-joint centres O_i (leg tips)
    drone_positions: np.ndarray            # (3, 3) drone centres of mass, O_i + R_i joint_offset
    drone_velocities: np.ndarray           # (3, 3) velocities of the drone centres of mass
    drone_rotations: np.ndarray            # (3, 3, 3) R_i (drone frame -> world)
    drone_angular_velocities: np.ndarray   # (3, 3) omega_i in the drone frames

    def platform_quaternion(self) -> np.ndarray:
        """(x, y, z, w) of R_p, the order of geometry_msgs/Quaternion."""
        return pin.Quaternion(self.platform_rotation).coeffs().copy()

    def drone_quaternions(self) -> np.ndarray:
        """(3, 4): (x, y, z, w) of each R_i."""
        return np.array([pin.Quaternion(r).coeffs() for r in self.drone_rotations])


def _se3(rotation, translation) -> pin.SE3:
    return pin.SE3(np.asarray(rotation, dtype=float), np.asarray(translation, dtype=float))


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _zyx_matrix(a: float, b: float, c: float) -> np.ndarray:
    """Rz(a) Ry(b) Rx(c), the rotation of Pinocchio's JointModelSphericalZYX at (a, b, c)."""
    sa, ca, sb, cb, sc, cc = math.sin(a), math.cos(a), math.sin(b), math.cos(b), math.sin(c), math.cos(c)
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


def _zyx_subspace(b: float, c: float) -> np.ndarray:
    """Motion subspace S of the ZYX joint: child-frame angular velocity = S (a, b, c)_dot."""
    sb, cb, sc, cc = math.sin(b), math.cos(b), math.sin(c), math.cos(c)
    return np.array([[-sb, 0.0, 1.0], [cb * sc, cc, 0.0], [cb * cc, -sc, 0.0]])


def _matvec(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """matrix @ vector over leading axes: (..., 3, 3) and (..., 3) -> (..., 3)."""
    return (matrix @ vector[..., None])[..., 0]


def _solve(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """matrix^-1 vector over leading axes: (..., 3, 3) and (..., 3) -> (..., 3)."""
    return np.linalg.solve(matrix, vector[..., None])[..., 0]


class Plant:
    """The full multibody plant; see the module docstring for coordinates and inputs."""

    def __init__(self, params: RobotParameters | None = None, scene: Scene | None = None) -> None:
        self.params = params if params is not None else RobotParameters()
        p = self.params
        self.scene = (scene or EMPTY_SCENE).moved(p.scene_offset)   # the true world's
        self.dt = p.dt
        self.joint_offset = np.asarray(p.joint_offset, dtype=float)
        self.drag_matrix = p.drag_matrix
        self.model = self._build_model(p)
        self.data = self.model.createData()
        # The RK4 step, the accelerations and to_paper's kinematics run in C++ (fpr_sim.plant.plant_step) on a copy of it.
        self._bridge = plant_handle(self.model, self._drone_joints, self._platform_joint)
        self._address = self._bridge.address
        if p.tool_geometry != "none" and not self.scene.is_empty:
            self._bridge.set_contact(self._tool_array(p), *(array.ravel().tolist() for array in self.scene.arrays()))
        self._setup_buffers()

    @staticmethod
    def _tool_array(p: RobotParameters) -> list[float]:
        """The tool as contact.hpp reads it: geometry, its frame in the platform joint's (origin, rotation), sizes."""
        rotation = _P_PLATFORM.T @ bryant_rotation(np.asarray(p.tool_tip_orientation))   # F_p in the joint frame
        origin = _P_PLATFORM.T @ np.asarray(p.tool_tip_position)
        return [float(("none", "sphere", "peg").index(p.tool_geometry)), *origin, *rotation.ravel(), p.tool_radius,
                p.tool_length]

    def contact_wrench(self) -> np.ndarray:
        """The tool-scene contact wrench of the last step (6,): force, then torque about the tool frame's origin,
        world frame; the RK4 stages' wrenches with RK4's weights (zeros without contact)."""
        return np.array(self._bridge.contact_wrench)

    def contact_wrench_at(self, state: np.ndarray) -> np.ndarray:
        """The contact wrench (6,) the step applies at an internal state (as `contact_wrench`, at one instant)."""
        state = self._prepare(state)
        return np.array(self._bridge.contact_wrench_at(state[:NQ], state[NQ:2 * NQ]))

    # ------------------------------------------------------------------ model
    def _build_model(self, p: RobotParameters) -> pin.Model:
        model = pin.Model()
        model.name = "fpr_plant"
        identity = pin.SE3.Identity()
        translation = model.addJoint(0, pin.JointModelTranslation(), identity, "platform_translation")
        model.appendBodyToJoint(translation, pin.Inertia.Zero(), identity)
        platform = model.addJoint(translation, pin.JointModelSphericalZYX(),
                                  _se3(_P_PLATFORM, np.zeros(3)), "platform")
        joint_from_platform = _se3(_P_PLATFORM.T, np.zeros(3))   # F_p expressed in the joint frame
        model.appendBodyToJoint(platform, joint_from_platform.act(platform_body_inertia(p)), identity)
        legs = []
        for i, gamma in enumerate(p.attachment_angles):
            # Leg frame at R_i: Rz(gamma_i) (x = u_i, y = r_i, z = z_p) turned by q_i about y = r_i,
            # so x_leg = cos(q_i) u_i - sin(q_i) z_p and the tip is at l_leg x_leg.
            attachment = p.platform_radius * np.array([math.cos(gamma), math.sin(gamma), 0.0])
            leg = model.addJoint(platform, pin.JointModelRY(),
                                 joint_from_platform * _se3(_rz(gamma), attachment), f"leg{i + 1}")
            model.appendBodyToJoint(
                leg, pin.Inertia(p.leg_mass, np.array([0.5 * p.leg_length, 0.0, 0.0]), p.leg_inertia_matrix),
                identity)
            legs.append(leg)
        drone_placements = tuple(_se3(f, [p.leg_length, 0.0, 0.0]) for f in _F_CHARTS)
        joint_from_drone = _se3(_G_DRONE_BODY, np.zeros(3))
        drones = []
        for i, leg in enumerate(legs):  # after the legs, so that the drone joints are consecutive
            drone = model.addJoint(leg, pin.JointModelSphericalZYX(), drone_placements[0], f"drone{i + 1}")
            model.appendBodyToJoint(
                drone, joint_from_drone.act(pin.Inertia(p.drone_mass, self.joint_offset, p.drone_inertia_matrix)),
                identity)
            drones.append(drone)
        model.gravity = pin.Motion(p.gravity_vector, np.zeros(3))
        assert model.nq == NQ and model.nv == NQ
        self._platform_joint = platform
        self._leg_joints = legs
        self._drone_joints = drones
        self._slot_joints = (platform, *drones)
        self._slot_placements = (tuple(_se3(m, np.zeros(3)) for m in _P_CHARTS),) + (drone_placements,) * 3
        self._loaded_charts = [0.0, 0.0, 0.0, 0.0]
        self._loaded_chart_array = np.zeros(4)   # the same, for `kernel_record`
        return model

    def _setup_buffers(self) -> None:
        model, data = self.model, self.data
        drones = self._drone_joints
        self._no_near = np.zeros(NQ)
        self._frame_rotations, self._frame_velocities = np.zeros((4, 3, 3)), np.zeros((4, 6))   # to_paper's scratch
        pin.forwardKinematics(model, data, pin.neutral(model), np.zeros(NQ), np.zeros(NQ))

        # Numpy views into Pinocchio storage, which is never reallocated (Data keeps its sizes);
        # they are valid as long as this object holds `data`.
        self._v_views = [data.v[j].np for j in drones]
        self._a_views = [data.a[j].np for j in drones]
        self._rot_views = [data.oMi[j].rotation for j in drones]
        self._pos_views = [data.oMi[j].translation for j in drones]
        self._platform_rot_view = data.oMi[self._platform_joint].rotation
        self._platform_omega_view = data.v[self._platform_joint].angular

        # Wrench per unit input in the drone joint frame J, rows u1, tau_x, tau_y, tau_z: the thrust
        # acts along z_D through the centre of mass c (drone frame), the torques are couples.
        c = self.joint_offset
        g = _G_DRONE_BODY
        thrust = np.array([0.0, 0.0, 1.0])
        input_map = np.zeros((4, 6))
        input_map[0, :3] = g @ thrust
        input_map[0, 3:] = g @ np.cross(c, thrust)
        input_map[1:, 3:] = g.T            # row k = G e_k
        self._input_map = input_map
        self._wrench_const = np.zeros((3, 6))
        # Drag, eq. (42): wrench_J = W v_J with v_J the joint's local spatial velocity.
        rot6 = np.zeros((6, 6))
        rot6[:3, :3] = rot6[3:, 3:] = g
        com_velocity = np.hstack([np.eye(3), -_skew(c)])     # v_com = v + omega x c (drone frame)
        apply_at_com = np.vstack([np.eye(3), _skew(c)])      # wrench at the joint of a force at the com
        self._drag_map_t = np.ascontiguousarray((rot6 @ apply_at_com @ (-self.drag_matrix) @ com_velocity
                                                 @ rot6.T).T)
        self._com_velocity_map = np.vstack([np.eye(3), _skew(g @ c)])   # rows: v_J -> v_com in J
        self._offset_is_zero = not np.any(c)

        self._new = np.zeros((2, NQ))   # the step's result, copied out only when it is finite
        self._record = PlantKernel(self._address, self._input_map, self._wrench_const, self._drag_map_t, self._new,
                                   self._frame_rotations, self._frame_velocities, self._no_near,
                                   self._loaded_chart_array)   # its arrays change in place

    # ------------------------------------------------------------- charts
    def _prepare(self, state) -> np.ndarray:
        """Check the shape of an internal state and load its charts into the model."""
        state = np.ascontiguousarray(state, dtype=float)   # the C++ step reads it as plain memory
        if state.shape != (STATE_SIZE,):
            raise ValueError(f"internal state must have shape ({STATE_SIZE},), got {state.shape}; "
                             "build it with Plant.to_internal")
        charts = state[_CHART].tolist()
        if charts != self._loaded_charts:
            self._load_charts(charts)
        return state

    def _load_charts(self, charts: list[float]) -> None:
        for slot, chart in enumerate(charts):
            if chart not in (0.0, 1.0):
                raise ValueError(f"state[{2 * NQ + slot}] (a chart index) must be 0 or 1, got {chart}")
            if chart != self._loaded_charts[slot]:
                self._loaded_chart_array[slot] = chart
                placement = self._slot_placements[slot][int(chart)]
                self.model.jointPlacements[self._slot_joints[slot]] = placement
                self._bridge.set_joint_placement(self._slot_joints[slot], placement.rotation, placement.translation)
                self._loaded_charts[slot] = chart

    def rechart(self, state: np.ndarray) -> np.ndarray:
        """`state` (made C-contiguous), or a copy whose bodies near their chart singularity are in their other chart;
        loads its charts into the model."""
        state = self._prepare(state)
        b = state[4:17:3].tolist()        # b of the platform, q2 (unused), b of drones 1, 2, 3
        cos = math.cos
        if min(abs(cos(b[0])), abs(cos(b[2])), abs(cos(b[3])), abs(cos(b[4]))) >= _SWITCH_BELOW:
            return state
        state = state.copy()
        for slot, angle in enumerate((b[0], b[2], b[3], b[4])):
            if abs(cos(angle)) < _SWITCH_BELOW:
                _switch_chart(state, slot)
        self._load_charts(state[_CHART].tolist())
        return state

    def chart_margins(self, state: np.ndarray) -> np.ndarray:
        """|cos b| of the platform's and each drone's current chart (4,): 1 far from, 0 at a singularity."""
        state = np.asarray(state, dtype=float)
        return np.abs(np.cos(state[[4, 10, 13, 16]]))

    # --------------------------------------------------------- pinocchio access
    def _drone_velocities(self) -> np.ndarray:
        """(3, 6) local spatial velocities of the drone joints, after forward kinematics."""
        return np.array(self._v_views)

    def _drone_accelerations(self) -> np.ndarray:
        return np.array(self._a_views)

    def _drone_joint_rotations(self) -> np.ndarray:
        return np.array(self._rot_views)

    def _drone_joint_positions(self) -> np.ndarray:
        return np.array(self._pos_views)

    def _set_inputs(self, u1, tau) -> None:
        u1 = np.asarray(u1, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if u1.shape != (3,) or tau.shape != (3, 3):
            raise ValueError(f"expected u1 of shape (3,) and tau of shape (3, 3), got {u1.shape} and {tau.shape}")
        problem = input_wrenches_into(u1, tau, self._input_map, self._wrench_const)
        if problem:
            raise ValueError(f"non-finite input: u1 = {u1.tolist()}, tau = {tau.tolist()}" if problem == 1 else
                             f"thrust u1 must be >= 0 (the rotors push along +z only), got {u1.tolist()}")

    # ------------------------------------------------------------ dynamics
    def forward_dynamics(self, q, qdot, u1, tau, drag: bool = False) -> np.ndarray:
        """The 18 second derivatives of the paper coordinates (drones: of the absolute Bryant angles).

        q, qdot (18,) paper coordinates; u1 (3,) >= 0; tau (3, 3), row i in drone i's frame.
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        self._set_inputs(u1, tau)
        state = self.to_internal(q, qdot)        # loads the state's charts
        xq, xv = state[:NQ], state[NQ:2 * NQ]
        xa = np.empty(NQ)
        accelerations_into(self._address, state, self._wrench_const, self._drag_map_t, bool(drag), xa)
        pin.forwardKinematics(self.model, self.data, xq, xv, xa)
        qddot = np.empty(NQ)
        qddot[:9] = xa[:9]
        qddot[4] = -xa[4]
        if state[2 * NQ] != 0.0:
            # Platform in chart 1: omega_dot in F_p = P_0 omega_dot_J (angular part of the spatial
            # acceleration), then the Bryant angles' second derivatives.
            w = _P_PLATFORM @ self.data.a[self._platform_joint].angular
            qddot[3:6] = _bryant_second_derivatives(q[3:6], qdot[3:6], w)
        # Drone angular accelerations in the drone frames: omega_dot_D = omega_dot_J[[1, 2, 0]].
        qddot[9:] = _bryant_second_derivatives(q[9:].reshape(3, 3), qdot[9:].reshape(3, 3),
                                               self._drone_accelerations()[:, _DRONE_OMEGA]).ravel()
        return qddot

    def step(self, state: np.ndarray, u1, tau, dt: float | None = None, drag: bool = True,
             out: np.ndarray | None = None) -> np.ndarray:
        """Advance an internal state (40,) by dt (default params.dt) with classical RK4.

        u1 (3,) >= 0 and tau (3, 3) are held constant in the drone frames over the step; drag
        (default on) is evaluated at every stage. A body whose chart margin is below 1/2 is
        first moved to its other chart (an exact change of coordinates). Returns the new state:
        a new array, or `out` (which may be `state` itself). Nothing is written when the step
        fails: ValueError for bad inputs, PlantError when the result is not finite.
        """
        x = self.rechart(state)
        h = self.dt if dt is None else dt
        if h is not self.dt and not (isinstance(h, (int, float, np.floating)) and math.isfinite(h) and h > 0.0):
            raise ValueError(f"dt must be a positive finite number, got {dt!r}")
        h = float(h)
        self._set_inputs(u1, tau)
        new = self._new
        size = rk4_into(self._address, x, self._wrench_const, self._drag_map_t, bool(drag), h, new)
        if not math.isfinite(size):
            raise PlantError("the RK4 step produced a non-finite or huge state (unbounded inputs or "
                             "velocities); the state was not advanced")
        if out is None:
            out = np.empty(STATE_SIZE)
        out[:2 * NQ] = new.reshape(2 * NQ)
        out[_CHART] = x[_CHART]
        return out

    def kernel_record(self) -> "PlantKernel":
        """What a compiled loop needs to step this plant and convert its state (see fpr_sim.loop.closed_loop)."""
        return self._record

    def simulate(self, state: np.ndarray, u1, tau, steps: int, dt: float | None = None,
                 drag: bool = True) -> np.ndarray:
        """`steps` RK4 steps with constant inputs; returns the final state (the input is kept)."""
        x = self._prepare(state).copy()
        for _ in range(int(steps)):
            self.step(x, u1, tau, dt=dt, drag=drag, out=x)
        return x

    # --------------------------------------------------------------- energy
    def kinetic_energy(self, state: np.ndarray) -> float:
        state = self._prepare(state)
        return float(pin.computeKineticEnergy(self.model, self.data, state[:NQ], state[NQ:2 * NQ]))

    def potential_energy(self, state: np.ndarray) -> float:
        """Gravitational potential energy, zero for a body whose centre of mass is at z = 0."""
        state = self._prepare(state)
        return float(pin.computePotentialEnergy(self.model, self.data, state[:NQ]))

    def energy(self, state: np.ndarray) -> float:
        """Kinetic plus potential energy of an internal state (J)."""
        return self.kinetic_energy(state) + self.potential_energy(state)

    # ---------------------------------------------------------- conversions
    def to_internal(self, q, qdot=None) -> np.ndarray:
        """Paper coordinates (q, qdot) -> a new internal state (40,). qdot defaults to zero.

        Each body gets chart 0 unless it is within 30 deg of that chart's singularity.
        """
        q = np.asarray(q, dtype=float)
        qdot = np.zeros(NQ) if qdot is None else np.asarray(qdot, dtype=float)
        if q.shape != (NQ,) or qdot.shape != (NQ,):
            raise ValueError(f"q and qdot must have shape (18,), got {q.shape} and {qdot.shape}")
        if not math.isfinite(q.dot(q) + qdot.dot(qdot)):
            raise ValueError("non-finite paper coordinates")
        if self._loaded_charts != [0.0, 0.0, 0.0, 0.0]:
            self._load_charts([0.0, 0.0, 0.0, 0.0])
        state = np.zeros(STATE_SIZE)
        xq, xv = state[:NQ], state[NQ:2 * NQ]
        xq[:9] = q[:9]
        xv[:9] = qdot[:9]
        xq[4] = -q[4]
        xv[4] = -qdot[4]
        # With the drone joints at zero their frames are the chart-0 parent frames P_i, and data.v
        # holds the parents' angular velocities expressed in P_i.
        pin.forwardKinematics(self.model, self.data, xq, xv)
        parents = self._drone_joint_rotations().tolist()
        parent_omegas = self._drone_velocities()[:, 3:].tolist()
        # The drones' frames from their Bryant angles: R_D (eq. 1), whose columns are the drone
        # axes, and omega_D = T(eta) eta_dot (eq. 20).
        eta, eta_dot = q[9:].reshape(3, 3), qdot[9:].reshape(3, 3)
        drone_axes = np.swapaxes(bryant_rotation(eta), 1, 2).tolist()
        drone_omegas = _matvec(angular_velocity_matrix(eta), eta_dot).tolist()
        for i in range(3):
            k = 9 + 3 * i
            xq[k:k + 3], xv[k:k + 3], state[2 * NQ + 1 + i] = _drone_joint_coordinates(
                parents[i], parent_omegas[i], drone_axes[i], drone_omegas[i])
        if abs(math.cos(q[4])) < _SWITCH_BELOW:
            _switch_chart(state, 0)
        self._load_charts(state[_CHART].tolist())
        return state

    def to_paper(self, state: np.ndarray, near=None) -> tuple[np.ndarray, np.ndarray]:
        """Internal state -> paper (q, qdot), fresh arrays.

        Drone angles come out with theta_i in [-pi/2, pi/2] and phi_i, psi_i in (-pi, pi]
        (the branch of `fpr_control.maths.rotations.bryant_angles`); the platform angles keep the
        internal, continuous values in chart 0 (the platform's chart in flight) and come out
        on that same principal branch in chart 1. With `near` (18,), the phi and psi of the
        drones (and of the platform in chart 1) are shifted by whole turns to the values
        nearest near's (e.g. the previous sample, to unwrap a yaw).
        """
        state = self._prepare(state)
        use_near = near is not None
        near = contiguous(near, NQ, "near") if use_near else self._no_near
        q, qdot = np.empty(NQ), np.empty(NQ)
        to_paper_into(self._address, state, near, use_near, self._frame_rotations, self._frame_velocities, q, qdot)
        return q, qdot

    def _platform_and_legs(self, state: np.ndarray, near) -> tuple[list, list]:
        """The first 9 paper coordinates and rates (lists) from `state` and its forward kinematics."""
        q = state[:9].tolist()
        qdot = state[NQ:NQ + 9].tolist()
        q[4] = -q[4]
        qdot[4] = -qdot[4]
        if state[2 * NQ] != 0.0:
            # Platform in chart 1: R_p = R_J P_0, omega in F_p = P_0 omega_J.
            angles, rates = _bryant_coordinates(self._platform_rot_view @ _P_PLATFORM,
                                                _P_PLATFORM @ self._platform_omega_view,
                                                None if near is None else near[3:6])
            q[3:6], qdot[3:6] = angles.tolist(), rates.tolist()
        return q, qdot

    # ---------------------------------------------------------- ground truth
    def ground_truth(self, state: np.ndarray, near=None) -> GroundTruth:
        """Poses and velocities of the platform and the drones, for a simulator to publish."""
        state = self._prepare(state)
        pin.forwardKinematics(self.model, self.data, state[:NQ], state[NQ:2 * NQ])
        if near is not None:
            near = np.asarray(near, dtype=float)
        q, qdot = self._platform_and_legs(state, near)
        rot_joint = self._drone_joint_rotations()
        drone_rot = rot_joint[:, :, _BODY_FROM_JOINT]
        v_joint = self._drone_velocities()
        drone_omega = v_joint[:, _DRONE_OMEGA]
        eta, eta_dot = _bryant_coordinates(drone_rot, drone_omega, None if near is None else near[9:].reshape(3, 3))
        joint_pos = self._drone_joint_positions().copy()
        if self._offset_is_zero:
            drone_pos = joint_pos.copy()
            v_com = v_joint[:, :3, None]
        else:
            drone_pos = joint_pos + drone_rot @ self.joint_offset
            v_com = (v_joint @ self._com_velocity_map)[..., None]
        return GroundTruth(
            q=np.concatenate([q, eta.ravel()]), qdot=np.concatenate([qdot, eta_dot.ravel()]),
            platform_position=state[:3].copy(),
            platform_rotation=self._platform_rot_view @ _P_PLATFORM,
            platform_velocity=state[NQ:NQ + 3].copy(),
            platform_angular_velocity=_P_PLATFORM @ self._platform_omega_view,
            joint_positions=joint_pos,
            drone_positions=drone_pos,
            drone_velocities=(rot_joint @ v_com)[..., 0],
            drone_rotations=drone_rot,
            drone_angular_velocities=drone_omega,
        )


def _switch_chart(state: np.ndarray, slot: int) -> None:
    """Re-express one body's joint angles and rates in its other chart, in place (exact).

    Both charts give the same child frame J: parent_old R_old = parent_new R_new, and the
    child-frame angular velocity relative to the parent, S(b, c) (a, b, c)_dot, is chart-free.
    """
    old = int(state[2 * NQ + slot])
    new = 1 - old
    k = _SLOT_ANGLE[slot]
    parents = _SLOT_PARENTS[slot]
    a, b, c = state[k:k + 3].tolist()
    rel = parents[new].T @ parents[old] @ _zyx_matrix(a, b, c)
    a2 = math.atan2(rel[1, 0], rel[0, 0])
    b2 = math.atan2(-rel[2, 0], math.hypot(rel[0, 0], rel[1, 0]))
    c2 = math.atan2(rel[2, 1], rel[2, 2])
    omega_rel = _zyx_subspace(b, c) @ state[NQ + k:NQ + k + 3]
    state[NQ + k:NQ + k + 3] = np.linalg.solve(_zyx_subspace(b2, c2), omega_rel)
    state[k:k + 3] = (a2, b2, c2)
    state[2 * NQ + slot] = float(new)


def _bryant_coordinates(rotation: np.ndarray, omega: np.ndarray, near=None) -> tuple[np.ndarray, np.ndarray]:
    """Bryant angles (eq. 1, theta in [-pi/2, pi/2]) and their rates eta_dot = T^-1 omega (eq. 20).

    rotation (..., 3, 3) body -> world, omega (..., 3) in the body frame. With `near` (..., 3),
    phi and psi are shifted by whole turns to the values nearest near's.
    """
    eta = bryant_angles(rotation)
    if near is not None:
        eta[..., ::2] += _TWO_PI * np.round((near[..., ::2] - eta[..., ::2]) / _TWO_PI)
    return eta, angle_rates(eta, omega)


@kernel
def _body_coordinates(rotation, omega, near, use_near, angles, rates):
    """A body's Bryant angles and their rates from its frame (rotation, omega in the body frame):
    `fpr_control.maths.rotations`' angles and T(eta)^-1; with use_near, phi and psi are shifted by whole turns to the values nearest near's (3,)."""
    angles_into(rotation, angles)
    if use_near:
        for k in (0, 2):
            angles[k] += _TWO_PI * np.round((near[k] - angles[k]) / _TWO_PI)
    angle_rates_into(angles, omega, rates)


@kernel
def _paper_coordinates(state, joint_rotations, joint_velocities, near, use_near, q, qdot):
    """Paper (q, qdot) from the drones' and the platform's joint frames after forward kinematics (`frames_c`).

    Platform and legs: the internal values, theta_p = -b, in the platform's chart 0; in chart 1
    (tumbling), R_p = R_J P_0 and omega_p = P_0 omega_J, whose columns and entries are R_J's and
    omega_J's permuted (P_0 = [[0, 0, 1], [0, -1, 0], [1, 0, 0]]), then its Bryant angles.
    Drones: R_D = R_J G, i.e. R_D[k, l] = R_J[k, (l + 1) % 3], and omega_D = omega_J[[1, 2, 0]].
    With use_near, the phi and psi of the drones (and of a platform in chart 1) are the values nearest near's (18,).
    """
    for j in range(9):
        q[j], qdot[j] = state[j], state[NQ + j]
    q[4], qdot[4] = -q[4], -qdot[4]
    rotation, omega = np.empty((3, 3)), np.empty(3)
    if state[2 * NQ] != 0.0:
        for k in range(3):
            rotation[k, 0], rotation[k, 1], rotation[k, 2] = \
                joint_rotations[3, k, 2], -joint_rotations[3, k, 1], joint_rotations[3, k, 0]
        omega[0], omega[1], omega[2] = joint_velocities[3, 5], -joint_velocities[3, 4], joint_velocities[3, 3]
        _body_coordinates(rotation, omega, near[3:6], use_near, q[3:6], qdot[3:6])
    for i in range(3):
        for k in range(3):
            for col in range(3):
                rotation[k, col] = joint_rotations[i, k, (col + 1) % 3]
        omega[0], omega[1], omega[2] = joint_velocities[i, 4], joint_velocities[i, 5], joint_velocities[i, 3]
        _body_coordinates(rotation, omega, near[9 + 3 * i:12 + 3 * i], use_near, q[9 + 3 * i:12 + 3 * i],
                          qdot[9 + 3 * i:12 + 3 * i])


@kernel
def _plain(array, size) -> bool:
    """Whether the bridge may read `array` as `size` doubles of plain memory (numba checks no bounds)."""
    return array.flags.c_contiguous and array.size == size


@kernel
def rk4_into(address, state, wrenches, drag_map_t, drag, h, new) -> float:
    """One RK4 step of the internal (q, v) = state[:36] in the bridge into new (2, 18); its squared norm."""
    if not (_plain(state, STATE_SIZE) and _plain(new, 2 * NQ) and _plain(wrenches, 18) and _plain(drag_map_t, 36)):
        raise ValueError("rk4_into needs C-contiguous arrays: state (40,), new (2, 18), wrenches (3, 6), drag (6, 6)")
    return rk4_step_c(address, state[:NQ].ctypes, state[NQ:2 * NQ].ctypes, wrenches.ctypes, drag_map_t.ctypes,
                      1 if drag else 0, h, new[0].ctypes, new[1].ctypes)


@kernel
def accelerations_into(address, state, wrenches, drag_map_t, drag, out):
    """The 18 internal accelerations at state[:36] under the drone wrenches (and the drag, with drag) into out."""
    if not (_plain(state, STATE_SIZE) and _plain(out, NQ) and _plain(wrenches, 18) and _plain(drag_map_t, 36)):
        raise ValueError("accelerations_into needs C-contiguous arrays: state (40,), out (18,), wrenches (3, 6), "
                         "drag (6, 6)")
    accelerations_c(address, state[:NQ].ctypes, state[NQ:2 * NQ].ctypes, wrenches.ctypes, drag_map_t.ctypes,
                    1 if drag else 0, out.ctypes)


@kernel
def to_paper_into(address, state, near, use_near, rotations, velocities, q, qdot):
    """`Plant.to_paper`: the compiled step's kinematics, then `_paper_coordinates`."""
    if not (_plain(state, STATE_SIZE) and _plain(rotations, 36) and _plain(velocities, 24)):
        raise ValueError("to_paper_into needs C-contiguous arrays: state (40,), rotations (4, 3, 3), velocities (4, 6)")
    frames_c(address, state[:NQ].ctypes, state[NQ:2 * NQ].ctypes, rotations.ctypes, velocities.ctypes)
    _paper_coordinates(state, rotations, velocities, near, use_near, q, qdot)


@kernel
def contact_wrench_into(address, out):
    """`Plant.contact_wrench` into out (6,), for a compiled loop."""
    if not _plain(out, 6):
        raise ValueError("contact_wrench_into needs a C-contiguous out (6,)")
    contact_wrench_c(address, out.ctypes)


@kernel
def in_loaded_charts(state, loaded_charts) -> bool:
    """True if `state` needs no chart change and is in the charts the model has loaded (else: `Plant.rechart`)."""
    for slot in range(4):
        if state[2 * NQ + slot] != loaded_charts[slot] or abs(math.cos(state[_SLOT_ANGLE[slot] + 1])) < _SWITCH_BELOW:
            return False
    return True


@kernel
def input_wrenches_into(u1, tau, input_map, out) -> int:
    """Drone wrenches in the joint frames (3, 6) from thrusts and torques: 0, or 1 for a non-finite, 2 a negative thrust."""
    for i in range(3):
        if not (math.isfinite(u1[i]) and math.isfinite(tau[i, 0]) and math.isfinite(tau[i, 1])
                and math.isfinite(tau[i, 2])):
            return 1
        if u1[i] < 0.0:
            return 2
    for i in range(3):
        for j in range(6):
            out[i, j] = u1[i] * input_map[0, j] + tau[i, 0] * input_map[1, j] + tau[i, 1] * input_map[2, j] \
                + tau[i, 2] * input_map[3, j]
    return 0


def _bryant_second_derivatives(eta: np.ndarray, eta_dot: np.ndarray, omega_dot: np.ndarray) -> np.ndarray:
    """eta_ddot = T^-1 (omega_dot - T_dot eta_dot): eq. (21) rearranged, T of eq. (20), body frame.

    Over leading axes: one body (shape (3,)) or the three drones (shape (3, 3)).
    """
    rate = angular_velocity_matrix_rate(eta, eta_dot)
    return _solve(angular_velocity_matrix(eta), omega_dot - _matvec(rate, eta_dot))


def _drone_joint_coordinates(parent, parent_omega, drone_axes, drone_omega):
    """Joint angles, rates and chart of one drone from its frame and angular velocity.

    parent: rows of R_P (chart-0 parent frame of the drone joint, in the world); parent_omega:
    its angular velocity expressed in P; drone_axes: x_D, y_D, z_D in the world (the columns of
    R_D); drone_omega: omega_D in the drone frame.
    """
    atan2, hypot, sin, cos = math.atan2, math.hypot, math.sin, math.cos
    # R_J = R_D G^T has the columns (z_D, x_D, y_D); omega_J = G omega_D = (omega_D[2], omega_D[0], omega_D[1]).
    x_d, y_d, z_d = drone_axes
    w_d = drone_omega
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = parent
    o0, o1, o2 = parent_omega
    pw = (p00 * o0 + p01 * o1 + p02 * o2, p10 * o0 + p11 * o1 + p12 * o2, p20 * o0 + p21 * o1 + p22 * o2)
    chart = 0.0
    # Chart 0's b: sin(-b) = z_P . x_J with z_P the third column of R_P.
    if math.sqrt(max(0.0, 1.0 - (p02 * z_d[0] + p12 * z_d[1] + p22 * z_d[2]) ** 2)) < _SWITCH_BELOW:
        chart = 1.0
        f = _F_CHARTS[0].T @ _F_CHARTS[1]            # R_P(chart 1) = R_P(chart 0) F0^T F1
        r = np.array(parent) @ f
        (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = r.tolist()   # (R_P omega_P is chart-free)
    # R_rel = R_P^T R_J = Rz(a) Ry(b) Rx(c); entry (k, l) = (column k of R_P) . (column l of R_J).
    r00 = p00 * z_d[0] + p10 * z_d[1] + p20 * z_d[2]
    r10 = p01 * z_d[0] + p11 * z_d[1] + p21 * z_d[2]
    r20 = p02 * z_d[0] + p12 * z_d[1] + p22 * z_d[2]
    r21 = p02 * x_d[0] + p12 * x_d[1] + p22 * x_d[2]
    r22 = p02 * y_d[0] + p12 * y_d[1] + p22 * y_d[2]
    a = atan2(r10, r00)
    b = atan2(-r20, hypot(r00, r10))
    c = atan2(r21, r22)
    # Relative angular velocity in J: omega_J - R_rel^T omega_P = omega_J - R_J^T (R_P omega_P).
    wx = w_d[2] - (z_d[0] * pw[0] + z_d[1] * pw[1] + z_d[2] * pw[2])
    wy = w_d[0] - (x_d[0] * pw[0] + x_d[1] * pw[1] + x_d[2] * pw[2])
    wz = w_d[1] - (y_d[0] * pw[0] + y_d[1] * pw[1] + y_d[2] * pw[2])
    # Inverse of the ZYX joint's motion subspace S(b, c).
    sb, cb, sc, cc = sin(b), cos(b), sin(c), cos(c)
    a_d = (sc * wy + cc * wz) / cb
    return (a, b, c), (a_d, cc * wy - sc * wz, wx + sb * a_d), chart
