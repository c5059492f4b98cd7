"""The one description of the fpr stack: which nodes run, from which package, in which namespace, with which parameters.

Both the project's own launch script (`fpr-launch`, `fpr_bringup.launch_stack`) and the
`ros2 launch fpr_bringup fpr.launch.py` file are built from `stack_description()`, so the two
cannot drift. This module imports nothing from ROS except (lazily) ament_index_python to find the
shipped parameter file.

The stack:

| label | package | executable | namespace | extra parameters |
|---|---|---|---|---|
| `simulator` | fpr_sim | simulator | / | lockstep, seed, mission_file, max_steps, plant_params_file, scene |
| `passive_controller` | fpr_control | passive_controller | / | mission_file |
| `drone1/attitude_controller` | fpr_control | attitude_controller | /drone1 | drone_index: 1 |
| `drone2/attitude_controller` | fpr_control | attitude_controller | /drone2 | drone_index: 2 |
| `drone3/attitude_controller` | fpr_control | attitude_controller | /drone3 | drone_index: 3 |
| `recorder` (optional) | fpr_bringup | recorder | / | output, topics |

Every node also gets `--params-file <params.yaml>` (the shared `/**` robot parameters); given several files
(`fpr-launch --params a.yaml --params b.yaml`), it gets one `--params-file` per file in that order, each laid over
the ones before it as ROS 2 does (and as `RobotParameters.from_yaml(a, b)` reads them in process).

Backend `px4_sitl` (PX4 in the loop, docs/px4.md step 8): the `simulator` is the executable
`px4_simulator` (the plant as the physics of three PX4 SITL instances, parameter `px4_sitl_file`),
the attitude controllers still run (their commands' attitude and thrust are what the bridge forwards;
their torques are unused), and `mavlink_bridge` (fpr_bringup, its own `mavlink_bridge.yaml`, not the
robot's file) streams the setpoints to the three PX4s, on PX4's lockstep clock (use_sim_time with /clock
remapped to /fpr/px4_clock, PX4_CLOCK_REMAP). Everything PX4-specific follows from the
`px4_sitl.yaml` in use (`px4_sitl_setup`): PX4 instance i connects its simulator link to TCP
4560 + i, so `link.base_port` = 4560 + first names the instances first..first + 2; the bridge's
vehicle N listens on UDP 14540 + first + N - 1 for system id first + N (PX4's MAV_SYS_ID =
instance + 1) with `thrust_model: max_thrust`, `max_thrust_N` = 4 x `rotor.max_rotor_thrust`.
With a PX4 binary (`px4_bin`) the three instances are processes of the stack too (`ProcessSpec`,
labels `px4_<instance>`): airframe 10016_none_iris (the external-simulator airframe), the rotor
geometry and thrust curve of px4_sitl.yaml, no RC (COM_RC_IN_MODE 4) and the file's px4_parameters
as PX4_PARAM_* variables (PX4's rcS sets them before the airframe's defaults),
`-d -i <instance> -w <run dir>/px4-<instance>`.
Backend `px4` (vehicles, docs/px4.md): no simulator; `state_estimator` (fpr_control) builds /fpr/state
from the platform pose and the bridge's /droneN/telemetry/state, the controllers run on it, and
`mavlink_bridge` (its shipped `mavlink_bridge.yaml` or `bridge_params`) streams their commands to the
vehicles named there. The passive controller then waits for a RunMission goal (`mission_file: none`)
unless a mission is given: a vehicle never starts a mission by itself.
A node's label is its fully qualified ROS name without the leading slash; it is unique and is
what the launch script prefixes each output line with.

Layouts (`layout`, `fpr-launch --layout`): `separate` runs each node in its own process (the table
above); `composed` (the default: the fastest layout that keeps the simulator apart from the
controllers) runs the passive controller and the three attitude controllers as four nodes of one
process (fpr_control `controllers`, label `controllers`), so the setpoint hop stays in that process;
`single` runs the simulator, the passive
controller and the three attitude controllers in one process (fpr_bringup `fpr_stack`, label
`fpr_stack`; simulator backend only). A process that runs several nodes gets their inline
parameters in a parameter file of its own, one `/<namespace>/<node>:` section per node (as a ROS
component container's nodes are configured), written under the system's temporary folder.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

PARAMS_FILE_NAME = "params.yaml"
BRIDGE_PARAMS_FILE_NAME = "mavlink_bridge.yaml"
PX4_SITL_FILE_NAME = "px4_sitl.yaml"
BACKENDS = ("simulator", "px4_sitl", "px4")
LAYOUTS = ("separate", "composed", "single")
DEFAULT_LAYOUT = "composed"
PX4_SIMULATOR_PORT = 4560  # PX4 SITL instance i connects to the simulator on TCP 4560 + i (px4-rc.mavlinksim)
PX4_AIRFRAME = "10016"  # ROMFS init.d-posix/airframes/10016_none_iris: simulator_mavlink, no physics of its own
PX4_MODEL = "none_iris"
PX4_NO_RC = 4  # COM_RC_IN_MODE 4: no manual control input (PX4 offboard docs, SITL without a joystick)
# PX4 in the loop: the bridge runs on PX4's lockstep clock (use_sim_time, its /clock remapped to the one
# px4_simulator publishes), so its shipped limits hold at any real-time factor (docs/px4.md, "One clock").
PX4_CLOCK_REMAP = ("-r", "/clock:=/fpr/px4_clock")  # fpr_control.interface.ros_interface.PX4_CLOCK_TOPIC
ATTITUDE_GROUP = "attitude_controller"  # overrides key applying to the three attitude controllers
ALL_NODES = "*"  # overrides key applying to every node
LOG_BLOCK_STEPS = 10  # steps per /fpr/plant_log and /fpr/reference_log message when recorded (100 Hz at 1 kHz)

# A parameter file, or files laid over in order (the first whole, the others partial); None: the shipped one.
ParamsFiles = str | Path | Sequence[str | Path] | None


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
    members: tuple[str, ...] = ()  # a process of several nodes: their labels (no name or namespace remap)

    @property
    def label(self) -> str:
        """Fully qualified node name without the leading slash: 'simulator', 'drone2/attitude_controller'
        (a process of several nodes: its executable's name)."""
        return f"{self.namespace.strip('/')}/{self.name}" if self.namespace.strip("/") else self.name

    @property
    def parameter_dict(self) -> dict[str, Any]:
        return dict(self.parameters)

    def ros_args(self) -> list[str]:
        """The `--ros-args ...` part of the command line, as `ros2 run` / launch_ros would pass it."""
        args = ["--ros-args"]
        if not self.members:  # the nodes of a composed process keep their own names
            args += ["-r", f"__node:={self.name}"]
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
class ProcessSpec:
    """A process of the stack that is not a ROS node (a PX4 SITL instance): its command, environment, working folder."""

    label: str
    argv: tuple[str, ...]
    env: tuple[tuple[str, str], ...] = ()  # added to the stack's environment
    cwd: str = ""  # created before the start ("" = the launcher's)


@dataclass(frozen=True)
class Px4Setup:
    """What the stack derives from a px4_sitl.yaml (module docstring)."""

    px4_sitl_file: str
    first_instance: int
    bridge_parameters: tuple[tuple[str, Any], ...]
    px4_parameters: tuple[tuple[str, float], ...]  # PX4 parameter name -> value, set on each instance


def px4_sitl_setup(px4_sitl_file: str | Path | None = None) -> Px4Setup:
    """The instances, the bridge's vehicles and PX4's rotor parameters for a px4_sitl.yaml (default: the shipped one).

    ParameterError (fpr_control.common.parameters) for a bad file, ValueError for a base port below 4560."""
    from fpr_control.common.config_files import config_path
    from fpr_sim.px4.hil_config import HilConfig
    from fpr_sim.px4.rotor_model import px4_parameters

    from .mavlink.config import px4_sitl_connection

    path = Path(px4_sitl_file).expanduser().resolve() if px4_sitl_file else config_path(PX4_SITL_FILE_NAME, "fpr_sim")
    config = HilConfig.from_yaml(path)
    first = config.link.base_port - PX4_SIMULATOR_PORT
    if first < 0 or first + 3 > 255:
        raise ValueError(f"{path}: link.base_port {config.link.base_port} must be 4560 + the first PX4 instance "
                         f"(4560..4812: PX4 instance i connects to TCP 4560 + i and has system id i + 1)")
    bridge: dict[str, Any] = {"vehicle_count": 3, "use_sim_time": True}  # on PX4_CLOCK_REMAP's clock
    for drone in (1, 2, 3):
        instance = first + drone - 1
        bridge.update({f"vehicle{drone}.connection": px4_sitl_connection(instance),
                       f"vehicle{drone}.system_id": instance + 1,
                       # PX4's collective thrust is linear in force with THR_MDL_FAC = the model's thrust curve.
                       f"vehicle{drone}.thrust_model.model": "max_thrust",
                       f"vehicle{drone}.thrust_model.max_thrust_N": 4.0 * config.rotor.max_rotor_thrust})
    px4 = {**px4_parameters(config.rotor), "COM_RC_IN_MODE": PX4_NO_RC, **dict(config.px4_parameters)}
    return Px4Setup(str(path), first, tuple(bridge.items()), tuple(px4.items()))


def px4_processes(px4_bin: str | Path, run_dir: str | Path, setup: Px4Setup) -> list[ProcessSpec]:
    """The three PX4 SITL instances of `setup` from the binary of a PX4 SITL build (build/px4_sitl_default/bin/px4).

    FileNotFoundError naming the path if the binary or its ROMFS (../etc/init.d-posix/rcS) is missing."""
    binary = Path(px4_bin).expanduser().resolve()
    if not (binary.is_file() and os.access(binary, os.X_OK)):
        raise FileNotFoundError(f"PX4 binary not found or not executable: {binary}")
    rootfs = binary.parent.parent / "etc"
    if not (rootfs / "init.d-posix" / "rcS").is_file():
        raise FileNotFoundError(f"{rootfs / 'init.d-posix' / 'rcS'} not found: --px4-bin must be the px4 of a PX4 "
                                "SITL build (PX4-Autopilot/build/px4_sitl_default/bin/px4)")
    run = Path(run_dir).expanduser().resolve()
    env = (("PX4_SYS_AUTOSTART", PX4_AIRFRAME), ("PX4_SIM_MODEL", PX4_MODEL),
           *((f"PX4_PARAM_{name}", format_parameter(value)) for name, value in setup.px4_parameters))
    return [ProcessSpec(label=f"px4_{instance}", env=env, cwd=str(run / f"px4-{instance}"),
                        argv=(str(binary), "-d", "-i", str(instance), "-w", str(run / f"px4-{instance}"),
                              str(rootfs)))
            for instance in range(setup.first_instance, setup.first_instance + 3)]


@dataclass(frozen=True)
class StackOptions:
    """What a user chooses when starting the stack (the options of `fpr-launch` and the launch arguments)."""

    mission: str = ""  # mission YAML for the simulator's start and the passive controller ("" = shipped paper mission)
    plant_params: str = ""  # partial parameter file: the true world, for the simulator only ("" = the shared file)
    scene: str = ""  # what the tool touches, the true world's: a scene file or a shipped scene's name; simulator only
    seed: int = 0
    noise: bool = True
    drag: bool = True
    lockstep: bool = True
    max_steps: int = 0  # 0 = unlimited
    duration: float = 0.0  # > 0: the simulator holds at this simulated time (fewer max_steps if max_steps is more)
    record: str = ""  # recording folder ("" = no recorder)
    record_topics: tuple[str, ...] = ()  # () = the recorder's default list
    use_sim_time: bool = False  # controllers and recorder on /clock (costs one /clock callback per step per node)
    log_level: str = ""  # e.g. "warn" for every node ("" = the nodes' default)
    monitored: bool = False  # a launcher watches the controller status: lockstep waits for it to listen
    backend: str = "simulator"  # one of BACKENDS: the suite's simulator, or PX4 SITL in the loop
    px4_sitl_file: str = ""  # px4_sitl: rotor/sensor/link file of px4_simulator ("" = the shipped px4_sitl.yaml)
    bridge_params: str = ""  # px4_sitl: the bridge's parameter file ("" = the shipped mavlink_bridge.yaml)
    px4_bin: str = ""  # px4_sitl: PX4 SITL binary whose three instances the stack starts ("" = started by the user)
    px4_run_dir: str = ""  # px4_sitl with px4_bin: the instances' working folders go here (px4-<instance>)
    layout: str = DEFAULT_LAYOUT  # one of LAYOUTS: which nodes share a process (module docstring)
    view: bool = False  # also the viewer node (fpr_sim viewer: MeshCat in the browser, from the ground truth)

    def px4_setup(self) -> Px4Setup | None:
        """None for the simulator backend; ValueError for an unknown backend."""
        if self.backend not in BACKENDS:
            raise ValueError(f"backend '{self.backend}': expected one of {', '.join(BACKENDS)}")
        return px4_sitl_setup(self.px4_sitl_file or None) if self.backend == "px4_sitl" else None

    def step_limit(self, params_file: ParamsFiles = None) -> int:
        """The simulator's max_steps: `max_steps`, or the steps of `duration` at the control rate of the parameter
        file if that is fewer (0: no limit)."""
        if self.duration <= 0.0:
            return int(self.max_steps)
        # The first step at or after `duration` less half a nanosecond: its stamp (rounded to the nanosecond)
        # then meets Stack.wait's 1 ns tolerance.
        steps = max(1, math.ceil((self.duration - 0.5e-9) * control_rate_hz(params_file)))
        return min(steps, int(self.max_steps)) if self.max_steps else steps

    def hold_time(self, params_file: ParamsFiles = None) -> float | None:
        """The simulated time (s) at which the simulator holds (max_steps, duration), None if it never does or the
        backend has no simulator (vehicles)."""
        steps = self.step_limit(params_file)
        if not steps or self.backend == "px4":
            return None
        return steps / control_rate_hz(params_file)

    def overrides(self, params_file: ParamsFiles = None) -> dict[str, dict[str, Any]]:
        """Inline parameters per node label (see stack_description); `params_file` gives the control rate."""
        if self.backend == "px4":
            return self.vehicle_overrides()
        simulator: dict[str, Any] = {"lockstep": bool(self.lockstep), "seed": int(self.seed),
                                     "max_steps": self.step_limit(params_file)}
        passive: dict[str, Any] = {}
        if self.mission:
            mission = str(Path(self.mission).expanduser().resolve())
            simulator["mission_file"] = mission
            passive["mission_file"] = mission
        if self.plant_params:
            simulator["plant_params_file"] = str(Path(self.plant_params).expanduser().resolve())
        if self.scene:
            simulator["scene"] = scene_argument(self.scene)
        if self.records("/fpr/state_truth"):
            simulator["min_truth_subscribers"] = 1  # the recorder: lockstep waits for it, the bag holds step 0
        # A recording is evaluated on every step (fpr-demo's tables): the logs hold them, a block per message.
        if self.records("/fpr/plant_log"):
            simulator["plant_log_steps"] = LOG_BLOCK_STEPS
        if self.records("/fpr/reference_log"):
            passive["reference_log_steps"] = LOG_BLOCK_STEPS
        if self.monitored:
            simulator["min_status_subscribers"] = 1  # so the monitor sees the simulated time from step 0
        overrides = {"simulator": simulator, "passive_controller": passive}
        if not self.lockstep:  # nothing waits for the controllers: they act on the newest state only
            passive["lockstep"] = False
            overrides[ATTITUDE_GROUP] = {"lockstep": False}
        if self.view:
            overrides["viewer"] = {"plant_params_file": simulator.get("plant_params_file", "")}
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
            overrides.setdefault(ATTITUDE_GROUP, {})["use_sim_time"] = True
            passive["use_sim_time"] = True
            overrides["recorder"] = {"use_sim_time": True}
        setup = self.px4_setup()
        if setup is not None:
            simulator["px4_sitl_file"] = setup.px4_sitl_file
            # PX4 flies the attitudes: the controllers' torques are unused, and their attitude observer would
            # only saturate on a drone that does not follow them.
            overrides.setdefault(ATTITUDE_GROUP, {})["control.attitude_observer_gain"] = 0.0
            overrides["mavlink_bridge"] = dict(setup.bridge_parameters)
        return overrides

    def vehicle_overrides(self) -> dict[str, dict[str, Any]]:
        """Backend px4: what a flight on vehicles takes from these options (no simulator, no plant, no noise)."""
        passive: dict[str, Any] = {"mission_file": str(Path(self.mission).expanduser().resolve())
                                   if self.mission else "none", "lockstep": False}  # vehicles wait for nobody
        overrides: dict[str, dict[str, Any]] = {"passive_controller": passive,
                                                ATTITUDE_GROUP: {"control.attitude_observer_gain": 0.0,
                                                                 "lockstep": False}}
        if self.use_sim_time or self.scene:
            raise ValueError(f"backend 'px4' flies vehicles on the wall clock in the real world: no "
                             f"{'--use-sim-time' if self.use_sim_time else '--scene'}")
        if self.records("/fpr/reference_log"):
            passive["reference_log_steps"] = LOG_BLOCK_STEPS
        return overrides

    def records(self, topic: str) -> bool:
        """Whether the recorder of these options records `topic` (its default list holds every fpr topic)."""
        return bool(self.record) and (not self.record_topics or topic in self.record_topics)

    def nodes(self, params_file: ParamsFiles = None) -> list[NodeSpec]:
        """The ROS nodes of the stack these options describe."""
        return stack_description(params_file, self.overrides(params_file), record=self.record or None,
                                 record_topics=self.record_topics,
                                 ros_arguments=("--log-level", self.log_level) if self.log_level else (),
                                 backend=self.backend, bridge_params_file=self.bridge_params or None,
                                 layout=self.layout, view=self.view)

    def processes(self) -> list[ProcessSpec]:
        """The processes besides the ROS nodes: the three PX4 instances with px4_sitl and a px4_bin, else none."""
        setup = self.px4_setup()
        if setup is None or not self.px4_bin:
            return []
        run_dir = self.px4_run_dir or Path(tempfile.gettempdir()) / f"fpr-px4-{os.getpid()}"
        return px4_processes(self.px4_bin, run_dir, setup)


def scene_argument(scene: str) -> str:
    """The simulator's `scene` for a user's: a file's absolute path, else the shipped scene's name, once it reads
    (ParameterError, a ValueError, naming what is wrong: a missing file, an unknown key, a value out of range)."""
    from fpr_sim.plant.scene import load_scene

    load_scene(scene)
    path = Path(scene).expanduser()
    return str(path.resolve()) if path.is_file() else scene


def params_files(params_file: ParamsFiles = None) -> tuple[str, ...]:
    """The absolute paths of `params_file` (one file or several, in order; none: the shipped params.yaml)."""
    files = [params_file] if isinstance(params_file, (str, Path)) else list(params_file or ())
    return tuple(str(Path(f).expanduser().resolve()) for f in files if f) or (default_params_file(),)


def control_rate_hz(params_file: ParamsFiles = None) -> float:
    """control.rate_hz of a parameter file, or of files laid over in order (default: the shipped one);
    ParameterError if one is unreadable."""
    from fpr_control.common.parameters import RobotParameters

    return RobotParameters.from_yaml(*params_files(params_file)).control_rate_hz


def default_params_file(name: str = PARAMS_FILE_NAME) -> str:
    """A shipped file of fpr_bringup's or fpr_control's `config/` (default params.yaml, fpr_control's)."""
    from fpr_control.common.config_files import config_path

    return str(config_path(name, "fpr_bringup", "fpr_control"))


def stack_description(params_file: ParamsFiles = None,
                      overrides: Mapping[str, Mapping[str, Any]] | None = None,
                      record: str | Path | None = None,
                      record_topics: Iterable[str] = (),
                      ros_arguments: Iterable[str] = (),
                      backend: str = "simulator",
                      bridge_params_file: str | Path | None = None,
                      layout: str = DEFAULT_LAYOUT, view: bool = False) -> list[NodeSpec]:
    """The nodes of the stack, in start order.

    params_file: the ROS 2 parameter file every node gets, or files laid over in order (default: the shipped
        params.yaml).
    overrides: inline parameters per node, keyed by node label ('simulator', 'passive_controller',
        'drone2/attitude_controller', 'recorder'), by 'attitude_controller' (all three drones) or
        by '*' (every node); later, more specific keys win ('*' < group < label).
    record: a folder to record to; adds the recorder node (parameter `output`).
    record_topics: the recorder's topics (default: its own list).
    ros_arguments: extra `--ros-args` arguments for every node.
    backend: 'simulator', or 'px4_sitl': px4_simulator in place of the simulator and the MAVLink bridge
        (label 'mavlink_bridge', given `bridge_params_file` instead of the robot's file) after the controllers.
    layout: one of LAYOUTS (module docstring); 'single' needs the simulator backend.
    view: add the viewer node (label 'viewer', fpr_sim), which draws the ground truth in the browser.
    """
    check_backend_and_layout(backend, layout)
    params = params_files(params_file)
    overrides = {key: dict(value) for key, value in (overrides or {}).items()}
    extra = tuple(ros_arguments)

    def spec(package: str, executable: str, name: str, namespace: str = "", base: Mapping[str, Any] = (),
             group: str | None = None, files: tuple[str, ...] = params, remaps: tuple[str, ...] = ()) -> NodeSpec:
        label = f"{namespace.strip('/')}/{name}" if namespace else name
        merged: dict[str, Any] = dict(base)
        # '*' holds robot parameters: not for a node that is not given the robot's file (the bridge).
        for key in (ALL_NODES if params[0] in files else None, group, label):
            if key is not None:
                merged.update(overrides.pop(key, {}) if key == label else overrides.get(key, {}))
        return NodeSpec(package=package, executable=executable, name=name, namespace=namespace,
                        params_files=files, parameters=tuple(merged.items()), ros_arguments=(*remaps, *extra))

    px4 = backend in ("px4_sitl", "px4")
    source = (spec("fpr_control", "state_estimator", "state_estimator") if backend == "px4" else
              spec("fpr_sim", "px4_simulator" if backend == "px4_sitl" else "simulator", "simulator"))
    nodes = [source, spec("fpr_control", "passive_controller", "passive_controller")]
    nodes += [spec("fpr_control", "attitude_controller", "attitude_controller", f"/drone{index}",
                   {"drone_index": index}, group=ATTITUDE_GROUP) for index in (1, 2, 3)]
    if layout == "composed":
        nodes[1:5] = [compose(nodes[1:5], "fpr_control", "controllers")]
    elif layout == "single":
        nodes[0:5] = [compose(nodes[0:5], "fpr_bringup", "fpr_stack")]
    if px4:
        bridge = str(Path(bridge_params_file).expanduser().resolve()) if bridge_params_file else \
            default_params_file(BRIDGE_PARAMS_FILE_NAME)
        nodes.append(spec("fpr_bringup", "mavlink_bridge", "mavlink_bridge", files=(bridge,),
                          remaps=PX4_CLOCK_REMAP if backend == "px4_sitl" else ()))
    if view:
        nodes.append(spec("fpr_sim", "viewer", "viewer"))
    if record:
        nodes.append(spec("fpr_bringup", "recorder", "recorder", base=recorder_parameters(record, record_topics)))
    refuse_unknown_overrides(overrides, nodes, bool(record), view)
    return nodes


def recorder_parameters(record: str | Path, record_topics: Iterable[str]) -> dict[str, Any]:
    """The recorder's inline parameters: its output folder, and its topics if given (else its own list)."""
    parameters: dict[str, Any] = {"output": str(Path(record).expanduser().resolve())}
    topics = list(record_topics)
    if topics:
        parameters["topics"] = topics
    return parameters


def check_backend_and_layout(backend: str, layout: str) -> None:
    """ValueError for an unknown backend or layout, or a layout the backend cannot run in."""
    if backend not in BACKENDS:
        raise ValueError(f"backend '{backend}': expected one of {', '.join(BACKENDS)}")
    if layout not in LAYOUTS:
        raise ValueError(f"layout '{layout}': expected one of {', '.join(LAYOUTS)}")
    if layout == "single" and backend != "simulator":
        raise ValueError(f"layout 'single' runs the suite's simulator in the controllers' process; backend "
                         f"'{backend}' needs layout 'separate' or 'composed'")


def refuse_unknown_overrides(left: dict, nodes: Sequence[NodeSpec], recording: bool, view: bool) -> None:
    """ValueError if an override no node took (`left`: each node took out its label's) names a node not in the
    stack; the recorder's and the viewer's are ignored when that node is not asked for."""
    unknown = sorted(key for key in left if key not in (ALL_NODES, ATTITUDE_GROUP)
                     and (key != "recorder" or recording) and (key != "viewer" or view))
    if unknown:
        raise ValueError(f"overrides name unknown nodes {unknown}; known: {[n.label for n in nodes]}, "
                         f"'{ATTITUDE_GROUP}', '{ALL_NODES}'")


def compose(members: Sequence[NodeSpec], package: str, executable: str) -> NodeSpec:
    """One process (`package`/`executable`) running `members`, which share params files and ROS arguments:
    each member's inline parameters go into a parameter file of the process, in the member's own section."""
    sections = {f"/{member.label}": {"ros__parameters": dict(member.parameters)}
                for member in members if member.parameters}
    import hashlib

    import yaml

    class NoAliases(yaml.SafeDumper):  # rcl's parameter parser refuses YAML anchors (a list shared by two nodes)
        def ignore_aliases(self, data) -> bool:
            return True

    text = ("# written by fpr_bringup.stack.compose: the inline parameters of each node of this process\n"
            + yaml.dump(sections, Dumper=NoAliases, sort_keys=False, default_flow_style=None))
    # Named after its content: describing another stack never rewrites the file of a process still starting.
    folder = Path(tempfile.gettempdir()) / f"fpr-stack-{os.getpid()}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{executable}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.yaml"
    if not path.exists():
        path.write_text(text, encoding="utf-8")
    return NodeSpec(package=package, executable=executable, name=executable,
                    params_files=(*members[0].params_files, str(path)), ros_arguments=members[0].ros_arguments,
                    members=tuple(member.label for member in members))


def describe(nodes: Iterable[NodeSpec | ProcessSpec]) -> str:
    """A human-readable listing (the output of `fpr-launch --list`)."""
    lines = []
    for node in nodes:
        if isinstance(node, ProcessSpec):
            lines.append(f"{node.label}: {' '.join(node.argv)}")
            lines += [f"    in {node.cwd}"] if node.cwd else []
            lines += [f"    env {name}={value}" for name, value in node.env]
            continue
        lines.append(f"{node.label}: {node.package}/{node.executable}  namespace {node.namespace or '/'}")
        if node.members:
            lines.append(f"    nodes {', '.join(node.members)}")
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


__all__ = ["NodeSpec", "ProcessSpec", "Px4Setup", "StackOptions", "stack_description", "default_params_file",
           "describe", "format_parameter", "px4_sitl_setup", "px4_processes", "compose", "ATTITUDE_GROUP", "ALL_NODES",
           "BACKENDS", "LAYOUTS", "DEFAULT_LAYOUT"]
