"""In-process closed loop at 1 kHz (plant + noise + controllers, no ROS): real-time factor and microseconds per part.

The real-time factor is that of `ClosedLoop.run`, the compiled loop; the parts are timed on the
objects' public methods called one by one from Python, as the ROS nodes call them (`composed_steps`
here), so they include each call's Python overhead.
"""
from __future__ import annotations

import argparse
import time

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.plant.scene import load_scene

PARTS = ("plant", "noise", "passive", "attitude")


def composed_steps(loop: ClosedLoop, steps: int) -> dict[str, float]:
    """`steps` control periods of `loop` by its objects' methods; seconds spent per part (plant: step and to_paper)."""
    spent = dict.fromkeys(PARTS, 0.0)
    clock = time.perf_counter
    plant, noise, passive, attitude, dt = loop.plant, loop.noise, loop.passive, loop.attitude, loop.params.dt
    for k in range(steps):
        t0 = clock()
        q, q_dot = plant.to_paper(loop.state)
        t1 = clock()
        measured_q, measured_rate = noise.apply(q, q_dot)
        t2 = clock()
        setpoint = passive.update(k * dt, measured_q, measured_rate)
        t3 = clock()
        thrust, torque = attitude.update_stacked(measured_q[9:].reshape(3, 3), measured_rate[9:].reshape(3, 3),
                                                 setpoint.buffer)
        t4 = clock()
        plant.step(loop.state, thrust, torque, drag=loop.drag, out=loop.state)
        t5 = clock()
        spent["plant"] += (t1 - t0) + (t5 - t4)
        spent["noise"] += t2 - t1
        spent["passive"] += t3 - t2
        spent["attitude"] += t4 - t3
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    parser.add_argument("--runs", type=int, default=3, help="runs; the best is reported with the median")
    parser.add_argument("--scene", default=None, help="a scene for the plant, e.g. wall (with --tool tool_probe.yaml)")
    parser.add_argument("--tool", default=None, help="a partial parameter file laid over params.yaml, e.g. "
                                                     "tool_probe.yaml")
    args = parser.parse_args()
    params = RobotParameters.from_yaml(config_path("params.yaml"), *([config_path(args.tool)] if args.tool else []))
    scene = load_scene(args.scene) if args.scene else None
    mission = Mission.from_yaml(config_path("mission_paper.yaml"))
    factors, parts = [], []
    steps = int(round(min(args.duration, 3.0) / params.dt))
    for _ in range(args.runs):
        _, factor = ClosedLoop(params, mission, seed=0, scene=scene).run(args.duration)
        factors.append(factor)
        parts.append(composed_steps(ClosedLoop(params, mission, seed=0, scene=scene), steps))
    factors.sort()
    print(f"real-time factor of ClosedLoop.run at {params.control_rate_hz:g} Hz over {args.duration:g} s: median "
          f"{factors[len(factors) // 2]:.1f}, best {factors[-1]:.1f} ({args.runs} runs), "
          f"{1e6 / params.control_rate_hz / factors[len(factors) // 2]:.1f} us per step (median)")
    print("the objects called one by one from Python, as the nodes call them:")
    best = min(parts, key=lambda spent: sum(spent.values()))
    for name in PARTS:
        print(f"  {name:<9} {best[name] / steps * 1e6:7.1f} us/step")
    print(f"  {'total':<9} {sum(best.values()) / steps * 1e6:7.1f} us/step "
          f"(plant includes the conversion to paper coordinates)")


if __name__ == "__main__":
    main()
