"""The reduced model of eq. (22): M symmetric positive definite and equal to an independent kinetic energy, c at rest =
grad V."""
import numpy as np
import pytest

from conftest import random_passive_state
from fpr_control.maths.kinematics import leg_directions, leg_tip_positions
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import angular_velocity_matrix, bryant_rotation


def _body_positions(q, params):
    """World positions of the platform, leg centres of mass and leg tips (the drone point masses)."""
    tips = leg_tip_positions(q, params)
    rotation = bryant_rotation(q[3:6])
    radial, _ = leg_directions(params)
    joints = q[:3] + params.platform_radius * radial @ rotation.T
    return q[:3], 0.5 * (joints + tips), tips


def _potential_energy(q, params):
    platform, leg_centres, tips = _body_positions(q, params)
    heights = params.platform_mass * platform[2] + params.leg_mass * leg_centres[:, 2].sum() \
        + params.drone_mass * tips[:, 2].sum()
    return params.gravity * heights


def _kinetic_energy(q, q_dot, params, h=1e-6):
    """Sum over bodies of 1/2 m v^2 + 1/2 w^T I w, velocities by finite differences of positions."""
    plus, minus = _body_positions(q + h * q_dot, params), _body_positions(q - h * q_dot, params)
    platform_v, leg_v, tip_v = ((a - b) / (2 * h) for a, b in zip(plus, minus))
    omega_platform = angular_velocity_matrix(q[3:6]) @ q_dot[3:6]  # in F_p
    energy = 0.5 * params.platform_mass * platform_v @ platform_v
    energy += 0.5 * omega_platform @ params.platform_inertia_matrix @ omega_platform
    energy += 0.5 * params.leg_mass * np.sum(leg_v ** 2) + 0.5 * params.drone_mass * np.sum(tip_v ** 2)
    _, axes = leg_directions(params)
    for i, gamma in enumerate(params.attachment_angles):
        c, s = np.cos(gamma), np.sin(gamma)
        cq, sq = np.cos(q[6 + i]), np.sin(q[6 + i])
        leg_in_platform = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[cq, 0, sq], [0, 1, 0],
                                                                                  [-sq, 0, cq]])
        omega_leg = leg_in_platform.T @ (omega_platform + q_dot[6 + i] * axes[i])
        energy += 0.5 * omega_leg @ params.leg_inertia_matrix @ omega_leg
    return energy


def test_mass_matrix_is_symmetric_positive_definite(params, rng):
    model = ReducedModel(params)
    for _ in range(10):
        q, q_dot = random_passive_state(rng)
        mass = model.dynamics(q, q_dot).mass_matrix
        np.testing.assert_allclose(mass, mass.T, atol=0)
        assert np.linalg.eigvalsh(mass).min() > 0


def test_mass_matrix_gives_independent_kinetic_energy(params, rng):
    model = ReducedModel(params)
    for _ in range(10):
        q, q_dot = random_passive_state(rng)
        mass = model.dynamics(q, q_dot).mass_matrix
        assert abs(0.5 * q_dot @ mass @ q_dot - _kinetic_energy(q, q_dot, params)) < 1e-7


def test_bias_at_rest_is_gradient_of_potential_energy(params, rng):
    model = ReducedModel(params)
    h = 1e-6
    for _ in range(10):
        q, _ = random_passive_state(rng)
        gradient = np.array([(_potential_energy(q + h * e, params) - _potential_energy(q - h * e, params)) / (2 * h)
                             for e in np.eye(9)])
        np.testing.assert_allclose(model.dynamics(q, np.zeros(9)).bias, gradient, atol=1e-6)


def test_inverse_dynamics_equals_m_qddot_plus_c(params, rng):
    model = ReducedModel(params)
    q, q_dot = random_passive_state(rng)
    q_ddot = rng.normal(size=9)
    expected = model.dynamics(q, q_dot)
    expected = expected.mass_matrix @ q_ddot + expected.bias
    np.testing.assert_allclose(model.generalized_forces(q, q_dot, q_ddot), expected, atol=1e-10)


def test_bridge_calls_refuse_wrong_sizes_and_take_any_layout(params, rng):
    # The C++ bridge reads as many numbers as the model has: sizes are checked before it is called.
    model = ReducedModel(params)
    with pytest.raises(ValueError, match="9 numbers"):
        model.generalized_forces(np.zeros(8), np.zeros(9), np.zeros(9))
    with pytest.raises(ValueError, match="9 numbers"):
        model.jacobian(np.zeros(10))
    with pytest.raises(ValueError, match="C-contiguous"):
        model.jacobian(np.zeros(9), out=np.zeros((9, 9)).T)
    q, q_dot = random_passive_state(rng)
    strided = np.zeros((9, 2))
    strided[:, 0] = q
    np.testing.assert_array_equal(model.jacobian(strided[:, 0]), model.jacobian(q))


def test_static_hover_thrusts_hold_the_reduced_model(params):
    model = ReducedModel(params)
    q = np.zeros(9)
    q[6:] = -np.pi / 4
    terms = model.dynamics(q, np.zeros(9))
    thrusts = np.linalg.solve(terms.jacobian.T, terms.bias)
    # Symmetric pose: every drone carries a third of the weight vertically.
    np.testing.assert_allclose(thrusts.reshape(3, 3).sum(axis=0), [0, 0, params.total_mass * params.gravity],
                               atol=1e-9)
    np.testing.assert_allclose(model.forward_dynamics(q, np.zeros(9), thrusts), 0, atol=1e-12)


def test_a_tool_is_part_of_the_platform_and_a_massless_one_changes_nothing(params):
    """tool.* of mass m at c in F_p: the weight and the moment about O_p it adds; mass 0: the same model, bit for bit.
    """
    q = np.zeros(9)
    q[6:] = -np.pi / 4
    bare = ReducedModel(params).dynamics(q, np.zeros(9)).bias.copy()
    massless = params.replace(tool_geometry="sphere", tool_radius=0.01, tool_center_of_mass=(0.3, 0.0, -0.1))
    assert np.array_equal(ReducedModel(massless).dynamics(q, np.zeros(9)).bias, bare)
    mass, centre = 0.2, np.array([0.3, -0.1, -0.1])
    tooled = ReducedModel(massless.replace(tool_mass=mass, tool_center_of_mass=tuple(centre)))
    extra = tooled.dynamics(q, np.zeros(9)).bias - bare
    weight = mass * params.gravity
    # Platform level (R = I): holding the tool takes its weight on x, y, z and the opposite of its moment about O_p
    # on phi and theta (the bias is the gradient of the potential energy).
    np.testing.assert_allclose(extra[:3], [0.0, 0.0, weight], atol=1e-12)
    np.testing.assert_allclose(extra[3:5], -np.cross(centre, [0.0, 0.0, -weight])[:2], atol=1e-12)
    np.testing.assert_allclose(extra[5:], 0.0, atol=1e-12)
