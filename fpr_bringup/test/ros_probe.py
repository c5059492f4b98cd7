"""A test-side rclpy node (`ros_node` fixture) and spinning helpers shared by the ROS tests of fpr_bringup."""
import time

import pytest


@pytest.fixture
def ros_node():
    """An initialised rclpy context with one plain node, shut down after the test."""
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    node = Node("test_probe")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def spin_until(node, condition, timeout: float) -> bool:
    """Spin `node` until `condition()` holds or `timeout` seconds pass; returns whether it held."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if condition():
            return True
    return False
