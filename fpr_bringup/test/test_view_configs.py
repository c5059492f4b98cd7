"""The shipped RViz config and Foxglove layout parse, show what they should, and name only the suite's topics."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[1] / "config"


def suite_topics() -> set[str]:
    """Every topic the suite publishes: ros_interface's constants, the per-drone topics, TF and the two paths."""
    from fpr_control.interface import ros_interface, scene_messages

    topics = {value for name, value in vars(ros_interface).items() if name.endswith("_TOPIC")}
    topics |= {
        ros_interface.drone_topic(i, name) for i in (1, 2, 3) for name in ("state", "setpoint", "command", "pose")
    }
    return topics | {scene_messages.TF_TOPIC, scene_messages.TF_STATIC_TOPIC, scene_messages.DESIRED_PATH_TOPIC,
                     scene_messages.ACTUAL_PATH_TOPIC}


def rviz_displays() -> list[dict]:
    config = yaml.safe_load((CONFIG / "fpr.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "world"
    return manager["Displays"]


def test_suite_topics_hold_what_the_views_need():
    """(The check below would pass on an empty set: the set itself holds the topics it must.)"""
    assert {"/fpr/markers", "/fpr/platform_pose", "/fpr/controller_status", "/drone3/pose", "/tf",
            "/fpr/path/desired", "/fpr/path/actual", "/fpr/scene_markers", "/fpr/contact_wrench_truth",
            "/fpr/contact_wrench_estimate", "/tf_static"} <= suite_topics()


def test_rviz_config_shows_the_robot_tf_paths_and_poses():
    displays = rviz_displays()
    by_topic = {display["Topic"]["Value"]: display["Class"] for display in displays if "Topic" in display}
    assert by_topic == {
        "/fpr/markers": "rviz_default_plugins/MarkerArray",
        "/fpr/scene_markers": "rviz_default_plugins/MarkerArray",
        "/fpr/contact_wrench_truth": "rviz_default_plugins/Wrench",
        "/fpr/contact_wrench_estimate": "rviz_default_plugins/Wrench",
        "/fpr/path/desired": "rviz_default_plugins/Path",
        "/fpr/path/actual": "rviz_default_plugins/Path",
        "/fpr/platform_pose": "rviz_default_plugins/Pose",
        **{f"/drone{i}/pose": "rviz_default_plugins/Pose" for i in (1, 2, 3)},
    }
    assert "rviz_default_plugins/TF" in [display["Class"] for display in displays]
    assert set(by_topic) <= suite_topics()
    # the marker namespaces are the simulator's (platform, legs, drones; the scene's), the scene read latched
    from fpr_sim.nodes.scene_markers import NAMESPACES

    markers = {d["Topic"]["Value"]: d for d in displays if d["Class"] == "rviz_default_plugins/MarkerArray"}
    assert set(markers["/fpr/markers"]["Namespaces"]) == {"platform", "legs", "drones"}
    assert set(markers["/fpr/scene_markers"]["Namespaces"]) == set(NAMESPACES.values())
    assert markers["/fpr/scene_markers"]["Topic"]["Durability Policy"] == "Transient Local"


def test_foxglove_layout_shows_the_scene_and_plots_the_platform_errors():
    from fpr_msgs.msg import ControllerStatus

    layout = json.loads((CONFIG / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def placed(node) -> set[str]:
        return {node} if isinstance(node, str) else placed(node["first"]) | placed(node["second"])

    assert placed(layout["layout"]) == set(panels)   # every configured panel is on screen, and only those
    scene = panels["3D!fpr"]
    assert scene["followTf"] == "world"
    assert set(scene["topics"]) == {"/fpr/markers", "/fpr/path/desired", "/fpr/path/actual", "/fpr/platform_pose",
                                    "/drone1/pose", "/drone2/pose", "/drone3/pose", "/fpr/scene_markers"}
    assert {"frame:platform", "frame:drone1", "frame:drone2", "frame:drone3", "frame:tool"} <= set(scene["transforms"])
    fields = ControllerStatus.get_fields_and_field_types()
    plotted = []
    for name, panel in panels.items():
        if not name.startswith("Plot!"):
            continue
        for series in panel["paths"]:
            match = re.fullmatch(r"(/[\w/]+)\.(\w+)\[(\d+)\]", series["value"])
            assert match, series["value"]
            topic, field, index = match.group(1), match.group(2), int(match.group(3))
            assert topic == "/fpr/controller_status" and topic in suite_topics()
            length = re.fullmatch(r"\w+\[(\d+)\]", fields[field])   # e.g. double[9]
            assert length and index < int(length.group(1)), series["value"]
            plotted.append(index)
    assert sorted(plotted) == [0, 1, 2, 3, 4, 5]   # x, y, z, then phi_p, theta_p, psi_p of the platform
    assert set(scene["topics"]) <= suite_topics()
