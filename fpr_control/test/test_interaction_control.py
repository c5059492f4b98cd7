"""The admittance of a compliant contact phase, against the closed form of its spring-damper."""
import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.interaction_control import (ADMITTANCE, CONTROL, interaction_acceleration_into,
                                                         interaction_record)
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.tool_jacobian import tool_jacobian

POSE = np.array([0.1, -0.2, 0.3, 0.05, -0.1, 0.2, -0.7, -0.9, -0.6])


@pytest.mark.parametrize("direction", [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
def test_a_compliant_phase_yields_to_a_constant_felt_force_by_force_over_stiffness(direction):
    """A wrench w felt at the tool (d = M^-1 J_t^T w, bias frozen): after 10 s of a critically damped admittance of
    stiffness K the reference is shifted by f / K (f: w's force, off n in a force phase), and nu_1 by Kp f / K."""
    params = RobotParameters(tool_geometry="sphere", tool_tip_position=(0.25, 0.0, -0.1), tool_radius=0.01,
                             estimate_smoothing=0.0)
    model, stiffness = ReducedModel(params), 400.0
    wrench = np.array([2.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    mass = model.dynamics(POSE, np.zeros(9)).mass_matrix
    disturbance = np.linalg.solve(mass, tool_jacobian(POSE, params.tool_tip_position).T @ wrench)
    phase = np.array([[float(any(direction)), 0.0, 0.0, *direction, stiffness]])
    record = interaction_record(CONTROL, np.array([0.0, 20.0]), phase)
    p = params.record()[0]
    for k in range(10000):
        acceleration = np.zeros(9)
        interaction_acceleration_into(k * params.dt, params.dt, POSE, model.address, p, disturbance, record, k > 0,
                                      acceleration)
    felt = wrench[:3] - np.asarray(direction) * (np.asarray(direction) @ wrench[:3])
    np.testing.assert_allclose(record.state[ADMITTANCE, :3], felt / stiffness, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(acceleration[:3], params.kp * felt / stiffness, rtol=1e-5, atol=1e-8)
    np.testing.assert_array_equal(acceleration[3:], 0.0)
