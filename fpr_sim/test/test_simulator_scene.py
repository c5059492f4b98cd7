"""The simulator node's RViz markers (SimulatorNode.scene_markers) hold the ground truth's geometry, step after step."""
import numpy as np
import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def simulator():
    """An in-process simulator node on the shipped parameters, in a context of its own."""
    import rclpy

    from fpr_control.common.config_files import config_path
    from fpr_sim.nodes.simulator_node import SimulatorNode

    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(config_path("params.yaml")),
                                      "-p", "peer_check_s:=0.0"])
    node = SimulatorNode(context=context)
    yield node
    node.destroy_node()
    context.try_shutdown()


def test_the_markers_outline_the_platform_reach_the_leg_tips_and_follow_the_robot(simulator):
    from builtin_interfaces.msg import Time

    node = simulator
    params = node.params
    first = node.plant.ground_truth(node.state)
    state = node.state.copy()
    state[:3] += (0.3, -0.2, 0.5)  # the whole robot moved
    moved = node.plant.ground_truth(state)
    for truth, sec in ((first, 1), (moved, 2)):
        markers = node.scene_markers(truth, Time(sec=sec))
        platform, legs, *drones = markers.markers
        outline = np.array([(p.x, p.y, p.z) for p in platform.points])
        assert np.allclose(outline[0], outline[-1]) and len(outline) == 4  # closed
        sides = np.linalg.norm(np.diff(outline, axis=0), axis=1)
        assert np.allclose(sides, params.platform_radius * np.sqrt(3.0))  # the joints' equilateral triangle
        assert np.allclose(outline[:3].mean(axis=0), truth.platform_position)
        ends = np.array([(p.x, p.y, p.z) for p in legs.points]).reshape(3, 2, 3)
        assert np.allclose(ends[:, 0], outline[:3])
        assert np.allclose(ends[:, 1], truth.joint_positions)
        assert np.allclose(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1), params.leg_length)
        assert np.allclose([(d.pose.position.x, d.pose.position.y, d.pose.position.z) for d in drones],
                           truth.drone_positions)
        assert all(m.header.frame_id == "world" and m.header.stamp.sec == sec for m in markers.markers)
    assert np.allclose(outline[:3].mean(axis=0) - first.platform_position, (0.3, -0.2, 0.5))
