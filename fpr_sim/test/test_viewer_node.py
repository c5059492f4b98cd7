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
