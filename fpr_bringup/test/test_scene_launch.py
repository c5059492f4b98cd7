"""The scene reaches the simulator only, through every entry point, and a missing or malformed one is refused at start.

fpr-launch and fpr-demo refuse it before starting anything (exit 2, the reason on stderr); the
simulator node refuses it in its constructor (run_node: exit 2), before it publishes.
"""
from __future__ import annotations

import pytest

from fpr_bringup.stack import StackOptions

BAD_KEY = """
scene:
  contact: {stifness: 2.0e+4, damping: 2.0e+4, exponent: 1.0, friction: 0.3, friction_velocity: 1.0e-3}
  planes:
    - {point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0]}
"""


@pytest.fixture
def bad_scenes(tmp_path):
    """(a missing file, a file with a misspelt key, the key the refusal must name)."""
    bad = tmp_path / "bad_scene.yaml"
    bad.write_text(BAD_KEY)
    return [(str(tmp_path / "missing.yaml"), "neither a file nor a shipped scene"), (str(bad), "stiffness")]


def test_the_scene_goes_to_the_simulator_only_a_file_by_its_absolute_path(tmp_path):
    scene = tmp_path / "mine.yaml"
    scene.write_text("scene: {}\n")
    for layout in ("separate", "composed", "single"):
        overrides = StackOptions(scene="wall", layout=layout, record=str(tmp_path / "r"), view=True).overrides()
        assert overrides["simulator"]["scene"] == "wall"
        assert [label for label, values in overrides.items() if "scene" in values] == ["simulator"]
    nodes = StackOptions(scene=str(scene), layout="separate").nodes()
    assert [node.label for node in nodes if "scene" in node.parameter_dict] == ["simulator"]
    assert dict(nodes[0].parameters)["scene"] == str(scene.resolve())
    assert "scene" not in StackOptions().overrides()["simulator"]   # the default: no scene at all


def test_a_bad_scene_is_refused_when_the_stack_is_described(bad_scenes):
    for scene, reason in bad_scenes:
        with pytest.raises(ValueError, match=reason):
            StackOptions(scene=scene).nodes()
    with pytest.raises(ValueError, match="no --scene"):
        StackOptions(scene="wall", backend="px4").nodes()   # vehicles touch the real world


def test_fpr_launch_refuses_a_bad_scene_with_exit_2(bad_scenes, capsys):
    from fpr_bringup.launch_stack import main

    for scene, reason in bad_scenes:
        assert main(["--list", "--scene", scene]) == 2
        assert reason in capsys.readouterr().err
    assert main(["--list", "--scene", "hole"]) == 0
    assert "scene = 'hole'" in capsys.readouterr().out


def test_fpr_demo_refuses_a_bad_scene_before_it_starts_anything(bad_scenes, tmp_path, capsys):
    from fpr_bringup.demo import main

    for scene, reason in bad_scenes:
        out = tmp_path / "out"
        assert main(["--scene", scene, "--out", str(out), "--duration", "0.1"]) == 2
        assert reason in capsys.readouterr().err
        assert not (out / "launch.log").exists() and not (out / "recording").exists()   # no stack, no recording


@pytest.mark.ros
def test_the_simulator_node_refuses_a_bad_scene_in_its_constructor(bad_scenes):
    import rclpy

    from fpr_control.common.config_files import config_path
    from fpr_control.common.parameters import ParameterError
    from fpr_sim.nodes.simulator_node import SimulatorNode

    for scene, reason in bad_scenes:
        context = rclpy.Context()
        rclpy.init(context=context, args=["--ros-args", "--params-file", str(config_path("params.yaml")),
                                          "-p", "peer_check_s:=0.0", "-p", f"scene:={scene}"])
        try:
            with pytest.raises(ParameterError, match=reason):
                SimulatorNode(context=context)
        finally:
            context.try_shutdown()


@pytest.mark.ros
@pytest.mark.parametrize("scene, tool, touches", [("wall", True, True), ("empty", True, False),
                                                  ("wall", False, False)])
def test_the_simulator_publishes_the_wrench_only_when_its_tool_can_touch_its_scene(scene, tool, touches):
    import rclpy

    from fpr_control.common.config_files import config_path
    from fpr_sim.nodes.simulator_node import SimulatorNode

    files = ["--params-file", str(config_path("params.yaml"))]
    if tool:
        files += ["--params-file", str(config_path("tool_probe.yaml"))]
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", *files, "-p", "peer_check_s:=0.0", "-p", f"scene:={scene}",
                                      "-p", "plant_log_steps:=10"])
    try:
        node = SimulatorNode(context=context)
        try:
            assert (node.contact_publisher is not None) == touches == node.plant.can_touch
            assert ("contact_wrench" in node.core.plant_log.names) == touches
            assert node.scene_publisher.topic_name == "/fpr/scene_markers"
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.ros
def test_the_simulator_executable_refuses_a_bad_scene_in_one_line_with_exit_2(bad_scenes):
    import subprocess
    from pathlib import Path

    from ament_index_python.packages import get_package_prefix

    from fpr_control.common.config_files import config_path

    executable = Path(get_package_prefix("fpr_sim")) / "lib" / "fpr_sim" / "simulator"
    for scene, reason in bad_scenes:
        result = subprocess.run([str(executable), "--ros-args", "--params-file", str(config_path("params.yaml")),
                                 "-p", "peer_check_s:=0.0", "-p", f"scene:={scene}"], capture_output=True, text=True,
                                timeout=120)
        assert result.returncode == 2, result.stderr
        assert result.stderr.strip().splitlines()[-1].startswith("SimulatorNode: refusing to start:")
        assert reason in result.stderr and "Traceback" not in result.stderr
