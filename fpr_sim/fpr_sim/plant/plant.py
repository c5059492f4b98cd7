"""The plant: the full multibody model of the flying parallel robot (18 DoF with three drones), built with Pinocchio.

With N = geometry.drone_count drones it has 6 + 4N coordinates (platform 6, N legs, N drones' 3 angles) and an
internal state of 13 + 9N numbers, laid out as below with 3 replaced by N (`joint_charts.coordinate_count`,
`state_size`); everything below is written for the paper's three.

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
re-evaluated at every RK4 stage. A wind w (world frame, `step(wind=...)`) changes the drag's
velocity to the air's relative one, v_i - R_i^T w; the drag being linear in it, that adds the
force A R_i^T w at the centre of mass, a wrench held over the step like the thrust (the drone
frame of the step's start), built by `plant_kernels.add_wind_wrenches`.

Not thread-safe: one Pinocchio `Data` serves every call of a `Plant`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.pinocchio_bridge import contiguous
from fpr_control.maths.reduced_model import platform_body_inertia
from fpr_control.maths.rotations import (angle_rates, angular_velocity_matrix, angular_velocity_matrix_rate,
                                         bryant_angles, bryant_rotation)

from fpr_sim.plant.joint_charts import (BODY_FROM_JOINT, DRONE_OMEGA, F_CHARTS, G_DRONE_BODY, NQ, P_CHARTS,
                                        P_PLATFORM, STATE_SIZE, SWITCH_BELOW, TWO_PI, coordinate_count,
                                        drone_joint_coordinates, slot_angle, state_size, switch_chart)
from fpr_sim.plant.plant_kernels import (PlantKernel, accelerations_into, add_wind_wrenches, frames_into,
                                         input_wrenches_into, rk4_into, to_paper_into)
from fpr_sim.plant.plant_step import plant_handle
from fpr_sim.plant.scene import EMPTY_SCENE, Scene

__all__ = ["Plant", "PlantError", "GroundTruth", "COORDINATE_NAMES", "NQ", "STATE_SIZE", "coordinate_names"]

COORDINATE_NAMES = ("x", "y", "z", "phi_p", "theta_p", "psi_p", "q1", "q2", "q3",
                    "phi1", "theta1", "psi1", "phi2", "theta2", "psi2", "phi3", "theta3", "psi3")


def coordinate_names(drones: int) -> tuple[str, ...]:
    """The paper coordinates' names for N drones (COORDINATE_NAMES for three)."""
    return COORDINATE_NAMES[:6] + tuple(f"q{i}" for i in range(1, drones + 1)) + tuple(
        f"{angle}{i}" for i in range(1, drones + 1) for angle in ("phi", "theta", "psi"))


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
    drone_positions: np.ndarray            # (3, 3) drone centres of mass, O_i + R_i (drone i's joint offset)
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
        self.drones = n = p.drone_count
        self.nq, self.state_size = coordinate_count(n), state_size(n)   # 18 and 40 for the paper's three drones
        self.dt = p.dt
        self.joint_offsets = p.joint_offsets()   # (N, 3): each drone's, in its frame
        self.drag_matrix = p.drag_matrix
        self.scene = (scene or EMPTY_SCENE).moved(p.scene_offset)   # the true world's
        self.model = self._build_model(p)
        self.data = self.model.createData()
        # The RK4 step, the accelerations and to_paper's kinematics run in C++ (fpr_sim.plant.plant_step) on a copy
        # of it.
        self._bridge = plant_handle(self.model, self._drone_joints, self._platform_joint)
        self._address = self._bridge.address
        if self.can_touch:
            self._bridge.set_contact(self._tool_array(p), *(array.ravel().tolist() for array in self.scene.arrays()))
        self._setup_buffers()

    @property
    def can_touch(self) -> bool:
        """Whether there is a contact at all: a tool (tool.geometry not none) and a scene that is not empty."""
        return self.params.tool_geometry != "none" and not self.scene.is_empty

    @staticmethod
    def _tool_array(p: RobotParameters) -> list[float]:
        """The tool as contact.hpp reads it: geometry, its frame in the platform joint's (origin, rotation), sizes."""
        rotation = P_PLATFORM.T @ bryant_rotation(np.asarray(p.tool_tip_orientation))   # F_p in the joint frame
        origin = P_PLATFORM.T @ np.asarray(p.tool_tip_position)
        return [float(("none", "sphere", "peg").index(p.tool_geometry)), *origin, *rotation.ravel(), p.tool_radius,
                p.tool_length]

    def contact_wrench(self) -> np.ndarray:
        """The tool-scene contact wrench of the last step (6,): force, then torque about the tool frame's origin,
        world frame; the RK4 stages' wrenches with RK4's weights (zeros without contact)."""
        return np.array(self._bridge.contact_wrench)

    def contact_wrench_at(self, state: np.ndarray) -> np.ndarray:
        """The contact wrench (6,) the step applies at an internal state (as `contact_wrench`, at one instant)."""
        state = self._prepare(state)
        return np.array(self._bridge.contact_wrench_at(state[:self.nq], state[self.nq:2 * self.nq]))

    # ------------------------------------------------------------------ model
    def _build_model(self, p: RobotParameters) -> pin.Model:
        model = pin.Model()
        model.name = "fpr_plant"
        identity = pin.SE3.Identity()
        translation = model.addJoint(0, pin.JointModelTranslation(), identity, "platform_translation")
        model.appendBodyToJoint(translation, pin.Inertia.Zero(), identity)
        platform = model.addJoint(translation, pin.JointModelSphericalZYX(),
                                  _se3(P_PLATFORM, np.zeros(3)), "platform")
        joint_from_platform = _se3(P_PLATFORM.T, np.zeros(3))   # F_p expressed in the joint frame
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
        drone_placements = tuple(_se3(f, [p.leg_length, 0.0, 0.0]) for f in F_CHARTS)
        joint_from_drone = _se3(G_DRONE_BODY, np.zeros(3))
        drones = []
        masses, inertias = p.drone_masses(), p.drone_inertias()
        for i, leg in enumerate(legs):  # after the legs, so that the drone joints are consecutive
            drone = model.addJoint(leg, pin.JointModelSphericalZYX(), drone_placements[0], f"drone{i + 1}")
            model.appendBodyToJoint(
                drone, joint_from_drone.act(pin.Inertia(masses[i], self.joint_offsets[i], np.diag(inertias[i]))),
                identity)
            drones.append(drone)
        model.gravity = pin.Motion(p.gravity_vector, np.zeros(3))
        assert model.nq == self.nq and model.nv == self.nq
        self._platform_joint = platform
        self._leg_joints = legs
        self._drone_joints = drones
        self._slot_joints = (platform, *drones)
        self._slot_placements = (tuple(_se3(m, np.zeros(3)) for m in P_CHARTS),) + (drone_placements,) * len(drones)
        self._loaded_charts = [0.0] * (len(drones) + 1)
        self._loaded_chart_array = np.zeros(len(drones) + 1)   # the same, for `kernel_record`
        # The b angle of each chart slot (platform, drones) in the configuration, for `rechart`.
        self._slot_b = [slot_angle(slot, len(drones)) + 1 for slot in range(len(drones) + 1)]
        return model

    def _drone_maps(self, c: np.ndarray) -> tuple[np.ndarray, ...]:
        """One drone's maps for its joint offset c (drone frame): the wrench per unit input (4, 6), the drag's (6, 6,
        transposed), the wind's (6, 3) and its joint's velocity to its centre of mass's (6, 3)."""
        # Wrench per unit input in the drone joint frame J, rows u1, tau_x, tau_y, tau_z: the thrust
        # acts along z_D through the centre of mass c (drone frame), the torques are couples.
        g = G_DRONE_BODY
        thrust = np.array([0.0, 0.0, 1.0])
        input_map = np.zeros((4, 6))
        input_map[0, :3] = g @ thrust
        input_map[0, 3:] = g @ np.cross(c, thrust)
        input_map[1:, 3:] = g.T            # row k = G e_k
        # Drag, eq. (42): wrench_J = W v_J with v_J the joint's local spatial velocity.
        rot6 = np.zeros((6, 6))
        rot6[:3, :3] = rot6[3:, 3:] = g
        com_velocity = np.hstack([np.eye(3), -_skew(c)])     # v_com = v + omega x c (drone frame)
        apply_at_com = np.vstack([np.eye(3), _skew(c)])      # wrench at the joint of a force at the com
        drag_map_t = (rot6 @ apply_at_com @ (-self.drag_matrix) @ com_velocity @ rot6.T).T
        # Wind: the drag's extra force A R_D^T w at the com, R_D^T = G^T R_J^T: wrench_J = W (R_J^T w).
        wind_map = rot6 @ apply_at_com @ self.drag_matrix @ g.T
        return input_map, drag_map_t, wind_map, np.vstack([np.eye(3), _skew(g @ c)])   # rows: v_J -> v_com in J

    def _setup_buffers(self) -> None:
        model, data = self.model, self.data
        drones = self._drone_joints
        nq, bodies = self.nq, self.drones + 1
        self._no_near = np.zeros(nq)
        self._frame_rotations, self._frame_velocities = np.zeros((bodies, 3, 3)), np.zeros((bodies, 6))   # scratch
        pin.forwardKinematics(model, data, pin.neutral(model), np.zeros(nq), np.zeros(nq))

        # Numpy views into Pinocchio storage, which is never reallocated (Data keeps its sizes);
        # they are valid as long as this object holds `data`.
        self._v_views = [data.v[j].np for j in drones]
        self._a_views = [data.a[j].np for j in drones]
        self._rot_views = [data.oMi[j].rotation for j in drones]
        self._pos_views = [data.oMi[j].translation for j in drones]
        self._platform_rot_view = data.oMi[self._platform_joint].rotation
        self._platform_omega_view = data.v[self._platform_joint].angular

        self._input_map, self._drag_map_t, self._wind_map, self._com_velocity_map = (
            np.ascontiguousarray(np.array(maps)) for maps in zip(*(self._drone_maps(c) for c in self.joint_offsets)))
        self._wrench_const = np.zeros((self.drones, 6))
        self._offset_is_zero = not np.any(self.joint_offsets)

        self._new = np.zeros((2, nq))   # the step's result, copied out only when it is finite
        self._record = PlantKernel(self._address, self._input_map, self._wrench_const, self._drag_map_t,
                                   self._wind_map, self._new, self._frame_rotations, self._frame_velocities,
                                   self._no_near, self._loaded_chart_array)   # its arrays change in place

    # ------------------------------------------------------------- charts
    def _prepare(self, state) -> np.ndarray:
        """Check the shape of an internal state and load its charts into the model."""
        state = np.ascontiguousarray(state, dtype=float)   # the C++ step reads it as plain memory
        if state.shape != (self.state_size,):
            raise ValueError(f"internal state must have shape ({self.state_size},), got {state.shape}; "
                             "build it with Plant.to_internal")
        charts = state[2 * self.nq:].tolist()
        if charts != self._loaded_charts:
            self._load_charts(charts)
        return state

    def _load_charts(self, charts: list[float]) -> None:
        for slot, chart in enumerate(charts):
            if chart not in (0.0, 1.0):
                raise ValueError(f"state[{2 * self.nq + slot}] (a chart index) must be 0 or 1, got {chart}")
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
        b = state[self._slot_b].tolist()        # b of the platform, then of each drone
        cos = math.cos
        if min(abs(cos(angle)) for angle in b) >= SWITCH_BELOW:
            return state
        state = state.copy()
        for slot, angle in enumerate(b):
            if abs(cos(angle)) < SWITCH_BELOW:
                switch_chart(state, slot)
        self._load_charts(state[2 * self.nq:].tolist())
        return state

    def chart_margins(self, state: np.ndarray) -> np.ndarray:
        """|cos b| of the platform's and each drone's current chart (N + 1,): 1 far from, 0 at a singularity."""
        state = np.asarray(state, dtype=float)
        return np.abs(np.cos(state[self._slot_b]))

    # --------------------------------------------------------- pinocchio access
    def _drone_velocities(self) -> np.ndarray:
        """(N, 6) local spatial velocities of the drone joints, after forward kinematics."""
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
        n = self.drones
        if u1.shape != (n,) or tau.shape != (n, 3):
            raise ValueError(f"expected u1 of shape ({n},) and tau of shape ({n}, 3), got {u1.shape} and {tau.shape}")
        problem = input_wrenches_into(u1, tau, self._input_map, self._wrench_const)
        if problem:
            raise ValueError(f"non-finite input: u1 = {u1.tolist()}, tau = {tau.tolist()}" if problem == 1 else
                             f"thrust u1 must be >= 0 (the rotors push along +z only), got {u1.tolist()}")

    # ------------------------------------------------------------ dynamics
    def forward_dynamics(self, q, qdot, u1, tau, drag: bool = False) -> np.ndarray:
        """The 6 + 4N second derivatives of the paper coordinates (drones: of the absolute Bryant angles).

        q, qdot (6 + 4N,) paper coordinates; u1 (N,) >= 0; tau (N, 3), row i in drone i's frame.
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        self._set_inputs(u1, tau)
        state = self.to_internal(q, qdot)        # loads the state's charts
        nq, n, legs_end = self.nq, self.drones, 6 + self.drones
        xq, xv = state[:nq], state[nq:2 * nq]
        xa = np.empty(nq)
        accelerations_into(self._address, state, self._wrench_const, self._drag_map_t, bool(drag), xa)
        pin.forwardKinematics(self.model, self.data, xq, xv, xa)
        qddot = np.empty(nq)
        qddot[:legs_end] = xa[:legs_end]
        qddot[4] = -xa[4]
        if state[2 * nq] != 0.0:
            # Platform in chart 1: omega_dot in F_p = P_0 omega_dot_J (angular part of the spatial
            # acceleration), then the Bryant angles' second derivatives.
            w = P_PLATFORM @ self.data.a[self._platform_joint].angular
            qddot[3:6] = _bryant_second_derivatives(q[3:6], qdot[3:6], w)
        # Drone angular accelerations in the drone frames: omega_dot_D = omega_dot_J[[1, 2, 0]].
        qddot[legs_end:] = _bryant_second_derivatives(q[legs_end:].reshape(n, 3), qdot[legs_end:].reshape(n, 3),
                                                      self._drone_accelerations()[:, DRONE_OMEGA]).ravel()
        return qddot

    def step(self, state: np.ndarray, u1, tau, dt: float | None = None, drag: bool = True,
             out: np.ndarray | None = None, wind=None) -> np.ndarray:
        """Advance an internal state (40,) by dt (default params.dt) with classical RK4.

        u1 (3,) >= 0 and tau (3, 3) are held constant in the drone frames over the step; drag
        (default on) is evaluated at every stage, with `wind` (3,), the air's velocity in the world
        (m/s), through it (the module docstring; no drag, no wind). A body whose chart margin is below 1/2 is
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
        if wind is not None and drag:
            frames_into(self._address, x, self._frame_rotations, self._frame_velocities)
            add_wind_wrenches(self._frame_rotations, contiguous(wind, 3, "wind"), self._wind_map, self._wrench_const)
        new = self._new
        size = rk4_into(self._address, x, self._wrench_const, self._drag_map_t, bool(drag), h, new)
        if not math.isfinite(size):
            raise PlantError("the RK4 step produced a non-finite or huge state (unbounded inputs or "
                             "velocities); the state was not advanced")
        if out is None:
            out = np.empty(self.state_size)
        nq = self.nq
        out[:2 * nq] = new.reshape(2 * nq)
        out[2 * nq:] = x[2 * nq:]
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
        return float(pin.computeKineticEnergy(self.model, self.data, state[:self.nq], state[self.nq:2 * self.nq]))

    def potential_energy(self, state: np.ndarray) -> float:
        """Gravitational potential energy, zero for a body whose centre of mass is at z = 0."""
        state = self._prepare(state)
        return float(pin.computePotentialEnergy(self.model, self.data, state[:self.nq]))

    def energy(self, state: np.ndarray) -> float:
        """Kinetic plus potential energy of an internal state (J)."""
        return self.kinetic_energy(state) + self.potential_energy(state)

    # ---------------------------------------------------------- conversions
    def to_internal(self, q, qdot=None) -> np.ndarray:
        """Paper coordinates (q, qdot) -> a new internal state (13 + 9N,). qdot defaults to zero.

        Each body gets chart 0 unless it is within 30 deg of that chart's singularity.
        """
        nq, n, legs_end = self.nq, self.drones, 6 + self.drones
        q = np.asarray(q, dtype=float)
        qdot = np.zeros(nq) if qdot is None else np.asarray(qdot, dtype=float)
        if q.shape != (nq,) or qdot.shape != (nq,):
            raise ValueError(f"q and qdot must have shape ({nq},), got {q.shape} and {qdot.shape}")
        if not math.isfinite(q.dot(q) + qdot.dot(qdot)):
            raise ValueError("non-finite paper coordinates")
        if any(self._loaded_charts):
            self._load_charts([0.0] * (n + 1))
        state = np.zeros(self.state_size)
        xq, xv = state[:nq], state[nq:2 * nq]
        xq[:legs_end] = q[:legs_end]
        xv[:legs_end] = qdot[:legs_end]
        xq[4] = -q[4]
        xv[4] = -qdot[4]
        # With the drone joints at zero their frames are the chart-0 parent frames P_i, and data.v
        # holds the parents' angular velocities expressed in P_i.
        pin.forwardKinematics(self.model, self.data, xq, xv)
        parents = self._drone_joint_rotations().tolist()
        parent_omegas = self._drone_velocities()[:, 3:].tolist()
        # The drones' frames from their Bryant angles: R_D (eq. 1), whose columns are the drone
        # axes, and omega_D = T(eta) eta_dot (eq. 20).
        eta, eta_dot = q[legs_end:].reshape(n, 3), qdot[legs_end:].reshape(n, 3)
        drone_axes = np.swapaxes(bryant_rotation(eta), 1, 2).tolist()
        drone_omegas = _matvec(angular_velocity_matrix(eta), eta_dot).tolist()
        for i in range(n):
            k = legs_end + 3 * i
            xq[k:k + 3], xv[k:k + 3], state[2 * nq + 1 + i] = drone_joint_coordinates(
                parents[i], parent_omegas[i], drone_axes[i], drone_omegas[i])
        if abs(math.cos(q[4])) < SWITCH_BELOW:
            switch_chart(state, 0)
        self._load_charts(state[2 * nq:].tolist())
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
        near = contiguous(near, self.nq, "near") if use_near else self._no_near
        q, qdot = np.empty(self.nq), np.empty(self.nq)
        to_paper_into(self._address, state, near, use_near, self._frame_rotations, self._frame_velocities, q, qdot)
        return q, qdot

    def _platform_and_legs(self, state: np.ndarray, near) -> tuple[list, list]:
        """The first 6 + N paper coordinates and rates (lists) from `state` and its forward kinematics."""
        nq, legs_end = self.nq, 6 + self.drones
        q = state[:legs_end].tolist()
        qdot = state[nq:nq + legs_end].tolist()
        q[4] = -q[4]
        qdot[4] = -qdot[4]
        if state[2 * nq] != 0.0:
            # Platform in chart 1: R_p = R_J P_0, omega in F_p = P_0 omega_J.
            angles, rates = _bryant_coordinates(self._platform_rot_view @ P_PLATFORM,
                                                P_PLATFORM @ self._platform_omega_view,
                                                None if near is None else near[3:6])
            q[3:6], qdot[3:6] = angles.tolist(), rates.tolist()
        return q, qdot

    # ---------------------------------------------------------- ground truth
    def ground_truth(self, state: np.ndarray, near=None) -> GroundTruth:
        """Poses and velocities of the platform and the drones, for a simulator to publish."""
        state = self._prepare(state)
        nq, legs_end = self.nq, 6 + self.drones
        pin.forwardKinematics(self.model, self.data, state[:nq], state[nq:2 * nq])
        if near is not None:
            near = np.asarray(near, dtype=float)
        q, qdot = self._platform_and_legs(state, near)
        rot_joint = self._drone_joint_rotations()
        drone_rot = rot_joint[:, :, BODY_FROM_JOINT]
        v_joint = self._drone_velocities()
        drone_omega = v_joint[:, DRONE_OMEGA]
        eta, eta_dot = _bryant_coordinates(drone_rot, drone_omega,
                                           None if near is None else near[legs_end:].reshape(self.drones, 3))
        joint_pos = self._drone_joint_positions().copy()
        if self._offset_is_zero:
            drone_pos = joint_pos.copy()
            v_com = v_joint[:, :3, None]
        else:
            drone_pos = joint_pos + (drone_rot @ self.joint_offsets[..., None])[..., 0]
            v_com = np.einsum("ij,ijk->ik", v_joint, self._com_velocity_map)[..., None]
        return GroundTruth(
            q=np.concatenate([q, eta.ravel()]), qdot=np.concatenate([qdot, eta_dot.ravel()]),
            platform_position=state[:3].copy(),
            platform_rotation=self._platform_rot_view @ P_PLATFORM,
            platform_velocity=state[nq:nq + 3].copy(),
            platform_angular_velocity=P_PLATFORM @ self._platform_omega_view,
            joint_positions=joint_pos,
            drone_positions=drone_pos,
            drone_velocities=(rot_joint @ v_com)[..., 0],
            drone_rotations=drone_rot,
            drone_angular_velocities=drone_omega,
        )


def _bryant_coordinates(rotation: np.ndarray, omega: np.ndarray, near=None) -> tuple[np.ndarray, np.ndarray]:
    """Bryant angles (eq. 1, theta in [-pi/2, pi/2]) and their rates eta_dot = T^-1 omega (eq. 20).

    rotation (..., 3, 3) body -> world, omega (..., 3) in the body frame. With `near` (..., 3),
    phi and psi are shifted by whole turns to the values nearest near's.
    """
    eta = bryant_angles(rotation)
    if near is not None:
        eta[..., ::2] += TWO_PI * np.round((near[..., ::2] - eta[..., ::2]) / TWO_PI)
    return eta, angle_rates(eta, omega)


def _bryant_second_derivatives(eta: np.ndarray, eta_dot: np.ndarray, omega_dot: np.ndarray) -> np.ndarray:
    """eta_ddot = T^-1 (omega_dot - T_dot eta_dot): eq. (21) rearranged, T of eq. (20), body frame.

    Over leading axes: one body (shape (3,)) or the three drones (shape (3, 3)).
    """
    rate = angular_velocity_matrix_rate(eta, eta_dot)
    return _solve(angular_velocity_matrix(eta), omega_dot - _matvec(rate, eta_dot))
