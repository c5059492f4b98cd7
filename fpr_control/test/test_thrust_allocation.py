"""Thrust allocation (fpr_control.controllers.thrust_allocation): J^T t = f exactly within the drones' limits, the
paper's unique solution at N = 3, and a graceful saturation outside the limits."""
import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.thrust_allocation import allocate_thrusts, solve_thrusts
from fpr_control.maths.reduced_model import ReducedModel


def _hover(count):
    params = RobotParameters().replace(drone_count=count)
    model = ReducedModel(params)
    q = np.zeros(6 + count)
    q[2], q[6:] = 1.0, -0.6
    return params, model, q


def test_at_three_drones_the_allocation_is_the_papers_solve_bit_for_bit(rng):
    params, model, q = _hover(3)
    for _ in range(20):
        q[:6] += rng.normal(scale=0.05, size=6)
        jacobian = model.jacobian(q)
        forces = model.generalized_forces(q, rng.normal(size=9), rng.normal(size=9))
        expected = solve_thrusts(jacobian, forces)
        np.testing.assert_array_equal(allocate_thrusts(jacobian, forces, params.min_thrust_z, params.max_thrust),
                                      expected)


@pytest.mark.parametrize("count", [4, 6])
def test_within_the_limits_the_forces_are_reproduced_and_the_hover_load_is_even(count):
    """At a symmetric hover every drone carries the same share: the closed-form equilibrium of the vertical forces,
    sum t_z = total weight, t_z equal by symmetry; and J^T t = f to rounding."""
    params, model, q = _hover(count)
    forces = model.generalized_forces(q, np.zeros(6 + count), np.zeros(6 + count))
    thrusts = allocate_thrusts(model.jacobian(q), forces, params.min_thrust_z, params.max_thrust).reshape(count, 3)
    np.testing.assert_allclose(model.jacobian(q).T @ thrusts.ravel(), forces, atol=1e-9)
    np.testing.assert_allclose(thrusts[:, 2], params.total_mass * params.gravity / count, rtol=1e-9)
    lengths = np.linalg.norm(thrusts, axis=1)
    np.testing.assert_allclose(lengths, lengths[0], rtol=1e-9)


@pytest.mark.parametrize("count", [4, 6])
def test_the_reweighting_lowers_the_peak_below_the_least_norm(count, rng):
    """An asymmetric demand: the allocation's largest thrust is no larger than the plain least norm's."""
    params, model, q = _hover(count)
    q[6:] += rng.uniform(-0.3, 0.3, size=count)
    jacobian = model.jacobian(q)
    forces = model.generalized_forces(q, np.zeros(6 + count), rng.normal(scale=2.0, size=6 + count))
    least_norm = np.linalg.lstsq(jacobian.T, forces, rcond=None)[0].reshape(count, 3)
    thrusts = allocate_thrusts(jacobian, forces, params.min_thrust_z, params.max_thrust).reshape(count, 3)
    np.testing.assert_allclose(jacobian.T @ thrusts.ravel(), forces, atol=1e-9)
    assert np.linalg.norm(thrusts, axis=1).max() <= np.linalg.norm(least_norm, axis=1).max() + 1e-9


def test_a_limit_the_balance_breaks_is_met_by_the_internal_forces():
    """Four drones, a cap just above the balanced load, one drone's min_thrust_z raised: the projections find
    thrusts within every limit that still give f exactly."""
    params, model, q = _hover(4)
    q[6:] = [-0.3, -0.9, -0.5, -0.7]
    jacobian = model.jacobian(q)
    forces = model.generalized_forces(q, np.zeros(10), np.zeros(10))
    free = allocate_thrusts(jacobian, forces, 1.0, 1e4).reshape(4, 3)
    cap = np.linalg.norm(free, axis=1).max() * 0.98   # the balanced peak is over the cap
    thrusts = allocate_thrusts(jacobian, forces, 1.0, cap).reshape(4, 3)
    assert np.linalg.norm(thrusts, axis=1).max() <= cap + 1e-6 and thrusts[:, 2].min() >= 1.0 - 1e-6
    np.testing.assert_allclose(jacobian.T @ thrusts.ravel(), forces, atol=1e-6)


@pytest.mark.parametrize("count", [4, 6])
def test_outside_the_limits_it_saturates_gracefully(count):
    """A cap below the weight's share: no allocation exists; the result is finite, on J^T t = f (the saturation
    downstream cuts it drone by drone), and NaN inputs give NaN (which the plant refuses), never an exception."""
    params, model, q = _hover(count)
    jacobian = model.jacobian(q)
    forces = model.generalized_forces(q, np.zeros(6 + count), np.zeros(6 + count))
    cap = 0.5 * params.total_mass * params.gravity / count
    thrusts = allocate_thrusts(jacobian, forces, params.min_thrust_z, cap)
    assert np.all(np.isfinite(thrusts))
    np.testing.assert_allclose(jacobian.T @ thrusts, forces, atol=1e-6)
    bad = forces.copy()
    bad[0] = np.nan
    assert np.all(np.isnan(allocate_thrusts(jacobian, bad, params.min_thrust_z, cap)))
