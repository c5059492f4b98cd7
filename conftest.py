"""Root pytest configuration of the fpr workspace (applies to every <pkg>/test/).

* Discovery stays on this machine: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, set before any
  test imports rclpy (child processes the tests start inherit it).
* Each pytest run gets its own DDS domain (ROS_DOMAIN_ID), unless one is set already, so
  two test runs at the same time on one machine (several developers, CI) never see each
  other's topics.
* RMW_IMPLEMENTATION defaults to rmw_fastrtps_cpp, the only RMW the wheels bring.
* fpr_bringup/test is on sys.path, so every package's tests import its test-support modules
  (`px4_responder`, the fake PX4) by name.
* `ros_context`: an rclpy context of a test's own, for nodes run in the test's process;
  `ros_node`: a plain node in the global context, for tests that talk to node processes.
* Tests marked `ros` are skipped with a clear reason when rclpy or fpr_msgs cannot be
  imported (workspace not built or not sourced), except under FPR_REQUIRE_ROS=1 (set by
  `make test`), where they run and fail loudly instead.
"""
import importlib.util
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "fpr_bringup" / "test"))

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
if not os.environ.get("ROS_DOMAIN_ID"):
    # 1..200: Fast DDS maps domain d to UDP ports 7400 + 250 d (+ offsets), valid below 233.
    os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 200)


def _ros_available() -> str:
    """Return '' when rclpy and fpr_msgs import, else the reason they do not."""
    for mod in ("rclpy", "fpr_msgs"):
        try:
            if importlib.util.find_spec(mod) is None:
                return f"{mod} not found"
        except (ImportError, ValueError) as exc:  # pragma: no cover
            return f"{mod}: {exc}"
    return ""


def pytest_report_header(config):
    return (f"fpr: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']} "
            f"RMW_IMPLEMENTATION={os.environ['RMW_IMPLEMENTATION']}")


def pytest_collection_modifyitems(config, items):
    if os.environ.get("FPR_REQUIRE_ROS") == "1":
        return
    reason = _ros_available()
    if not reason:
        return
    skip = pytest.mark.skip(reason=f"needs the built workspace ({reason}): "
                                   "run `make setup` and `source scripts/env.sh`")
    for item in items:
        if "ros" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def ros_context():
    """An rclpy context of the test's own (initialised, shut down after): in-process nodes without the global one."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def ros_node():
    """An initialised global rclpy context with one plain node, shut down after the test."""
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    node = Node("test_probe")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()
