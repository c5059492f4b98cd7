"""The fpr stack for `ros2 launch fpr_bringup fpr.launch.py` on a full ROS 2 Jazzy install.

Built from `fpr_bringup.stack` (the same description `fpr-launch` starts), so the two cannot drift.
Arguments (all optional):

    params_file:=FILE    ROS 2 parameter file (default: the shipped config/params.yaml)
    mission:=FILE        mission YAML for the simulator and the passive controller (default: mission_paper.yaml)
    plant_params:=FILE   the true world where it differs from the controllers' model (simulator only)
    scene:=FILE          what the tool touches: a scene file or a shipped scene's name (wall, hole; simulator only)
    seed:=0  noise:=true  drag:=true  lockstep:=true  max_steps:=0
    duration:=0          > 0: the simulator holds after this many simulated seconds (as fpr-launch --duration)
    record:=DIR          also start the recorder (MCAP in rosbag2 layout) writing to DIR
    use_sim_time:=false  log_level:=     (e.g. log_level:=warn)
    view:=false          also the viewer node (the robot in the browser, MeshCat; its URL is in its log)
    layout:=composed     separate (a process per node), composed (the passive and the three attitude
                         controllers in one process) or single (simulator and controllers in one process)
    backend:=simulator   or px4_sitl: three PX4 SITL autopilots fly the drones (docs/px4.md, step 8), or px4:
                         vehicles (the MAVLink bridge and the state estimator; no simulator)
    px4_sitl_file:=FILE  px4_sitl: rotor/sensor/link parameters (default: config/px4_sitl.yaml)
    px4_bin:=PATH        px4_sitl: start three instances of this PX4 SITL binary ('' = started by you)
    px4_run_dir:=DIR     px4_sitl with px4_bin: the instances' working folders (default: under /tmp)
    bridge_params:=FILE  px4_sitl, px4: the MAVLink bridge's parameter file (default: config/mavlink_bridge.yaml)

Example: ros2 launch fpr_bringup fpr.launch.py record:=/tmp/run1 \\
    mission:=$(ros2 pkg prefix fpr_control)/share/fpr_control/config/mission_short.yaml
With PX4: ros2 launch fpr_bringup fpr.launch.py backend:=px4_sitl \\
    px4_bin:=$HOME/PX4-Autopilot/build/px4_sitl_default/bin/px4
(then switch the PX4s to OFFBOARD and arm them through /fpr/vehicle_command, docs/px4.md step 4).
"""
from fpr_bringup.stack import DEFAULT_LAYOUT, NodeSpec, ProcessSpec, StackOptions

# name -> (default, description); every value arrives as a string
LAUNCH_ARGUMENTS = {
    "params_file": ("", "ROS 2 parameter file ('' = fpr_control/config/params.yaml)"),
    "mission": ("", "mission YAML ('' = fpr_control/config/mission_paper.yaml)"),
    "plant_params": ("", "partial parameter file: the true world where it differs from the controllers' model "
                         "(simulator only; '' = none)"),
    "scene": ("", "what the tool touches, the true world's: a scene YAML file or the name of a shipped one (empty, "
                  "wall, hole; simulator only; '' = nothing)"),
    "seed": ("0", "measurement-noise seed"),
    "noise": ("true", "measurement noise of section V"),
    "drag": ("true", "drag of eq. (42)"),
    "lockstep": ("true", "lockstep (true) or free-running (false) simulator"),
    "max_steps": ("0", "the simulator stops stepping after N steps (0 = never)"),
    "duration": ("0", "the simulator holds after this many simulated seconds (0 = never; fewer steps than "
                      "max_steps win)"),
    "record": ("", "recording folder ('' = no recorder)"),
    "use_sim_time": ("false", "controllers and recorder follow /clock"),
    "log_level": ("", "ROS log level of every node ('' = default)"),
    "view": ("false", "also the viewer node: the robot live in the browser (MeshCat, URL in its log)"),
    "layout": (DEFAULT_LAYOUT, "separate, composed (the four controllers in one process) or single"),
    "backend": ("simulator", "simulator; px4_sitl: three PX4 SITL autopilots fly the drones; px4: vehicles "
                             "(MAVLink bridge and state estimator, no simulator)"),
    "px4_sitl_file": ("", "px4_sitl: rotor/sensor/link parameter file ('' = fpr_sim/config/px4_sitl.yaml)"),
    "px4_bin": ("", "px4_sitl: PX4 SITL binary to start three instances of ('' = started by you)"),
    "px4_run_dir": ("", "px4_sitl with px4_bin: folder of the instances' working folders ('' = under /tmp)"),
    "bridge_params": ("", "px4_sitl: MAVLink bridge parameter file ('' = fpr_bringup/config/mavlink_bridge.yaml)"),
}


def _flag(text: str) -> bool:
    value = str(text).strip().lower()
    if value in ("true", "1", "yes", "on"):
        return True
    if value in ("false", "0", "no", "off"):
        return False
    raise ValueError(f"expected true or false, got '{text}'")


def stack_options(configuration: dict) -> tuple[StackOptions, str]:
    """StackOptions and params file from the launch configurations (strings)."""
    value = {name: str(configuration.get(name, default)) for name, (default, _) in LAUNCH_ARGUMENTS.items()}
    options = StackOptions(mission=value["mission"], plant_params=value["plant_params"], scene=value["scene"],
                           seed=int(value["seed"]),
                           noise=_flag(value["noise"]), drag=_flag(value["drag"]), lockstep=_flag(value["lockstep"]),
                           max_steps=int(value["max_steps"]), duration=float(value["duration"]),
                           record=value["record"],
                           use_sim_time=_flag(value["use_sim_time"]), log_level=value["log_level"],
                           backend=value["backend"], px4_sitl_file=value["px4_sitl_file"], px4_bin=value["px4_bin"],
                           px4_run_dir=value["px4_run_dir"], bridge_params=value["bridge_params"],
                           layout=value["layout"], view=_flag(value["view"]))
    return options, value["params_file"]


def launch_node(spec: NodeSpec):
    """A launch_ros Node for one NodeSpec of the stack."""
    from launch_ros.actions import Node

    # A process of several nodes (spec.members) keeps its nodes' own names; their parameters are in its files.
    return Node(package=spec.package, executable=spec.executable, name=None if spec.members else spec.name,
                namespace=spec.namespace or None, parameters=[*spec.params_files, spec.parameter_dict],
                ros_arguments=list(spec.ros_arguments), output="screen", emulate_tty=True)


def launch_process(spec: ProcessSpec):
    """A launch ExecuteProcess for one ProcessSpec of the stack (a PX4 SITL instance)."""
    from pathlib import Path

    from launch.actions import ExecuteProcess

    if spec.cwd:
        Path(spec.cwd).mkdir(parents=True, exist_ok=True)
    return ExecuteProcess(cmd=list(spec.argv), name=spec.label, cwd=spec.cwd or None,
                          additional_env=dict(spec.env), output="screen", emulate_tty=True)


def _nodes(context, *_args, **_kwargs):
    options, params_file = stack_options(context.launch_configurations)
    return ([launch_node(spec) for spec in options.nodes(params_file or None)]
            + [launch_process(spec) for spec in options.processes()])


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    arguments = [DeclareLaunchArgument(name, default_value=default, description=description)
                 for name, (default, description) in LAUNCH_ARGUMENTS.items()]
    return LaunchDescription([*arguments, OpaqueFunction(function=_nodes)])
