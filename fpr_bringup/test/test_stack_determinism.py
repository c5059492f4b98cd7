"""The multi-process lockstep stack and the in-process loop, same mission and seed, end in the same state.

Any difference is a plumbing bug: a dropped, stale or reordered message, or a node acting on
something else than the state of its step.
"""
import io
import time

import numpy as np
import yaml
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import ClosedLoop

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STEPS = 1200
SEED = 5
WALL_OFFSET = (-0.45, 0.0, 0.0)   # the shipped wall at x = 0.30: the probe, 0.26 ahead, meets it at x = 0.04


def run_ros_stack(steps: int, seed: int, mission_file: str, plant_params: str = "", scene: str = "",
                  params_file: str | tuple[str, ...] | None = None, wrenches: list | None = None,
                  scenes: list | None = None, estimates: list | None = None,
                  estimate_publishers: list | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """The final (q, q_dot) of a lockstep stack run and its log; `wrenches`, `scenes` and `estimates` collect the
    contact wrench, the (latched) scene markers and the controller's contact wrench estimate;
    `estimate_publishers` the number of the estimate's publishers the graph showed while the run went on."""
    import rclpy
    from fpr_msgs.msg import RobotState
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions
    from fpr_control.interface.ros_interface import (CONTACT_ESTIMATE_TOPIC, CONTACT_WRENCH_TOPIC, LATCHED_QOS,
                                                     SCENE_MARKERS_TOPIC, TELEMETRY_QOS, TRUTH_TOPIC)

    rclpy.init()
    node = Node("determinism_probe")
    final: dict[str, RobotState] = {}
    seen = [-1]

    def on_truth(message: RobotState) -> None:
        seen[0] = max(seen[0], message.step)
        if message.step == steps:
            final["state"] = message

    node.create_subscription(RobotState, TRUTH_TOPIC, on_truth, TELEMETRY_QOS)  # reliable: the last step is one message
    if wrenches is not None:
        node.create_subscription(WrenchStamped, CONTACT_WRENCH_TOPIC, wrenches.append, 100)
    if scenes is not None:
        node.create_subscription(MarkerArray, SCENE_MARKERS_TOPIC, scenes.append, LATCHED_QOS)
    if estimates is not None:
        node.create_subscription(WrenchStamped, CONTACT_ESTIMATE_TOPIC, estimates.append, 100)
    log = io.StringIO()
    try:
        nodes = StackOptions(mission=mission_file, seed=seed, max_steps=steps, log_level="info",
                             plant_params=plant_params, scene=scene).nodes(params_file)
        # The simulator starts once this probe reads the truth: at real time the 1200 steps can be over before a
        # late-matching probe sees any of them.
        nodes = [spec if spec.label != "simulator" else
                 type(spec)(**{**spec.__dict__, "parameters": spec.parameters + (("min_truth_subscribers", 1),)})
                 for spec in nodes]
        with Stack(nodes, output=log, announce=log, monitor=False) as stack:
            deadline = time.monotonic() + 240.0
            while "state" not in final and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
                if estimate_publishers is not None and seen[0] > 0:   # lockstep: the controller answered, it is up
                    estimate_publishers.append(node.count_publishers(CONTACT_ESTIMATE_TOPIC))
                assert not stack.check(), f"a node died: {stack.dead}\n{log.getvalue()[-3000:]}"
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    assert "state" in final, f"step {steps} never came (last seen: {seen[0]})\n{log.getvalue()[-3000:]}"
    return np.array(final["state"].q), np.array(final["state"].q_dot), log.getvalue()


def test_lockstep_stack_matches_the_in_process_loop_to_1e9():
    """(Without a tool, the controller has no contact wrench estimate to publish: no publisher, no message.)"""
    mission_file = str(config_path("mission_short.yaml"))
    estimates: list = []
    publishers: list = []
    ros_q, ros_q_dot, _ = run_ros_stack(STEPS, SEED, mission_file, estimates=estimates, estimate_publishers=publishers)
    assert estimates == [] and publishers and set(publishers) == {0}, (len(estimates), set(publishers))
    loop = ClosedLoop(RobotParameters.from_yaml(config_path("params.yaml")), Mission.from_yaml(mission_file),
                      seed=SEED)
    for _ in range(STEPS):
        loop.step()
    q, q_dot = loop.coordinates()
    assert np.abs(ros_q - q).max() < 1e-9, np.abs(ros_q - q)
    assert np.abs(ros_q_dot - q_dot).max() < 1e-9, np.abs(ros_q_dot - q_dot)
    assert np.abs(q[:9] - loop.mission.start).max() > 1e-3  # the robot did move: the test compares a motion


def test_with_a_plant_that_differs_from_the_model_the_stack_still_matches_the_in_process_loop(tmp_path):
    """The simulator's plant_params_file is the in-process plant override; the observers learn the same in both."""
    override = tmp_path / "world.yaml"
    override.write_text("platform:\n  mass: 1.2\ndrone:\n  joint_offset: [0.01, 0.0, 0.005]\n")
    mission_file = str(config_path("mission_short.yaml"))
    # the empty scene too: it changes nothing, the in-process loop has no scene
    ros_q, ros_q_dot, _ = run_ros_stack(STEPS, SEED, mission_file, plant_params=str(override), scene="empty")
    loop = ClosedLoop(RobotParameters.from_yaml(config_path("params.yaml")), Mission.from_yaml(mission_file),
                      seed=SEED, plant_overrides={"platform.mass": 1.2, "drone.joint_offset": [0.01, 0.0, 0.005]})
    for _ in range(STEPS):
        loop.step()
    q, q_dot = loop.coordinates()
    assert np.abs(ros_q - q).max() < 1e-9 and np.abs(ros_q_dot - q_dot).max() < 1e-9, np.abs(ros_q - q)
    assert np.abs(loop.passive.setpoints.disturbance).max() > 0.1   # the observers did learn a different world


def test_with_the_true_world_of_a_real_robot_the_stack_still_matches_the_in_process_loop(tmp_path):
    """Rotor lag and gains, sensing at its own rates with latency, drops and outliers, and turbulent wind: the
    simulator node applies them as the in-process loop does, step for step."""
    world = {
        "actuator.time_constant": [0.03, 0.025, 0.035],
        "actuator.thrust_gain": [1.02, 0.98, 1.0],
        "sensing.latency_s": 0.005,
        "sensing.rate_hz": 120.0,
        "sensing.drone_latency_s": 0.002,
        "sensing.drone_rate_hz": 250.0,
        "sensing.drop_probability": 0.02,
        "sensing.outlier_probability": 0.01,
        "sensing.outlier_size": 0.002,
        "wind.velocity": [1.0, 0.5, 0.0],
        "wind.turbulence_intensity": [0.2, 0.2, 0.1],
    }
    override = tmp_path / "world.yaml"
    nested: dict = {}
    for key, value in world.items():
        group, name = key.split(".")
        nested.setdefault(group, {})[name] = value
    override.write_text(yaml.safe_dump(nested))
    mission_file = str(config_path("mission_short.yaml"))
    ros_q, ros_q_dot, _ = run_ros_stack(STEPS, SEED, mission_file, plant_params=str(override))
    loop = ClosedLoop(RobotParameters.from_yaml(config_path("params.yaml")), Mission.from_yaml(mission_file),
                      seed=SEED, plant_overrides=world)
    for _ in range(STEPS):
        loop.step()
    q, q_dot = loop.coordinates()
    assert np.abs(ros_q - q).max() < 1e-9 and np.abs(ros_q_dot - q_dot).max() < 1e-9, np.abs(ros_q - q)
    counts = loop.sensing.counts()
    assert counts["platform and legs"]["dropped"] > 0 and counts["platform and legs"]["outliers"] > 0, counts


def test_with_the_wall_and_the_probe_the_stack_matches_the_in_process_loop_and_publishes_its_wrench(tmp_path):
    """The shipped wall, moved by a plant override onto the short mission's path, and the probe tool: the stack ends
    where the in-process loop does, and every contact wrench it publishes (the tool frame's axes at step k) is the
    in-process RunRecord's row k, turned into the tool frame here; so is every contact wrench estimate the controller
    publishes (its RunRecord.contact_estimate row k, turned by the measured attitude: the truth plus the noise)."""
    from fpr_control.interface.wrench_messages import wrench_vector
    from fpr_control.maths.rotations import bryant_rotation
    from fpr_sim.loop.report import RunRecord
    from fpr_sim.plant.noise import MeasurementNoise
    from fpr_sim.plant.scene import load_scene

    # the probe laid over the shared file, as `fpr-launch --params params.yaml --params tool_probe.yaml` does
    params_files = (str(config_path("params.yaml")), str(config_path("tool_probe.yaml")))
    override = tmp_path / "world.yaml"
    override.write_text(f"scene:\n  offset: {list(WALL_OFFSET)}\n")
    mission_file = str(config_path("mission_short.yaml"))
    wrenches: list = []
    scenes: list = []
    estimates: list = []
    publishers: list = []
    ros_q, ros_q_dot, _ = run_ros_stack(STEPS, SEED, mission_file, plant_params=str(override), scene="wall",
                                        params_file=params_files, wrenches=wrenches, scenes=scenes,
                                        estimates=estimates, estimate_publishers=publishers)
    # the true, moved wall, once: its face at x = 0.75 - 0.45, the slab beyond it
    assert len(scenes) == 1 and [m.ns for m in scenes[0].markers] == ["", "scene_planes"]
    wall = scenes[0].markers[1].pose.position
    assert abs(wall.x - (0.30 + 0.5 * scenes[0].markers[1].scale.z)) < 1e-12 and wall.y == wall.z == 0.0
    params = RobotParameters.from_yaml(*params_files)
    assert params.tool_geometry == "sphere"
    loop = ClosedLoop(params, Mission.from_yaml(mission_file), seed=SEED, scene=load_scene("wall"),
                      plant_overrides={"scene.offset": list(WALL_OFFSET)})
    record = RunRecord.allocate(STEPS)
    for _ in range(STEPS):
        loop.step(record)
    q, q_dot = loop.coordinates()
    assert np.abs(ros_q - q).max() < 1e-9 and np.abs(ros_q_dot - q_dot).max() < 1e-9, np.abs(ros_q - q)
    in_contact = np.flatnonzero(record.contact_wrench[:, :3].any(axis=1))
    assert in_contact.size > 200, in_contact.size   # the probe did push on the wall
    steps = [round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * params.control_rate_hz) for m in wrenches]
    # every truth_every_steps from the first step taken (a reader that fell behind may have lost a few)
    assert steps == sorted(set(steps)) and set(steps) <= set(range(0, STEPS, 10)) and len(steps) >= 0.9 * STEPS / 10
    tip = bryant_rotation(np.asarray(params.tool_tip_orientation))
    for step, message in zip(steps, wrenches):
        assert message.header.frame_id == "tool"
        rotation = bryant_rotation(record.coordinates[step, 3:6]) @ tip   # tool -> world at step k
        wrench = record.contact_wrench[step]
        expected = np.concatenate([rotation.T @ wrench[:3], rotation.T @ wrench[3:]])
        assert np.abs(wrench_vector(message) - expected).max() < 1e-9, (step, wrench_vector(message), expected)
    assert np.abs([wrench_vector(m)[0] for m in wrenches]).max() > 0.5
    assert max(publishers) == 1   # seen (the probe's view of the graph may lag at first), and only one
    draws = MeasurementNoise(params, SEED)   # the in-process loop's draws, the same seed
    noise = np.array([draws.sample()[0] for _ in range(STEPS)])
    steps = [round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * params.control_rate_hz) for m in estimates]
    assert steps == sorted(set(steps)) and set(steps) <= set(range(0, STEPS, 10)) and len(steps) >= 0.9 * STEPS / 10
    for step, message in zip(steps, estimates):
        assert message.header.frame_id == "tool"
        rotation = bryant_rotation(record.coordinates[step, 3:6] + noise[step, 3:6]) @ tip   # at the measured state
        wrench = record.contact_estimate[step]
        expected = np.concatenate([rotation.T @ wrench[:3], rotation.T @ wrench[3:]])
        assert np.abs(wrench_vector(message) - expected).max() < 1e-9, (step, wrench_vector(message), expected)
    assert np.abs([wrench_vector(m)[0] for m in estimates]).max() > 0.5   # the controller felt the wall
