"""The viewer node draws the ground truth it reads, at its display rate, with the paths; bad input changes nothing."""
import time

import numpy as np
import pytest

from test_viewer import RecordingVisualizer, flying_configuration, paper_leg_tips

pytestmark = pytest.mark.ros


def test_the_viewer_node_draws_the_latest_ground_truth_and_the_flown_path(ros_context):
    import rclpy
    from fpr_msgs.msg import RobotState
    from nav_msgs.msg import Path
    from geometry_msgs.msg import PoseStamped
    from rclpy.parameter import Parameter

    from fpr_control.common.config_files import config_path
    from fpr_control.common.parameters import RobotParameters
    from fpr_control.interface.ros_interface import TELEMETRY_QOS, TRUTH_TOPIC
    from fpr_control.interface.scene_messages import DESIRED_PATH_TOPIC
    from fpr_sim.nodes.viewer_node import ViewerNode

    params = RobotParameters.from_yaml(config_path("params.yaml"))
    overrides = [Parameter(name, value=value) for name, value in params.to_flat().items()]
    visualizer = RecordingVisualizer()
    viewer = ViewerNode(visualizer, context=ros_context, parameter_overrides=[*overrides,
                                                                            Parameter("rate_hz", value=50.0)])
    source = rclpy.create_node("viewer_test_source", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(viewer)
    executor.add_node(source)
    try:
        truth = source.create_publisher(RobotState, TRUTH_TOPIC, TELEMETRY_QOS)
        desired = source.create_publisher(Path, DESIRED_PATH_TOPIC, 10)
        deadline = time.monotonic() + 20
        while truth.get_subscription_count() == 0 or desired.get_subscription_count() == 0:
            executor.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, "the viewer did not subscribe"
        q = flying_configuration()
        for step, height in enumerate((1.0, 1.05, 1.1)):
            message = RobotState(step=step)
            message.q = np.concatenate([[*q[:2], height], q[3:]])
            truth.publish(message)
        bad = RobotState(step=3)
        bad.q = np.full(18, np.nan)
        truth.publish(bad)
        path = Path(poses=[PoseStamped(), PoseStamped()])
        path.poses[1].pose.position.z = 2.0
        desired.publish(path)
        deadline = time.monotonic() + 10
        while (viewer.drawn_step < 2 or "fpr/path/desired" not in visualizer.store) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        assert viewer.drawn_step == 2   # the newest valid state; the NaN one was refused
        drawn = np.concatenate([[*q[:2], 1.1], q[3:]])
        tips = paper_leg_tips(params, drawn)
        for i in range(3):
            np.testing.assert_allclose(visualizer.store[f"fpr/drone{i + 1}"]["transform"][:3, 3], tips[i], atol=1e-9)
            assert f"fpr/thrust{i + 1}" not in visualizer.store   # no thrusts: they are on the critical path
        actual = visualizer.store["fpr/path/actual"]["object"]
        np.testing.assert_allclose(np.asarray(actual.geometry.position).T[:, 2], [1.0, 1.05, 1.1])
        desired_points = np.asarray(visualizer.store["fpr/path/desired"]["object"].geometry.position).T
        np.testing.assert_allclose(desired_points[:, 2], [0.0, 2.0])
    finally:
        executor.shutdown()
        viewer.destroy_node()
        source.destroy_node()


def test_the_viewer_node_draws_the_published_scene_and_the_contact_force_and_refuses_a_lying_peer(ros_context):
    """A latched scene published before the viewer starts is drawn; a malformed one and a wrench in another frame
    are refused (counted, warned) and what was drawn stays; the force arrow starts at the tool frame's origin."""
    import rclpy
    from builtin_interfaces.msg import Time
    from fpr_msgs.msg import RobotState
    from geometry_msgs.msg import WrenchStamped
    from rclpy.parameter import Parameter
    from visualization_msgs.msg import MarkerArray

    from fpr_control.common.config_files import config_path
    from fpr_control.common.parameters import RobotParameters
    from fpr_control.interface.ros_interface import (CONTACT_WRENCH_TOPIC, LATCHED_QOS, SCENE_MARKERS_TOPIC,
                                                     TELEMETRY_QOS, TRUTH_TOPIC)
    from fpr_control.interface.wrench_messages import wrench_stamped
    from fpr_control.maths.rotations import bryant_rotation
    from fpr_sim.nodes.scene_markers import scene_marker_array
    from fpr_sim.nodes.viewer_node import ViewerNode
    from fpr_sim.plant.scene import load_scene
    from fpr_sim.view.scene_shapes import scene_shapes

    params = RobotParameters.from_yaml(config_path("params.yaml"), config_path("tool_probe.yaml"))
    source = rclpy.create_node("viewer_scene_source", context=ros_context)
    scene = source.create_publisher(MarkerArray, SCENE_MARKERS_TOPIC, LATCHED_QOS)
    scene.publish(scene_marker_array(scene_shapes(load_scene("wall"))))   # before the viewer exists: latched
    overrides = [Parameter(name, value=value) for name, value in params.to_flat().items()]
    visualizer = RecordingVisualizer()
    viewer = ViewerNode(visualizer, context=ros_context, parameter_overrides=[*overrides,
                                                                            Parameter("rate_hz", value=50.0)])
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(viewer)
    executor.add_node(source)

    def spin_until(condition, what):
        deadline = time.monotonic() + 20
        while not condition():
            executor.spin_once(timeout_sec=0.02)
            assert time.monotonic() < deadline, what

    try:
        spin_until(lambda: "fpr/scene/plane1" in visualizer.store, "the latched scene was not drawn")
        drawn = visualizer.store["fpr/scene/plane1"]["transform"].copy()
        lying = scene_marker_array(scene_shapes(load_scene("hole")))
        lying.markers[2].scale.x = float("nan")
        scene.publish(lying)
        spin_until(lambda: viewer.rejected["scene"] == 1, "the malformed scene was not refused")
        assert "fpr/scene/block1" not in visualizer.store   # the wall stays, the hole was not drawn
        np.testing.assert_array_equal(visualizer.store["fpr/scene/plane1"]["transform"], drawn)

        truth = source.create_publisher(RobotState, TRUTH_TOPIC, TELEMETRY_QOS)
        wrench = source.create_publisher(WrenchStamped, CONTACT_WRENCH_TOPIC, TELEMETRY_QOS)
        spin_until(lambda: truth.get_subscription_count() and wrench.get_subscription_count(), "no subscription")
        wrench.publish(wrench_stamped(Time(), [1.0, 2.0, 3.0, 0.0, 0.0, 0.0], frame_id="world"))
        spin_until(lambda: viewer.rejected["contact wrench"] == 1, "a wrench in another frame was not refused")
        wrench.publish(wrench_stamped(Time(), [0.0, 0.0, -4.0, 0.0, 0.0, 0.0]))   # tool frame: 4 N into the tip
        spin_until(lambda: viewer.contact_force is not None, "the wrench was not taken")
        q = flying_configuration()
        truth.publish(RobotState(step=1, q=q))
        spin_until(lambda: "fpr/contact_force" in visualizer.store, "the force was not drawn")
        platform = bryant_rotation(q[3:6])
        origin = q[:3] + platform @ np.array([0.25, 0.0, -0.1])
        force = -4.0 * platform[:, 0]   # the probe's z_t is x_p: -4 N along z_t
        arrow = visualizer.store["fpr/contact_force"]["transform"]
        np.testing.assert_allclose((arrow @ [0, -0.5, 0, 1])[:3], origin, atol=1e-9)
        np.testing.assert_allclose((arrow @ [0, 0.5, 0, 1])[:3] - origin, 0.05 * force, atol=1e-9)
    finally:
        executor.shutdown()
        viewer.destroy_node()
        source.destroy_node()
