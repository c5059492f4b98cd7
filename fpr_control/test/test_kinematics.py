"""Leg tips, the Jacobian of eq. (10) against finite differences, and det A of eqs. (8)-(9)."""
import numpy as np
import pytest

from conftest import random_passive_state
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.kinematics import (leg_tip_positions, leg_tips_in_platform, singularity_matrix,
                                          singularity_measure)
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import bryant_rotation


def test_closed_form_tips_match_pinocchio_kinematics(params, rng):
    model = ReducedModel(params)
    for _ in range(10):
        q, _ = random_passive_state(rng)
        np.testing.assert_allclose(model.tip_positions(q), leg_tip_positions(q, params), atol=1e-14)


def test_tip_at_zero_angle_points_radially_and_negative_angle_lifts_drones(params):
    q = np.zeros(9)
    tips = leg_tip_positions(q, params)
    np.testing.assert_allclose(tips[0], [0.9, 0, 0], atol=1e-15)
    q[6:] = -np.pi / 2
    np.testing.assert_allclose(leg_tip_positions(q, params)[:, 2], [0.8] * 3, atol=1e-15)


def test_jacobian_matches_finite_differences_of_tips(params, rng):
    model = ReducedModel(params)
    h = 1e-6
    for _ in range(10):
        q, _ = random_passive_state(rng)
        numeric = np.stack([(leg_tip_positions(q + h * e, params) - leg_tip_positions(q - h * e, params)).ravel()
                            / (2 * h) for e in np.eye(9)], axis=1)
        np.testing.assert_allclose(model.jacobian(q), numeric, atol=1e-8)


def _det_a_from_world_points(q, params):
    """det A built from scratch in the world frame: planes through O_i spanned by the leg and its axis."""
    rotation = bryant_rotation(q[3:6])
    tips = leg_tip_positions(q, params)
    rows = []
    for i, gamma in enumerate(params.attachment_angles):
        joint = q[:3] + rotation @ (params.platform_radius * np.array([np.cos(gamma), np.sin(gamma), 0]))
        axis = rotation @ np.array([-np.sin(gamma), np.cos(gamma), 0])
        normal = np.cross(joint - tips[i], axis)
        normal /= np.linalg.norm(normal)
        rows.append([*normal, -normal @ tips[i]])
    normal = np.cross(tips[1] - tips[0], tips[2] - tips[0])
    normal /= np.linalg.norm(normal)
    rows.append([*normal, -normal @ tips[0]])
    return abs(np.linalg.det(np.array(rows)))


def test_det_a_is_pose_invariant_and_matches_world_construction(params, rng):
    for _ in range(20):
        q, _ = random_passive_state(rng)
        expected = _det_a_from_world_points(q, params)
        assert abs(singularity_measure(q[6:9], params) - expected) < 1e-12
        moved = q.copy()
        moved[:6] = rng.uniform(-2, 2, 6)
        assert abs(_det_a_from_world_points(moved, params) - expected) < 1e-12


def test_det_a_vanishes_with_all_legs_in_the_platform_plane(params):
    assert singularity_measure(np.zeros(3), params) < 1e-15
    assert singularity_measure(np.array([-0.5, -0.5, -0.5]), params) > 0.1


def test_det_a_is_centrally_symmetric(params, rng):
    angles = rng.uniform(-np.pi / 2, np.pi / 2, (100, 3))
    np.testing.assert_allclose(singularity_measure(angles, params), singularity_measure(-angles, params), atol=1e-14)


def test_det_a_zeros_are_where_the_jacobian_loses_rank(params):
    """Section II-B.3: the singularities of J (eq. 10) are those of det A. Bisect det A along a line."""
    model = ReducedModel(params)
    q1, q3 = -np.pi / 3, 0.9

    def signed(q2):
        return np.linalg.det(singularity_matrix(np.array([q1, q2, q3]), params))

    grid = np.linspace(-np.pi / 2, np.pi / 2, 400)
    values = np.array([signed(g) for g in grid])
    brackets = np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]
    assert len(brackets) > 0
    low, high = grid[brackets[0]], grid[brackets[0] + 1]
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if np.sign(signed(mid)) == np.sign(signed(low)) else (low, mid)
    q = np.zeros(9)
    q[6:] = [q1, 0.5 * (low + high), q3]
    singular_values = np.linalg.svd(model.jacobian(q), compute_uv=False)
    assert singular_values[-1] < 1e-7 * singular_values[0]
    q[7] += 0.1
    assert np.linalg.svd(model.jacobian(q), compute_uv=False)[-1] > 1e-3


def test_the_measure_for_any_n_ranks_configurations_like_det_a_at_three():
    """At N = 3 the singular-value measure of K (the general one) and |det A| rank a random workspace grid alike,
    and both vanish together: at q = 0 (legs in the platform plane) |det A| = 0 and K loses rank."""
    from fpr_control.maths.kinematics import constraint_matrix
    params = RobotParameters()
    grid = np.random.default_rng(0).uniform(-np.pi / 2, 0.3, size=(2000, 3))
    general = np.array([np.linalg.svd(constraint_matrix(q, params), compute_uv=False)[-1] for q in grid])
    ranks = [np.argsort(np.argsort(values)) for values in (singularity_measure(grid, params), general)]
    assert np.corrcoef(*ranks)[0, 1] > 0.9   # Spearman's rank correlation
    flat = np.zeros(3)
    assert singularity_measure(flat, params) < 1e-12
    assert np.linalg.svd(constraint_matrix(flat, params), compute_uv=False)[-1] < 1e-12


@pytest.mark.parametrize("count", [4, 6])
def test_the_measure_at_n_drones_is_the_smallest_singular_value_and_refuses_flat_legs(count):
    """N > 3: the kernel gives K's smallest singular value (numpy's SVD, an independent oracle), positive at the
    nominal hover angles and zero with every leg in the platform plane (no vertical force from the legs' rates)."""
    from fpr_control.maths.kinematics import constraint_matrix
    params = RobotParameters().replace(drone_count=count)
    angles = np.full(count, -np.pi / 4)
    expected = np.linalg.svd(constraint_matrix(angles, params), compute_uv=False)[-1]
    assert singularity_measure(angles, params) == pytest.approx(expected, rel=1e-12) and expected > 0.1
    assert singularity_measure(np.zeros(count), params) < 1e-12
    grid = np.random.default_rng(1).uniform(-1.4, -0.2, size=(50, count))
    assert singularity_measure(grid, params).shape == (50,)


def test_leg_tips_follow_the_attachment_angles_for_n_drones():
    """N = 4 evenly spaced: the tips lie at 90 deg from each other, at the closed-form reach and height."""
    params = RobotParameters().replace(drone_count=4)
    tips = leg_tips_in_platform(np.full(4, -0.5), params)
    reach = params.platform_radius + params.leg_length * np.cos(-0.5)
    np.testing.assert_allclose(tips[:, :2], reach * np.array([[1, 0], [0, 1], [-1, 0], [0, -1]]), atol=1e-15)
    np.testing.assert_allclose(tips[:, 2], -params.leg_length * np.sin(-0.5))
