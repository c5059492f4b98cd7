"""The one description of the fpr stack: which nodes run, from which package, in which namespace, with which parameters.

Both the project's own launch script (`fpr-launch`, `fpr_bringup.launch_stack`) and the
`ros2 launch fpr_bringup fpr.launch.py` file are built from `stack_description()`, so the two
cannot drift. This module imports nothing from ROS except (lazily) ament_index_python to find the
shipped parameter file.

The stack:

| label                        | package      | executable          | namespace | extra parameters            |
|------------------------------|--------------|---------------------|-----------|-----------------------------|
| `simulator`                  | fpr_sim      | simulator           | /         | lockstep, seed, mission_file, max_steps, plant_params_file |
| `passive_controller`         | fpr_control  | passive_controller  | /         | mission_file                |
| `drone1/attitude_controller` | fpr_control  | attitude_controller | /drone1   | drone_index: 1              |
| `drone2/attitude_controller` | fpr_control  | attitude_controller | /drone2   | drone_index: 2              |
| `drone3/attitude_controller` | fpr_control  | attitude_controller | /drone3   | drone_index: 3              |
| `recorder` (optional)        | fpr_bringup  | recorder            | /         | output, topics              |

Every node also gets `--params-file <params.yaml>` (the shared `/**` robot parameters).
A node's label is its fully qualified ROS name without the leading slash; it is unique and is
what the launch script prefixes each output line with.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

PARAMS_FILE_NAME = "params.yaml"
ATTITUDE_GROUP = "attitude_controller"  # overrides key applying to the three attitude controllers
ALL_NODES = "*"  # overrides key applying to every node


@dataclass(frozen=True)
class NodeSpec:
    """One process of the stack (what `ros2 run` / launch_ros `Node(...)` needs)."""

    package: str
    executable: str
    name: str  # ROS node name (also passed as `-r __node:=name`)
    namespace: str = ""  # "" (root) or "/droneN"
    params_files: tuple[str, ...] = ()
    parameters: tuple[tuple[str, Any], ...] = ()  # inline parameters, applied after the files
    ros_arguments: tuple[str, ...] = ()  # extra `--ros-args` arguments (e.g. "--log-level", "warn")

    @property
    def label(self) -> str:
        """Fully qualified node name without the leading slash: 'simulator', 'drone2/attitude_controller'."""
        return f"{self.namespace.strip('/')}/{self.name}" if self.namespace.strip("/") else self.name

    @property
    def parameter_dict(self) -> dict[str, Any]:
        return dict(self.parameters)

    def ros_args(self) -> list[str]:
        """The `--ros-args ...` part of the command line, as `ros2 run` / launch_ros would pass it."""
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        if self.namespace:
            args += ["-r", f"__ns:={self.namespace}"]
        for path in self.params_files:
            args += ["--params-file", path]
        for key, value in self.parameters:
            args += ["-p", f"{key}:={format_parameter(value)}"]
        args += list(self.ros_arguments)
        return args

    def command(self, executable_path: str) -> list[str]:
        return [executable_path, *self.ros_args()]


@dataclass(frozen=True)
class StackOptions:
    """What a user chooses when starting the stack (the options of `fpr-launch` and the launch arguments)."""

    mission: str = ""  # mission YAML for the simulator's start and the passive controller ("" = shipped paper mission)
    plant_params: str = ""  # partial parameter file: the true world, for the simulator only ("" = the shared file)
    seed: int = 0
    noise: bool = True
    drag: bool = True
    lockstep: bool = True
    max_steps: int = 0  # 0 = unlimited
    record: str = ""  # recording folder ("" = no recorder)
    record_topics: tuple[str, ...] = ()  # () = the recorder's default list
    use_sim_time: bool = False  # controllers and recorder on /clock (costs one /clock callback per step per node)
    log_level: str = ""  # e.g. "warn" for every node ("" = the nodes' default)
    monitored: bool = False  # a launcher watches the controller status: lockstep waits for it to listen

    def overrides(self) -> dict[str, dict[str, Any]]:
        simulator: dict[str, Any] = {"lockstep": bool(self.lockstep), "seed": int(self.seed),
                                     "max_steps": int(self.max_steps)}
        passive: dict[str, Any] = {}
        if self.mission:
            mission = str(Path(self.mission).expanduser().resolve())
            simulator["mission_file"] = mission
            passive["mission_file"] = mission
        if self.plant_params:
            simulator["plant_params_file"] = str(Path(self.plant_params).expanduser().resolve())
        if self.record and (not self.record_topics or "/fpr/state_truth" in self.record_topics):
            simulator["min_truth_subscribers"] = 1  # the recorder: lockstep waits for it, the bag holds step 0
        if self.monitored:
            simulator["min_status_subscribers"] = 1  # so the monitor sees the simulated time from step 0
        overrides = {"simulator": simulator, "passive_controller": passive}
        # Noise and drag are the world's (disturbance.*): only the simulator reads them; the controllers'
        # belief of the drag is their own control.drag_model.
        shared: dict[str, Any] = {}
        if not self.noise:
            shared.update({"disturbance.noise_amplitude": 0.0, "disturbance.rate_noise_amplitude": 0.0})
        if not self.drag:
            shared["disturbance.drag"] = [0.0, 0.0, 0.0]
        if shared:
            overrides[ALL_NODES] = shared
        if self.use_sim_time:
            overrides[ATTITUDE_GROUP] = {"use_sim_time": True}
            passive["use_sim_time"] = True
            overrides["recorder"] = {"use_sim_time": True}
        return overrides

    def nodes(self, params_file: str | Path | None = None) -> list[NodeSpec]:
        """The stack these options describe."""
        return stack_description(params_file, self.overrides(), record=self.record or None,
                                 record_topics=self.record_topics,
                                 ros_arguments=("--log-level", self.log_level) if self.log_level else ())


def default_params_file() -> str:
    """The shipped `fpr_bringup/config/params.yaml` (installed share folder, else the source tree)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            candidate = Path(get_package_share_directory("fpr_bringup")) / "config" / PARAMS_FILE_NAME
            if candidate.is_file():
                return str(candidate)
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    candidate = Path(__file__).resolve().parents[1] / "config" / PARAMS_FILE_NAME
    if candidate.is_file():
        return str(candidate)
    raise FileNotFoundError(f"{PARAMS_FILE_NAME} not found in the fpr_bringup share folder nor at {candidate}")


