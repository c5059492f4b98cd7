"""Microseconds per call of the plant's hot paths (fpr_sim.plant.plant), median of several batches.

Run in the built workspace (`make bench`, or `python benchmarks/bench_plant.py` with fpr_sim
and fpr_control importable). The state is a flying configuration of the paper's robot
(legs at -pi/4, tilted drones, non-zero rates) and the inputs are near hover.
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.parameters import RobotParameters
from fpr_sim.plant.noise import MeasurementNoise
from fpr_sim.plant.plant import Plant
from fpr_sim.plant.scene import Scene

from _timing import per_call_us, timing_arguments


def main() -> None:
    args = timing_arguments(__doc__)

    params = RobotParameters()
    plant = Plant(params)
    rng = np.random.default_rng(0)
    q = np.zeros(18)
    q[:3] = (0.1, -0.2, 1.0)
    q[3:6] = (0.05, -0.03, 0.2)
    q[6:9] = -math.pi / 4
    q[9:] = rng.uniform(-0.25, 0.25, 9)
    qdot = rng.normal(size=18) * 0.2
    u1 = np.full(3, 25.0)
    tau = rng.normal(size=(3, 3)) * 0.01
    state = plant.to_internal(q, qdot)
    out = state.copy()
    noise = MeasurementNoise(params, seed=0)

    # The same state with a tool pressed on the scene: a sphere 1 mm into a wall, a peg 2 cm down a hole.
    law = {"stiffness": 2e4, "damping": 2e3, "exponent": 1.0, "friction": 0.3, "friction_velocity": 1e-3}
    probe_params = params.replace(tool_geometry="sphere", tool_tip_position=(0.25, 0.0, -0.1), tool_radius=0.01)
    truth = plant.ground_truth(state)
    probe = truth.platform_position + truth.platform_rotation @ np.array(probe_params.tool_tip_position)
    probe_plant = Plant(probe_params, Scene.from_dict({"contact": law, "planes": [
        {"point": (probe + [0.009, 0.0, 0.0]).tolist(), "normal": [-1.0, 0.0, 0.0]}]}))
    peg_params = params.replace(tool_geometry="peg", tool_tip_position=(0.0, 0.0, -0.15),
                                tool_tip_orientation=(math.pi, 0.0, 0.0), tool_radius=0.01, tool_length=0.1)
    peg = truth.platform_position + truth.platform_rotation @ np.array(peg_params.tool_tip_position)
    peg_plant = Plant(peg_params, Scene.from_dict({"contact": law, "holes": [
        {"entry": (peg + [0.0, 0.0, 0.02]).tolist(), "axis": [0.0, 0.0, 1.0], "radius": 0.0105, "depth": 0.05,
         "chamfer": 0.002, "block_size": [0.2, 0.1]}]}))
    assert probe_plant.contact_wrench_at(state).any() and peg_plant.contact_wrench_at(state).any()

    cases = [
        ("forward_dynamics(q, qdot, u1, tau)   paper coordinates, no drag",
         lambda: plant.forward_dynamics(q, qdot, u1, tau)),
        ("forward_dynamics(..., drag=True)     paper coordinates",
         lambda: plant.forward_dynamics(q, qdot, u1, tau, drag=True)),
        ("step(state, u1, tau, out=state)      one RK4 step, internal, drag",
         lambda: plant.step(state, u1, tau, out=out)),
        ("step(..., drag=False)                one RK4 step, internal, no drag",
         lambda: plant.step(state, u1, tau, drag=False, out=out)),
        ("step(...), a sphere tool on a wall   one RK4 step, internal, drag, contact",
         lambda: probe_plant.step(state, u1, tau, out=out)),
        ("step(...), a peg in a hole           one RK4 step, internal, drag, contact",
         lambda: peg_plant.step(state, u1, tau, out=out)),
        ("to_paper(state)                      internal -> paper (q, qdot)",
         lambda: plant.to_paper(state)),
        ("to_internal(q, qdot)                 paper -> internal",
         lambda: plant.to_internal(q, qdot)),
        ("ground_truth(state)                  poses, velocities, paper coordinates",
         lambda: plant.ground_truth(state)),
        ("MeasurementNoise.apply(q, qdot)      noisy copies",
         lambda: noise.apply(q, qdot)),
    ]
    print(f"fpr_sim plant benchmark: {args.batches} batches x {args.calls} calls, median (min) us per call")
    results = {}
    for name, function in cases:
        median, best = per_call_us(function, args.calls, args.batches)
        results[name] = median
        print(f"  {name:72s} {median:8.1f} ({best:.1f})")
    step = results["step(state, u1, tau, out=state)      one RK4 step, internal, drag"]
    convert = results["to_paper(state)                      internal -> paper (q, qdot)"]
    budget = 1e6 * params.dt
    print(f"  plant share of a {budget:.0f} us control period (RK4 step with drag + to_paper): "
          f"{step + convert:.1f} us, i.e. {budget / (step + convert):.0f}x faster than real time on its own")


if __name__ == "__main__":
    main()
