"""Thrust allocation, eq. (26): the drones' world thrusts t (3N,) that produce the generalised forces J^T t = f.

With N = 3 drones J (9 x 9) is square and t = J^-T f is the only solution (`solve_thrusts`, the paper's). With N > 3
J is 3N x (6 + N): 3N thrust components for 6 + N forces leave 2N - 6 internal forces free (the drones pulling
against each other through the platform). `allocate_thrusts` spends that freedom on the load, within the limits of
each drone (`drone.min_thrust_z` <= t_z, |t| <= `drone.max_thrust`, as `thrust_mapping` saturates):

1. the least-norm solution t = J (J^T J)^-1 f, then three reweighted least-norm steps
   t = W^-1 J (J^T W^-1 J)^-1 f with W = diag(|t_i|^2) from the step before (iteratively reweighted least squares
   towards the least 4-norm of the drones' thrust lengths: it lowers the largest thrust and evens out the load,
   which the plain least norm, balancing squares, does less well);
2. if some drone is outside its limits, alternating projections between the drones' feasible sets (raise t_z to
   min_thrust_z, shorten to max_thrust) and the plane J^T t = f (t -= J (J^T J)^-1 (J^T t - f)); convex sets, so
   the iteration reaches a point of both when they meet. It stops at the first iterate within every limit, which
   then gives f exactly; when the limits make f unreachable it ends on the plane after `PROJECTION_STEPS` and the
   thrust mapping's saturation cuts what is left, drone by drone, as it does at N = 3.

Why closed form and not a QP: a QP (minimise the largest thrust under the limits, exactly) would need a solver
called from Python at every step, and the closed loop is one compiled call with no Python between steps
(`fpr_sim.loop.closed_loop`). Measured by `benchmarks/bench_allocation.py` against SciPy's SLSQP on the exact
min-max problem (the solver at hand in the environment; medians on the shared 2-core VM): the closed form takes
22-47 us a call at N = 4 and 6 (2 us at N = 3), SLSQP 2.5 ms at a hover and 20-800 ms for a random demand, far
beyond the 1 ms budget of the 1 kHz loop; the closed form's peak thrust is the solver's at a hover and within
3.5 % of it for the random demands (29.7 N against 28.8 N at N = 4, 30.9 N against 30.0 N at N = 6).
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import kernel

REWEIGHTING_STEPS = 3
PROJECTION_STEPS = 50
_LIMIT_TOLERANCE = 1e-6   # N: a thrust within this of a limit is within it (the projections aim this far inside)


@kernel
def solve_thrusts(jacobian, generalized):
    """t^d = J^-T (M nu_1 + c), eq. (26), from J and the generalized forces; stacked world thrusts (9,).

    Near a singularity J^-T grows without bound; an exactly singular J falls back to the
    least-squares thrust, and the thrust saturation downstream bounds the rest.
    """
    if not (np.all(np.isfinite(jacobian)) and np.all(np.isfinite(generalized))):
        return np.full(generalized.shape[0], np.nan)   # as numpy's solve would give; the plant refuses it
    transposed = np.ascontiguousarray(jacobian.T)
    solved = True
    try:
        thrusts = np.linalg.solve(transposed, generalized)
    except Exception:  # numba raises LinAlgError for an exactly singular J
        solved = False
        thrusts = np.empty(0)
    if not solved:  # numpy's default cut-off, machine epsilon times the size
        thrusts = np.linalg.lstsq(transposed, generalized, rcond=np.finfo(np.float64).eps * transposed.shape[0])[0]
    return thrusts


@kernel
def _weighted_least_norm(jacobian, generalized, weights):
    """t = W^-1 J (J^T W^-1 J)^-1 f with W = diag(weights per drone, each repeated over x, y, z); NaN if singular."""
    scaled = jacobian.copy()
    for row in range(jacobian.shape[0]):
        scaled[row] /= weights[row // 3]
    gram = np.ascontiguousarray(jacobian.T) @ scaled
    try:
        multipliers = np.linalg.solve(gram, generalized)
    except Exception:  # an exactly singular J (a singular configuration): no allocation
        return np.full(jacobian.shape[0], np.nan)
    return scaled @ multipliers


@kernel
def _within_limits(thrusts, min_thrust_z, max_thrust) -> bool:
    for i in range(thrusts.shape[0] // 3):
        x, y, z = thrusts[3 * i], thrusts[3 * i + 1], thrusts[3 * i + 2]
        if z < min_thrust_z - _LIMIT_TOLERANCE or math.sqrt(x * x + y * y + z * z) > max_thrust + _LIMIT_TOLERANCE:
            return False
    return True


@kernel
def _project_on_limits(thrusts, min_thrust_z, max_thrust):
    """Each drone's thrust moved into its feasible set, in place (raise t_z, then shorten; thrust_mapping's order)."""
    for i in range(thrusts.shape[0] // 3):
        thrust = thrusts[3 * i:3 * i + 3]
        thrust[2] = max(thrust[2], min_thrust_z)
        norm = math.sqrt(thrust[0] ** 2 + thrust[1] ** 2 + thrust[2] ** 2)
        if norm > max_thrust:
            thrust *= max_thrust / norm


@kernel
def _balanced_thrusts(jacobian, generalized):
    """Step 1 of the module docstring: least norm, then reweighted towards the least 4-norm of the thrust lengths."""
    drones = jacobian.shape[0] // 3
    weights = np.ones(drones)
    thrusts = _weighted_least_norm(jacobian, generalized, weights)
    for _ in range(REWEIGHTING_STEPS):
        scale = 0.0
        for i in range(drones):
            weights[i] = thrusts[3 * i] ** 2 + thrusts[3 * i + 1] ** 2 + thrusts[3 * i + 2] ** 2
            scale = max(scale, weights[i])
        if not scale > 0.0:   # zero forces (or NaN): the least norm stands
            break
        for i in range(drones):
            weights[i] = max(weights[i] / scale, 1e-6)   # a drone asked for nothing keeps a finite weight
        thrusts = _weighted_least_norm(jacobian, generalized, weights)
    return thrusts


@kernel
def allocate_thrusts(jacobian, generalized, min_thrust_z, max_thrust):
    """World thrusts t (3N,) with J^T t = f for J (3N x (6 + N)) and f (6 + N,); the module docstring.

    N = 3: `solve_thrusts`, bit for bit (the limits are the thrust mapping's to apply)."""
    if jacobian.shape[0] == jacobian.shape[1]:
        return solve_thrusts(jacobian, generalized)
    if not (np.all(np.isfinite(jacobian)) and np.all(np.isfinite(generalized))):
        return np.full(jacobian.shape[0], np.nan)
    thrusts = _balanced_thrusts(jacobian, generalized)
    if not np.all(np.isfinite(thrusts)) or _within_limits(thrusts, min_thrust_z, max_thrust):
        return thrusts
    ones = np.ones(jacobian.shape[0] // 3)
    for _ in range(PROJECTION_STEPS):
        _project_on_limits(thrusts, min_thrust_z + _LIMIT_TOLERANCE, max_thrust - _LIMIT_TOLERANCE)
        residual = np.ascontiguousarray(jacobian.T) @ thrusts - generalized
        thrusts -= _weighted_least_norm(jacobian, residual, ones)
        if _within_limits(thrusts, min_thrust_z, max_thrust):
            break
    return thrusts