def stack_description(params_file: str | Path | None = None,
                      overrides: Mapping[str, Mapping[str, Any]] | None = None,
                      record: str | Path | None = None,
                      record_topics: Iterable[str] = (),
                      ros_arguments: Iterable[str] = ()) -> list[NodeSpec]:
    """The nodes of the stack, in start order.

    params_file: the ROS 2 parameter file every node gets (default: the shipped params.yaml).
    overrides: inline parameters per node, keyed by node label ('simulator', 'passive_controller',
        'drone2/attitude_controller', 'recorder'), by 'attitude_controller' (all three drones) or
        by '*' (every node); later, more specific keys win ('*' < group < label).
    record: a folder to record to; adds the recorder node (parameter `output`).
    record_topics: the recorder's topics (default: its own list).
    ros_arguments: extra `--ros-args` arguments for every node.
    """
    params = str(Path(params_file).expanduser().resolve()) if params_file else default_params_file()
    overrides = {key: dict(value) for key, value in (overrides or {}).items()}
    extra = tuple(ros_arguments)

    def spec(package: str, executable: str, name: str, namespace: str = "", base: Mapping[str, Any] = (),
             group: str | None = None) -> NodeSpec:
        label = f"{namespace.strip('/')}/{name}" if namespace else name
        merged: dict[str, Any] = dict(base)
        for key in (ALL_NODES, group, label):
            if key is not None:
                merged.update(overrides.pop(key, {}) if key == label else overrides.get(key, {}))
        return NodeSpec(package=package, executable=executable, name=name, namespace=namespace,
                        params_files=(params,), parameters=tuple(merged.items()), ros_arguments=extra)

    nodes = [spec("fpr_sim", "simulator", "simulator"),
             spec("fpr_control", "passive_controller", "passive_controller")]
    nodes += [spec("fpr_control", "attitude_controller", "attitude_controller", f"/drone{index}",
                   {"drone_index": index}, group=ATTITUDE_GROUP) for index in (1, 2, 3)]
    if record:
        base: dict[str, Any] = {"output": str(Path(record).expanduser().resolve())}
        topics = list(record_topics)
        if topics:
            base["topics"] = topics
        nodes.append(spec("fpr_bringup", "recorder", "recorder", base=base))
    overrides.pop(ALL_NODES, None)
    overrides.pop(ATTITUDE_GROUP, None)
    unknown = sorted(key for key in overrides if key != "recorder" or record)
    if unknown:
        raise ValueError(f"overrides name unknown nodes {unknown}; known: {[n.label for n in nodes]}, "
                         f"'{ATTITUDE_GROUP}', '{ALL_NODES}'")
    return nodes


def describe(nodes: Iterable[NodeSpec]) -> str:
    """A human-readable listing (the output of `fpr-launch --list`)."""
    lines = []
    for node in nodes:
        lines.append(f"{node.label}: {node.package}/{node.executable}  namespace {node.namespace or '/'}")
        for path in node.params_files:
            lines.append(f"    params file {path}")
        for key, value in node.parameters:
            lines.append(f"    {key} = {value!r}")
        if node.ros_arguments:
            lines.append(f"    ros args {' '.join(node.ros_arguments)}")
    return "\n".join(lines)


def format_parameter(value: Any) -> str:
    """A value as the YAML scalar / flow sequence rcl expects after `-p name:=`."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_quoted(v) if isinstance(v, str) else format_parameter(v) for v in value) + "]"
    text = str(value)
    return text if _plain_string(text) else _quoted(text)


def _plain_string(text: str) -> bool:
    import yaml

    if not text or any(c in text for c in ",[]{}#&*!|>'\"%@`") or text != text.strip():
        return False
    try:
        return yaml.safe_load(text) == text
    except yaml.YAMLError:
        return False


def _quoted(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


__all__ = ["NodeSpec", "StackOptions", "stack_description", "default_params_file", "describe", "format_parameter",
           "ATTITUDE_GROUP", "ALL_NODES"]
