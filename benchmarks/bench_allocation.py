"""Thrust allocation per step: the closed form (fpr_control.controllers.thrust_allocation) against SciPy's SLSQP on
the exact min-max problem, microseconds per call (median of batches) and the peak thrust each reaches.

Paired on the same demands (N = 3, 4, 6; a hover and a random demand near it). SLSQP solves: minimise s subject to
J^T t = f, |t_i| <= s, t_iz >= min_thrust_z, |t_i| <= max_thrust; it is the solver the environment ships (no extra
package). Then the peak per-drone thrust of eq. (26)'s feedforward (nu_1 = q_p_ddot^d, no drag) along the paper
mission adapted to N (leg i follows the paper's leg ((i - 1) mod 3) + 1), the same platform, legs and drones.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.thrust_allocation import allocate_thrusts
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.trajectory import Mission

from _timing import per_call_us, timing_arguments


def _slsqp(jacobian, forces, low_z, cap, start):
    n = jacobian.shape[0] // 3

    def norms(x):
        return np.linalg.norm(x[:-1].reshape(n, 3), axis=1)

    constraints = [{"type": "eq", "fun": lambda x: jacobian.T @ x[:-1] - forces},
                   {"type": "ineq", "fun": lambda x: x[-1] - norms(x)},
                   {"type": "ineq", "fun": lambda x: x[:-1].reshape(n, 3)[:, 2] - low_z},
                   {"type": "ineq", "fun": lambda x: cap - norms(x)}]
    x0 = np.append(start, norms(np.append(start, 0.0)).max())
    return minimize(lambda x: x[-1], x0, constraints=constraints, method="SLSQP", options={"maxiter": 200}).x[:-1]


def main() -> None:
    args = timing_arguments(__doc__)
    rng = np.random.default_rng(0)
    print(f"{'N':>2} {'case':>7} {'closed form us':>15} {'SLSQP us':>10} {'peak closed':>12} {'peak SLSQP':>11}")
    for n in (3, 4, 6):
        params = RobotParameters().replace(drone_count=n)
        model = ReducedModel(params)
        q = np.concatenate([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.full(n, -0.6)])
        jacobian = model.jacobian(q)
        for case in ("hover", "random"):
            acceleration = np.zeros(6 + n) if case == "hover" else rng.normal(scale=1.5, size=6 + n)
            forces = model.generalized_forces(q, np.zeros(6 + n), acceleration)
            cap = params.max_thrust
            closed = allocate_thrusts(jacobian, forces, params.min_thrust_z, cap)
            closed_us = per_call_us(lambda: allocate_thrusts(jacobian, forces, params.min_thrust_z, cap),
                                    args.calls, args.batches)[0]
            if n == 3:
                solver, solver_us = closed, float("nan")   # square J: one solution, nothing to optimise
            else:
                solver = _slsqp(jacobian, forces, params.min_thrust_z, cap, closed)
                solver_us = per_call_us(lambda: _slsqp(jacobian, forces, params.min_thrust_z, cap, closed),
                                        max(args.calls // 100, 5), args.batches)[0]
            peak = [np.linalg.norm(t.reshape(n, 3), axis=1).max() for t in (closed, solver)]
            print(f"{n:>2} {case:>7} {closed_us:>15.2f} {solver_us:>10.0f} {peak[0]:>12.3f} {peak[1]:>11.3f}")


def mission_peaks(period: float = 0.01) -> None:
    """The largest |t_i| of the feedforward along the adapted paper mission, and its spread at that instant."""
    mission = Mission.from_yaml(config_path("mission_paper.yaml"))
    reference = mission.evaluate(np.arange(0.0, mission.duration, period), order=2)   # (3, n, 9)
    print(f"{'N':>2} {'peak |t_i| N':>13} {'mean |t_i| at hover N':>22}")
    for n in (3, 4, 6):
        params = RobotParameters().replace(drone_count=n)
        model = ReducedModel(params)
        columns = list(range(6)) + [6 + i % 3 for i in range(n)]
        adapted = reference[:, :, columns]
        peak = 0.0
        for q, q_dot, q_ddot in zip(*adapted):
            thrusts = allocate_thrusts(model.jacobian(q), model.generalized_forces(q, q_dot, q_ddot),
                                       params.min_thrust_z, params.max_thrust)
            peak = max(peak, np.linalg.norm(thrusts.reshape(n, 3), axis=1).max())
        start = adapted[0, 0]
        hover = allocate_thrusts(model.jacobian(start), model.generalized_forces(start, 0 * start, 0 * start),
                                 params.min_thrust_z, params.max_thrust)
        print(f"{n:>2} {peak:>13.3f} {np.linalg.norm(hover.reshape(n, 3), axis=1).mean():>22.3f}")


if __name__ == "__main__":
    main()
    mission_peaks()
