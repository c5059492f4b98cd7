"""The whole stack as nodes of one process on one executor: the fastest lockstep configuration on a small machine.

The nodes are the same classes as the separate processes' (simulator, passive controller, three
attitude controllers), constructed with their namespaces and parameter overrides and spun by
one EventsExecutor, so messages stay in the process's DDS participant and no process switch sits
between two hops. `fpr_stack` (`fpr-launch --layout single`) is that process as an executable,
configured like any ROS process of several nodes: a parameter file with a section per node.
"""
from __future__ import annotations

import time
from typing import Callable

import rclpy
from rclpy.parameter import Parameter

from fpr_control.attitude_controller_node import AttitudeControllerNode
from fpr_control.parameters import RobotParameters
from fpr_control.passive_controller_node import PassiveControllerNode
from fpr_control.ros_interface import make_executor
from fpr_sim.simulator_node import SimulatorNode


def build_nodes(simulator_parameters: dict | None = None, passive_parameters: dict | None = None) -> list:
    """The five nodes; parameters as {name: value} overrides on top of the params files given to rclpy.init."""
    def overrides(values: dict | None) -> list[Parameter]:
        return [Parameter(name, value=value) for name, value in (values or {}).items()]

    nodes = [PassiveControllerNode(parameter_overrides=overrides(passive_parameters or {}))]
    nodes += [AttitudeControllerNode(namespace=f"/drone{index}",
                                     parameter_overrides=[Parameter("drone_index", value=index)])
              for index in (1, 2, 3)]
    nodes.append(SimulatorNode(parameter_overrides=overrides(simulator_parameters)))
    return nodes


def run(params_file: str, steps: int, seed: int = 0, mission_file: str = "", timeout_s: float = 600.0,
        on_progress: Callable[[int, float], None] | None = None) -> tuple[int, float]:
    """Run `steps` lockstep steps; returns (steps done, wall seconds). rclpy is initialised and shut down here."""
    rclpy.init(args=["--ros-args", "--params-file", params_file, "--log-level", "warn"])
    try:
        simulator_parameters = {"max_steps": int(steps), "seed": int(seed)}
        if mission_file:
            simulator_parameters["mission_file"] = mission_file
        nodes = build_nodes(simulator_parameters, {"mission_file": mission_file} if mission_file else {})
        simulator = nodes[-1]
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        while not simulator.started:
            executor.spin_once(timeout_sec=0.05)
        start = last = time.monotonic()
        while simulator.step < steps and time.monotonic() - start < timeout_s:
            executor.spin_once(timeout_sec=0.1)
            if on_progress and time.monotonic() - last > 1.0:
                last = time.monotonic()
                on_progress(simulator.step, last - start)
        wall = time.monotonic() - start
        done = simulator.step
        for node in nodes:
            node.destroy_node()
        return done, wall
    finally:
        rclpy.try_shutdown()


def main_stack(args=None) -> int:
    """`fpr_stack`: the simulator, the passive controller and the three attitude controllers in this process."""
    from fpr_control.parameters import ParameterError
    from fpr_control.ros_interface import run_nodes
    from fpr_control.trajectory import MissionError

    return run_nodes(build_nodes, "fpr_stack", (ParameterError, MissionError, FileNotFoundError), args)


def main(argv: list[str] | None = None) -> int:
    """`python -m fpr_bringup.single_process`: run the stack in one process and print its real-time factor."""
    import argparse

    from fpr_control.config_files import config_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="lockstep steps to run (default 5000)")
    parser.add_argument("--seed", type=int, default=0, help="measurement-noise seed (default 0)")
    parser.add_argument("--mission", default="", help="mission YAML (default: the shipped paper mission)")
    parser.add_argument("--params", default="", help="ROS 2 parameter file (default: the shipped params.yaml)")
    args = parser.parse_args(argv)
    params_file = args.params or str(config_path("params.yaml"))
    dt = RobotParameters.from_yaml(params_file).dt
    done, wall = run(params_file, args.steps, args.seed, args.mission,
                     on_progress=lambda step, seconds: print(f"\r  step {step}, real-time factor "
                                                             f"{step * dt / seconds:.2f}", end="", flush=True))
    print(f"\n{done} steps in {wall:.1f} s: real-time factor {done * dt / wall:.2f}")
    return 0 if done >= args.steps else 1


if __name__ == "__main__":
    raise SystemExit(main())
