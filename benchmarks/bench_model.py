"""Microseconds per call of the controller's reduced model (eq. 22) and control laws, median of several batches."""
from __future__ import annotations


import numpy as np

from fpr_control.controllers.attitude_controller import AttitudeController
from fpr_control.common.config_files import config_path
from fpr_control.maths.kinematics import singularity_measure
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.passive_controller import PassiveController, thrust_for_acceleration
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.trajectory import Mission

from _timing import per_call_us, timing_arguments


def main() -> None:
    args = timing_arguments(__doc__)
    params = RobotParameters()
    model = ReducedModel(params)
    q = np.array([0.1, -0.2, 0.3, 0.05, -0.04, 0.2, -0.7, -0.9, -0.8])
    q_dot = np.linspace(-0.3, 0.3, 9)
    acceleration = np.linspace(0.2, -0.2, 9)
    jacobian = np.empty((9, 9))
    mission = Mission.from_yaml(config_path("mission_paper.yaml"))
    passive = PassiveController(params, mission)
    attitude = AttitudeController(params)
    state = np.concatenate([q, np.full(9, 0.1)])
    rates = np.concatenate([q_dot, np.zeros(9)])
    setpoint = passive.update(1.0, state, rates)
    eta, eta_dot = np.full((3, 3), 0.1), np.zeros((3, 3))
    cases = {
        "reduced model M, c, J (computeAllTerms + frame Jacobians)": lambda: model.dynamics(q, q_dot),
        "J only (eq. 10)": lambda: model.jacobian(q, out=jacobian),
        "M nu + c by RNEA": lambda: model.generalized_forces(q, q_dot, acceleration),
        "t^d = J^-T (M nu + c), eq. (26)": lambda: thrust_for_acceleration(model, jacobian, q, q_dot, acceleration),
        "|det A| (eqs. 8-9)": lambda: singularity_measure(q[6:9], params),
        "mission reference at t (order 2)": lambda: mission.evaluate(7.3, order=2),
        "passive controller step (eqs. 24-33)": lambda: passive.update(7.3, state, rates),
        "attitude controller step, 3 drones (eqs. 30, 34-41)": lambda: attitude.update(
            eta, eta_dot, setpoint.thrust_world, setpoint.eta, setpoint.eta_dot, setpoint.eta_ddot),
    }
    print(f"{'call':<55} {'median us':>10} {'min us':>8}")
    for name, function in cases.items():
        median, best = per_call_us(function, args.calls, args.batches)
        print(f"{name:<55} {median:10.1f} {best:8.1f}")


if __name__ == "__main__":
    main()
