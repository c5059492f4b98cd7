"""The controller's model of the robot, eq. (22): M(q_p) q_p_ddot + c(q_p, q_p_dot) = J(q_p)^T t.

Built with Pinocchio on the equivalent passive architecture of section III-C: the platform and
its N = geometry.drone_count legs, each drone replaced by a point mass at its leg tip, and only the thrusts
applied at the tips. The platform is a chain of three prismatic and three revolute joints (x, y, z, then
Rx, Ry, Rz with massless links in between), so Pinocchio's configuration and velocity are exactly
the paper's q_p = [x, y, z, phi_p, theta_p, psi_p, q1, ..., qN] (6 + N) and its time derivative; J is
3N x (6 + N) (square, 9 x 9, for the paper's three drones).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fpr_control.common.compiled import kernel
from fpr_control.maths.pinocchio_bridge import aba_c, contiguous, model_handle, rnea_c, tip_jacobian_c
from fpr_control.common.parameters import RobotParameters

_PLATFORM_CHAIN = (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ,
                   pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)
PASSIVE_COORDINATE_NAMES = ("x", "y", "z", "phi_p", "theta_p", "psi_p", "q1", "q2", "q3")


def platform_body_inertia(params: RobotParameters) -> pin.Inertia:
    """The platform's rigid body in F_p: the platform, plus its tool when the tool has a mass (tool.*).

    The plant and this model both build the platform from it, so the tool is a known part of the robot. A
    massless tool adds nothing at all, not even a zero: (m c) / m need not give back c in floating point.
    """
    body = pin.Inertia(params.platform_mass, np.zeros(3), params.platform_inertia_matrix)
    if params.tool_mass > 0.0:
        body += pin.Inertia(params.tool_mass, np.asarray(params.tool_center_of_mass), params.tool_inertia_matrix)
    return body


def passive_coordinate_names(count: int) -> tuple[str, ...]:
    """The names of q_p for `count` drones (PASSIVE_COORDINATE_NAMES for three)."""
    return PASSIVE_COORDINATE_NAMES[:6] + tuple(f"q{i}" for i in range(1, count + 1))


@kernel
def _require_nine(q, q_dot, x, out):
    """ValueError unless the four arrays are C-contiguous with as many numbers as q (6 + N, what the bridge's C
    reads; the bridge itself checks nothing, so the callers pass arrays of the model's size)."""
    for array in (q, q_dot, x, out):
        if not (array.flags.c_contiguous and array.size == q.size and q.size >= 9):
            raise ValueError("the reduced model's bridge functions need C-contiguous arrays of 6 + N numbers")


@kernel
def generalized_forces_into(address, q, q_dot, q_ddot, out):
    """out = M q_ddot + c (9,), the left side of eq. (22), by Pinocchio's RNEA in the bridge (C-contiguous arrays)."""
    _require_nine(q, q_dot, q_ddot, out)
    rnea_c(address, q.ctypes, q_dot.ctypes, q_ddot.ctypes, out.ctypes)


@kernel
def forward_dynamics_into(address, q, q_dot, tau, out):
    """out = M^-1 (tau - c) (9,): eq. (22) solved for q_p_ddot under generalised forces tau, by Pinocchio's ABA."""
    _require_nine(q, q_dot, tau, out)
    aba_c(address, q.ctypes, q_dot.ctypes, tau.ctypes, out.ctypes)


@kernel
def jacobian_into(address, q, out):
    """out = J (3N x (6 + N), C-contiguous) of eq. (10), v = J q_p_dot: the tip frames' linear Jacobian rows."""
    if not (q.flags.c_contiguous and out.flags.c_contiguous and out.size == 3 * (q.size - 6) * q.size):
        raise ValueError("jacobian_into needs C-contiguous q (6 + N,) and out (3N, 6 + N)")
    tip_jacobian_c(address, q.ctypes, out.ctypes)


@dataclass
class ReducedDynamics:
    """M, c and J (3N x (6 + N)) of eq. (22) at one state; arrays are owned by the model and reused."""

    mass_matrix: np.ndarray
    bias: np.ndarray
    jacobian: np.ndarray


class ReducedModel:
    """Pinocchio model of the equivalent passive architecture; evaluates M, c and J of eq. (22)."""

    def __init__(self, params: RobotParameters) -> None:
        self.params = params
        self.model = self._build(params)
        self.data = self.model.createData()
        count = params.drone_count
        self.size = 6 + count   # of q_p
        self.tip_frames = [self.model.getFrameId(f"leg{i}_tip") for i in range(1, count + 1)]
        self._dynamics = ReducedDynamics(np.zeros((self.size, self.size)), np.zeros(self.size),
                                         np.zeros((3 * count, self.size)))
        self.bridge = model_handle(self.model, tip_frames=self.tip_frames)   # for the compiled kernels
        self.address = self.bridge.address

    @staticmethod
    def _build(params: RobotParameters) -> pin.Model:
        model = pin.Model()
        model.gravity.linear = params.gravity_vector
        parent = 0
        for index, joint in enumerate(_PLATFORM_CHAIN):
            parent = model.addJoint(parent, joint(), pin.SE3.Identity(), f"platform_{index}")
        model.appendBodyToJoint(parent, platform_body_inertia(params), pin.SE3.Identity())
        leg_lever = np.array([params.leg_length / 2.0, 0.0, 0.0])
        tip = np.array([params.leg_length, 0.0, 0.0])
        for index, gamma in enumerate(params.attachment_angles, start=1):
            # Leg frame: x along the leg, y along r_i, so q_i turns about local y (right-hand about r_i).
            rotation = pin.utils.rotate("z", gamma)
            attachment = params.platform_radius * rotation[:, 0]
            leg = model.addJoint(parent, pin.JointModelRY(), pin.SE3(rotation, attachment), f"leg{index}")
            leg_inertia = pin.Inertia(params.leg_mass, leg_lever, params.leg_inertia_matrix)
            drone_point_mass = pin.Inertia(params.drone_mass, tip, np.zeros((3, 3)))
            model.appendBodyToJoint(leg, leg_inertia + drone_point_mass, pin.SE3.Identity())
            model.addFrame(pin.Frame(f"leg{index}_tip", leg, pin.SE3(np.eye(3), tip), pin.FrameType.OP_FRAME))
        return model

    def dynamics(self, passive_coordinates: np.ndarray, passive_rates: np.ndarray) -> ReducedDynamics:
        """M, c and J of eq. (22) at (q_p, q_p_dot). The returned arrays are overwritten by the next call."""
        model, data, out = self.model, self.data, self._dynamics
        pin.computeAllTerms(model, data, passive_coordinates, passive_rates)
        out.mass_matrix[:] = data.M
        # crba fills the upper triangle only.
        lower = np.tril_indices(self.size, -1)
        out.mass_matrix[lower] = out.mass_matrix.T[lower]
        out.bias[:] = data.nle
        self.jacobian(passive_coordinates, out=out.jacobian)
        return out

    def jacobian(self, passive_coordinates: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """J of eq. (10): stacked leg-tip velocities v = J q_p_dot (3N x (6 + N); into `out` if given, C-contiguous)."""
        shape = (3 * (self.size - 6), self.size)
        out = np.empty(shape) if out is None else out
        if out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float {shape} array")
        jacobian_into(self.address, contiguous(passive_coordinates, self.size, "q_p"), out)
        return out

    def generalized_forces(self, passive_coordinates: np.ndarray, passive_rates: np.ndarray,
                           passive_accelerations: np.ndarray) -> np.ndarray:
        """M q_p_ddot + c, the left side of eq. (22), by Pinocchio's inverse dynamics (RNEA), without forming M."""
        out = np.empty(self.size)
        generalized_forces_into(
            self.address,
            contiguous(passive_coordinates, self.size, "q_p"),
            contiguous(passive_rates, self.size, "q_p_dot"),
            contiguous(passive_accelerations, self.size, "q_p_ddot"),
            out,
        )
        return out

    def potential_energy(self, passive_coordinates: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, passive_coordinates))

    def tip_positions(self, passive_coordinates: np.ndarray) -> np.ndarray:
        """Leg-tip positions (N, 3) from Pinocchio's forward kinematics (tests compare with the closed form)."""
        pin.framesForwardKinematics(self.model, self.data, passive_coordinates)
        return np.array([self.data.oMf[frame].translation for frame in self.tip_frames])

    def forward_dynamics(self, passive_coordinates: np.ndarray, passive_rates: np.ndarray,
                         thrusts: np.ndarray) -> np.ndarray:
        """q_p_ddot = M^-1 (J^T t - c) for stacked world thrusts t (3N,), eq. (22) solved for the accelerations."""
        terms = self.dynamics(passive_coordinates, passive_rates)
        return np.linalg.solve(terms.mass_matrix, terms.jacobian.T @ np.asarray(thrusts).ravel() - terms.bias)
