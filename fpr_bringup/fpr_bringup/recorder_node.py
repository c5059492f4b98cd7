"""The recorder node: writes topics, still serialised (CDR), to a rosbag2 recording (MCAP storage) on the simulation
clock.

The recording is written by `rosbags.rosbag2.Writer` (metadata.yaml version 8, MCAP storage, zstd
chunks unless `compression:=none`): a folder holding `metadata.yaml` and `<folder name>.mcap`
(profile ros2, channels `cdr`, schemas `ros2msg` with every dependency, RIHS01 type hashes,
offered QoS). The message definitions come from rosbags' Jazzy type store, completed from the
installed .msg files for the types it does not hold (fpr_msgs, a user's package). It opens in
Foxglove Studio and PlotJuggler, and `ros2 bag play` / `ros2 bag info` read it on a full install.
What is this suite's own:

* Subscriptions are `raw=True`: the node never deserialises a message, it only copies bytes.
* Log time = the simulation time of the message, as `ros2 bag record --use-sim-time` records:
  its header stamp for the topics the suite stamps with simulation time (step * dt: every
  default topic but /diagnostics, whose stamps are each node's own clock, the wall clock for the
  simulator) when their type's first field is a std_msgs/Header or a builtin_interfaces/Time
  (e.g. /clock); for any other message the latest such stamp received (`SimulationClock`; 0
  before the first). So a replay and Foxglove's timeline run at the simulation's pace, whatever
  the lockstep's speed.
* The wall clock: rosbags writes the publish time equal to the log time, so the recorder keeps
  the wall clock (ns since the epoch) at which each ground-truth state arrived on a channel of its
  own, WALL_CLOCK_TOPIC (rosgraph_msgs/Clock, logged at that state's simulation time): what a
  real-time factor needs (`reception_times`).
* QoS: the critical-path topics (state, per-drone setpoint/command) are read with
  fpr_control.interface.ros_interface.CONTROL_QOS (BEST_EFFORT, VOLATILE, KEEP_LAST, as they are published)
  but a deeper queue (parameter `queue_depth`, default 1000), so a burst of 1 kHz messages is
  buffered instead of dropped while the recorder catches up. Other topics, the ground truth and
  the reference among them: RELIABLE, VOLATILE, same depth (BEST_EFFORT if their publishers are); the
  latched scene markers (LATCHED_TOPICS) TRANSIENT_LOCAL, so the recording holds the scene whenever it matched.
* Start of a lockstep run: the simulator waits for a subscriber of /fpr/state_truth before its
  step 0 (`min_truth_subscribers`), so the recorder subscribes to that topic last, once each of
  its other control topics has matched a publisher, and GATE_SETTLE_S later (the publisher's side
  of a match is a discovery message of its own). A discovery that is slow for one pair of
  processes then delays the start instead of costing the bag the first steps of a topic (best
  effort: only the publishers know when they match). If some control topic has no publisher
  after `match_timeout_s`, the recorder warns, naming it, and subscribes anyway (0 = subscribe to
  everything at once). Its timers run on the steady clock, so under use_sim_time they do not
  wait for a /clock that only starts with the lockstep.
* SIGINT / SIGTERM: the node stops taking messages and closes the writer (MCAP summary and index,
  metadata.yaml), so the recording is complete and readable; then exits 0.

Parameters: `output` (folder, required; must not hold a recording unless `overwrite`), `topics`
(string array: 'name' or 'name:pkg/msg/Type'; default: every fpr topic, the markers included),
`queue_depth`, `compression` ('zstd' or 'none'), `overwrite`, `match_timeout_s` (default 10).

`read_recording(folder)` reads a recording back: topic -> [(log_time_ns, decoded message)], decoded
by rosbags from the definitions embedded in the file; `reception_times(folder)` the wall-clock
reception times of the ground-truth states.
"""
from __future__ import annotations

import os
import shutil
import signal
import struct
import sys
import time
from pathlib import Path
from typing import Any, Iterable

import rclpy
import yaml
from fpr_control.common.parameters import ParameterError
from fpr_control.interface.ros_interface import (CONTACT_ESTIMATE_TOPIC, CONTACT_WRENCH_TOPIC, CONTROL_QOS,
                                       DIAGNOSTICS_TOPIC, LATCHED_QOS, MARKERS_TOPIC, PLANT_LOG_TOPIC,
                                       PLATFORM_POSE_TOPIC, REFERENCE_LOG_TOPIC, REFERENCE_TOPIC, SCENE_MARKERS_TOPIC,
                                       STATE_TOPIC, STATUS_TOPIC, TRUTH_TOPIC, declare, drone_topic, init_ros,
                                       refuse_unknown_parameters)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

GATE_TOPIC = TRUTH_TOPIC  # the topic whose subscriber the lockstep simulator waits for
GATE_SETTLE_S = 0.5  # after the recorder's readers matched: time for the publishers to match them too
METADATA_VERSION = 8  # rosbag2 bag information format with integer QoS enums (Jazzy reads 1..9)
WALL_CLOCK_TOPIC = "/fpr/recorder/wall_clock"  # the recorder's own: when each ground-truth state arrived
WALL_CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DRONES = (1, 2, 3)

DEFAULT_TOPICS: dict[str, str] = {
    STATE_TOPIC: "fpr_msgs/msg/RobotState",
    TRUTH_TOPIC: "fpr_msgs/msg/RobotState",
    REFERENCE_TOPIC: "fpr_msgs/msg/PassiveReference",
    PLANT_LOG_TOPIC: "fpr_msgs/msg/PlantLog",
    REFERENCE_LOG_TOPIC: "fpr_msgs/msg/ReferenceLog",
    STATUS_TOPIC: "fpr_msgs/msg/ControllerStatus",
    **{drone_topic(i, "state"): "fpr_msgs/msg/DroneState" for i in DRONES},
    **{drone_topic(i, "setpoint"): "fpr_msgs/msg/AttitudeSetpoint" for i in DRONES},
    **{drone_topic(i, "command"): "fpr_msgs/msg/DroneCommand" for i in DRONES},
    PLATFORM_POSE_TOPIC: "geometry_msgs/msg/PoseStamped",
    **{drone_topic(i, "pose"): "geometry_msgs/msg/PoseStamped" for i in DRONES},
    MARKERS_TOPIC: "visualization_msgs/msg/MarkerArray",
    SCENE_MARKERS_TOPIC: "visualization_msgs/msg/MarkerArray",
    CONTACT_WRENCH_TOPIC: "geometry_msgs/msg/WrenchStamped",
    CONTACT_ESTIMATE_TOPIC: "geometry_msgs/msg/WrenchStamped",
    "/clock": "rosgraph_msgs/msg/Clock",
    DIAGNOSTICS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
}
# the critical path, published BEST_EFFORT (read with CONTROL_QOS), and every topic the lockstep gate waits for
CRITICAL_PATH_TOPICS = frozenset(
    {STATE_TOPIC, *(drone_topic(i, name) for i in DRONES for name in ("setpoint", "command"))}
)
CONTROL_TOPICS = CRITICAL_PATH_TOPICS | {TRUTH_TOPIC, REFERENCE_TOPIC, PLANT_LOG_TOPIC, REFERENCE_LOG_TOPIC,
                                         *(drone_topic(i, "state") for i in DRONES)}
# published once at the start and latched (LATCHED_QOS): read TRANSIENT_LOCAL, so a recorder that matches after the
# simulator published still gets it
LATCHED_TOPICS = frozenset({SCENE_MARKERS_TOPIC})
STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")  # a first field that holds the message's time
# the topics whose stamps are simulation time (the simulator's step * dt); /diagnostics is on each node's clock
SIMULATION_STAMPED = frozenset(DEFAULT_TOPICS) - {DIAGNOSTICS_TOPIC}


class RecorderError(Exception):
    """A configuration the recorder refuses (exit code 2)."""


# ---------------------------------------------------------------------- message types
def full_type_name(type_name: str) -> str:
    """'pkg/msg/Name' or 'pkg/Name' -> 'pkg/msg/Name'."""
    parts = type_name.strip().split("/")
    if len(parts) == 3 and parts[1] == "msg" and all(parts):
        return type_name.strip()
    if len(parts) == 2 and all(parts):
        return f"{parts[0]}/msg/{parts[1]}"
    raise RecorderError(f"'{type_name}' is not a message type name (expected pkg/msg/Name)")


def msg_file(type_name: str) -> Path:
    """The installed .msg file of a message type (share/<pkg>/msg/<Name>.msg)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    package, _, name = full_type_name(type_name).split("/")
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    except PackageNotFoundError as error:
        raise RecorderError(f"message package '{package}' not found (type {type_name})") from error
    if not path.is_file():
        raise RecorderError(f"no message definition for {type_name}: {path} missing")
    return path


def _named_types(node) -> list[str]:
    """The message types a rosbags field definition refers to (itself, or an array's / sequence's element)."""
    kind, argument = node
    if kind == Nodetype.NAME:
        return [argument]
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return _named_types(argument[0])
    return []


class MessageTypes:
    """rosbags' Jazzy type store, completed on demand from the installed .msg files of the types it lacks."""

    def __init__(self) -> None:
        self.store = get_typestore(Stores.ROS2_JAZZY)

    def ensure(self, type_name: str) -> str:
        """Register `type_name` and the dependencies the store lacks, all or none; returns its 'pkg/msg/Name'."""
        name = full_type_name(type_name)
        found: dict[str, Any] = {}
        pending = [name]
        while pending:
            current = pending.pop()
            if current in self.store.fielddefs or current in found:
                continue
            text = msg_file(current).read_text()
            try:
                found.update(get_types_from_msg(text, current))
            except Exception as error:  # noqa: BLE001 - rosbags' parser errors have no common base
                raise RecorderError(f"cannot parse the definition of {current}: {error}") from error
            pending += [dependency for field in found[current][1] for dependency in _named_types(field[1])]
        self.store.register(found)  # only once every dependency is known: a half-registered type cannot be written
        return name

    def stamp_reader(self, type_name: str):
        """A function raw CDR bytes -> header stamp in ns, if the type's first field is a Header or a Time; else None.
        """
        fields = self.store.fielddefs[self.ensure(type_name)][1]
        if not fields or fields[0][1] not in [(Nodetype.NAME, stamp) for stamp in STAMP_TYPES]:
            return None
        little, big = struct.Struct("<iI"), struct.Struct(">iI")

        def read(data: bytes) -> int | None:
            if len(data) < 12:
                return None
            sec, nanosec = (little if data[1] == 1 else big).unpack_from(data, 4)  # after the 4-byte CDR header
            return max(sec, 0) * 1_000_000_000 + nanosec

        return read

    def wall_clock_message(self, wall_ns: int) -> bytes:
        """WALL_CLOCK_TOPIC's CDR message for a wall-clock time (ns since the epoch)."""
        clock = self.store.types[WALL_CLOCK_TYPE](clock=self.store.types["builtin_interfaces/msg/Time"](
            sec=wall_ns // 1_000_000_000, nanosec=wall_ns % 1_000_000_000))
        return bytes(self.store.serialize_cdr(clock, WALL_CLOCK_TYPE))


def bag_qos(profile) -> Qos:
    """An rclpy QoSProfile (a publisher's, from the graph) as rosbags' Qos; enums share rmw's values."""
    def duration(value) -> QosTime:
        nanoseconds = int(getattr(value, "nanoseconds", 0))
        if nanoseconds <= 0 or nanoseconds >= 2**63 - 1:  # 'infinite'/unspecified, as rosbag2 writes it
            return QosTime(sec=9223372036, nsec=854775807)
        return QosTime(sec=nanoseconds // 1_000_000_000, nsec=nanoseconds % 1_000_000_000)

    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)), durability=QosDurability(int(profile.durability)),
               deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class SimulationClock:
    """The log time of each message: its own stamp, or for an unstamped one the latest stamp seen (0 before any)."""

    def __init__(self) -> None:
        self.latest_ns = 0

    def log_time(self, stamp_ns: int | None) -> int:
        if stamp_ns is None:
            return self.latest_ns
        self.latest_ns = max(self.latest_ns, stamp_ns)
        return stamp_ns


# ---------------------------------------------------------------------- writing
class BagWriter:
    """One rosbag2 recording through rosbags' writer: add topics, write raw CDR messages, close().

    A topic's connection (MCAP channel, with its offered QoS) is made with its first message, once
    a publisher exists; a topic that got none is still listed in metadata.yaml, with count 0."""

    def __init__(self, folder: str | Path, compression: str = "zstd", overwrite: bool = False,
                 types: MessageTypes | None = None) -> None:
        if compression not in ("zstd", "none"):
            raise RecorderError(f"compression '{compression}' unknown; expected 'zstd' or 'none'")
        self.folder = Path(folder).expanduser().resolve()
        if self.folder.exists():
            if any(self.folder.iterdir()) and not overwrite:
                raise RecorderError(f"output folder {self.folder} is not empty (set overwrite:=true to replace it)")
            shutil.rmtree(self.folder)  # rosbags' writer creates the folder itself
        self.types = types or MessageTypes()
        self._writer = Writer(self.folder, version=METADATA_VERSION, storage_plugin=StoragePlugin.MCAP)
        if compression == "zstd":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)  # per chunk, as rosbag2
        try:
            self._writer.open()
        except (WriterError, OSError) as error:
            raise RecorderError(f"cannot create the recording {self.folder}: {error}") from error
        self.file_name = self._writer.storage.path.name
        self.topics: dict[str, dict[str, Any]] = {}  # name -> type, qos (rosbags Qos list), connection, count
        self.closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos: Iterable[Any] = ()) -> None:
        """Register a topic (its type must be known); offered_qos: its publishers' rclpy QoS profiles, if any."""
        if topic not in self.topics:
            self.topics[topic] = {"type": self.types.ensure(type_name), "qos": [], "connection": None, "count": 0}
        self.offer_qos(topic, offered_qos)

    def offer_qos(self, topic: str, offered_qos: Iterable[Any]) -> None:
        """The publishers' QoS of a topic still without connection and QoS (a later offer changes nothing)."""
        entry = self.topics[topic]
        if entry["connection"] is None and not entry["qos"]:
            entry["qos"] = [bag_qos(profile) for profile in offered_qos]

    def needs_qos(self, topic: str) -> bool:
        entry = self.topics[topic]
        return entry["connection"] is None and not entry["qos"]

    def _connection(self, topic: str):
        entry = self.topics[topic]
        if entry["connection"] is None:
            entry["connection"] = self._writer.add_connection(topic, entry["type"], typestore=self.types.store,
                                                              offered_qos_profiles=entry["qos"])
        return entry["connection"]

    def write(self, topic: str, data: bytes, log_time: int) -> None:
        self._writer.write(self._connection(topic), log_time, data)
        self.topics[topic]["count"] += 1

    @property
    def message_count(self) -> int:
        return sum(entry["count"] for entry in self.topics.values())

    def close(self) -> Path:
        """List the topics that got no message, finish the MCAP file and write metadata.yaml; idempotent."""
        if not self.closed:
            self.closed = True
            for topic in self.topics:
                self._connection(topic)
            self._writer.close()
        return self.folder


# ---------------------------------------------------------------------- reading
def read_recording(folder: str | Path, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """A recording's messages: topic -> [(log_time_ns, decoded message)], in log-time order.

    `topics` limits the decoding to those topics (decoding is the slow part). Decoded by rosbags'
    AnyReader from the definitions the recording holds (3.5 times faster than mcap_ros2 here):
    fields as attributes (msg.header.stamp.sec, msg.torque.x), numeric arrays as numpy arrays."""
    from rosbags.highlevel import AnyReader

    folder = Path(folder)
    if not (folder / "metadata.yaml").is_file():
        raise FileNotFoundError(f"no recording in {folder}: no metadata.yaml (a recorder that did not close its "
                                "recording writes none; its .mcap still opens in Foxglove)")
    wanted = None if topics is None else list(topics)
    out: dict[str, list[tuple[int, Any]]] = {name: [] for name in wanted} if wanted else {}
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, log_time, data in reader.messages(connections=connections):
            out.setdefault(connection.topic, []).append((log_time, reader.deserialize(data, connection.msgtype)))
    return out


def reception_times(folder: str | Path) -> list[int]:
    """The wall-clock times (ns since the epoch) at which the recorder received the ground-truth states.

    In the order of `read_recording(folder)[GATE_TOPIC]`: by simulation time, and among the copies
    of one re-sent state by arrival."""
    arrivals = sorted((log_time, message.clock.sec * 1_000_000_000 + message.clock.nanosec)
                      for log_time, message in read_recording(folder, [WALL_CLOCK_TOPIC])[WALL_CLOCK_TOPIC])
    return [wall for _log_time, wall in arrivals]


def read_metadata(folder: str | Path) -> dict:
    """The `rosbag2_bagfile_information` mapping of a recording's metadata.yaml."""
    return yaml.safe_load((Path(folder) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


# ---------------------------------------------------------------------- the node
def parse_topics(entries: Iterable[str]) -> dict[str, str | None]:
    """'name' or 'name:pkg/msg/Type' -> {name: type or None (to be discovered)}."""
    topics: dict[str, str | None] = {}
    for entry in entries:
        entry = entry.strip()
        if not entry:
            continue
        name, _, type_name = entry.partition(":")
        name = name if name.startswith("/") else "/" + name
        if name == WALL_CLOCK_TOPIC:
            raise RecorderError(f"{WALL_CLOCK_TOPIC} is the recorder's own channel, not a topic to record")
        topics[name] = type_name.strip() or DEFAULT_TOPICS.get(name)
    if not topics:
        raise RecorderError("no topics to record")
    return topics


def message_class(type_name: str):
    import importlib

    package, _, name = full_type_name(type_name).split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as error:
        raise RecorderError(f"message type {type_name} cannot be imported: {error}") from error


class RecorderNode(Node):
    """Subscribes (raw) to the wanted topics, the ground truth last, and writes what arrives to a BagWriter."""

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        output = declare(self, "output", "", "recording folder (required; must not hold files unless overwrite)")
        entries = declare(self, "topics", [f"{n}:{t}" for n, t in DEFAULT_TOPICS.items()],
                          "topics to record: 'name' (type discovered) or 'name:pkg/msg/Type'")
        self.queue_depth = declare(self, "queue_depth", 1000, "messages buffered per topic while the recorder "
                                   "catches up", 1, 1_000_000)
        compression = declare(self, "compression", "zstd", "chunk compression: zstd or none")
        overwrite = declare(self, "overwrite", False, "replace a recording already in the output folder")
        self.match_timeout = declare(self, "match_timeout_s", 10.0, f"seconds to wait, before subscribing to "
                                     f"{GATE_TOPIC}, for the other control topics to match a publisher (0: "
                                     "subscribe to everything at once)", 0.0, 3600.0)
        niceness = declare(self, "niceness", 10, "CPU niceness the recorder adds to its own at start (0: the "
                           "launcher's): on a small machine it yields the cores to the control loop and catches "
                           "up from its queues (queue_depth)", 0, 19)
        refuse_unknown_parameters(self)
        if not output:
            raise RecorderError("parameter 'output' (the recording folder) is required")
        if niceness:
            os.nice(niceness)
        self.wanted = parse_topics(entries)
        types = MessageTypes()
        for type_name in self.wanted.values():
            if type_name:
                types.ensure(type_name)  # refuse a bad type before creating the recording
        self.bag = BagWriter(output, compression, overwrite, types)
        self.control_qos = QoSProfile(reliability=CONTROL_QOS.reliability, durability=CONTROL_QOS.durability,
                                      history=HistoryPolicy.KEEP_LAST, depth=max(CONTROL_QOS.depth, self.queue_depth))
        self.other_qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                                    history=HistoryPolicy.KEEP_LAST, depth=self.queue_depth)
        self.subscriptions_by_topic: dict[str, Any] = {}
        self._stamp_readers: dict[str, Any] = {}
        self.clock = SimulationClock()
        self.stopping = False
        self.gated = self.match_timeout > 0.0 and bool(self.wanted.get(GATE_TOPIC))
        for name, type_name in self.wanted.items():
            if type_name and not self.held_back(name):
                self.subscribe(name, type_name)
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # not /clock: it starts only after the gate opens
        if self.wanted.get(GATE_TOPIC):
            self.bag.add_topic(GATE_TOPIC, self.wanted[GATE_TOPIC])  # listed even if the gate never opens
            self.bag.add_topic(WALL_CLOCK_TOPIC, WALL_CLOCK_TYPE)
        if self.gated:
            self.gate_deadline = time.monotonic() + self.match_timeout
            self.matched_since: float | None = None
            self.gate_timer = self.create_timer(0.02, self.open_gate, clock=steady)
        if not self.all_typed_topics_subscribed():
            self.discovery_timer = self.create_timer(0.5, self.discover, clock=steady)
        self.get_logger().info(f"recording {len(self.wanted)} topics to {self.bag.folder / self.bag.file_name}")

    def subscribe(self, name: str, type_name: str, best_effort: bool = False) -> None:
        qos = self.control_qos if name in CRITICAL_PATH_TOPICS else LATCHED_QOS if name in LATCHED_TOPICS else \
            self.other_qos
        if best_effort:
            qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST, depth=self.queue_depth)
        self._stamp_readers[name] = self.bag.types.stamp_reader(type_name) if name in SIMULATION_STAMPED else None
        self.bag.add_topic(name, type_name, self.offered_qos(name))
        self.subscriptions_by_topic[name] = self.create_subscription(
            message_class(type_name), name, lambda data, topic=name: self.on_message(topic, data), qos, raw=True)

    def offered_qos(self, name: str) -> list:
        try:
            return [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
        except Exception:  # noqa: BLE001 - graph queries are best effort
            return []

    def held_back(self, name: str) -> bool:
        return self.gated and name == GATE_TOPIC and name not in self.subscriptions_by_topic

    def all_typed_topics_subscribed(self) -> bool:
        """Every wanted topic subscribed (or given up on), but the held-back gate topic: discovery is done."""
        return all(name in self.subscriptions_by_topic or self.held_back(name) for name in self.wanted)

    def open_gate(self) -> None:
        """Subscribe to GATE_TOPIC GATE_SETTLE_S after every other control topic has a matched publisher, or
        on timeout. (Control topics are all in DEFAULT_TOPICS, so they are subscribed from the start.)"""
        unmatched = [name for name, subscription in self.subscriptions_by_topic.items()
                     if name in CONTROL_TOPICS and subscription is not None and subscription.get_publisher_count() == 0]
        now = time.monotonic()
        if unmatched:
            self.matched_since = None
            if now < self.gate_deadline:
                return
        else:
            self.matched_since = self.matched_since or now
            if now - self.matched_since < GATE_SETTLE_S:
                return
        self.destroy_timer(self.gate_timer)
        if unmatched:
            self.get_logger().warning(f"no publisher matched on {', '.join(unmatched)} within "
                                      f"{self.match_timeout:g} s; recording {GATE_TOPIC} anyway (the "
                                      "recording may miss the first messages of those topics)")
        else:
            self.get_logger().info(f"every recorded control topic has a publisher; recording {GATE_TOPIC}")
        self.subscribe(GATE_TOPIC, self.wanted[GATE_TOPIC])

    def discover(self) -> None:
        known = dict(self.get_topic_names_and_types())
        for name in self.wanted:
            if name in self.subscriptions_by_topic or self.held_back(name) or not known.get(name):
                continue
            type_name = known[name][0]
            try:
                best_effort = any(int(info.qos_profile.reliability) == int(ReliabilityPolicy.BEST_EFFORT)
                                  for info in self.get_publishers_info_by_topic(name))
                self.subscribe(name, type_name, best_effort)
                self.get_logger().info(f"discovered {name} ({type_name})")
            except RecorderError as error:
                self.get_logger().error(f"cannot record {name}: {error}")
                self.wanted[name] = type_name
                self.subscriptions_by_topic[name] = None
        if self.all_typed_topics_subscribed():
            self.destroy_timer(self.discovery_timer)

    def on_message(self, topic: str, data: bytes) -> None:
        if self.stopping:
            return
        now = time.time_ns()
        if self.bag.needs_qos(topic):
            self.bag.offer_qos(topic, self.offered_qos(topic))  # a publisher exists now: record what it offers
        reader = self._stamp_readers.get(topic)
        log_time = self.clock.log_time(reader(data) if reader is not None else None)
        self.bag.write(topic, data, log_time)
        if topic == GATE_TOPIC:
            self.bag.write(WALL_CLOCK_TOPIC, self.bag.types.wall_clock_message(now), log_time)

    def close(self) -> Path:
        self.stopping = True
        for name in self.bag.topics:  # publishers seen during the run: QoS for topics that had none so far
            if self.bag.needs_qos(name) and name != WALL_CLOCK_TOPIC:
                self.bag.offer_qos(name, self.offered_qos(name))
        folder = self.bag.close()
        self.get_logger().info(f"recording closed: {self.bag.message_count} messages in {folder}")
        return folder


def main(args=None) -> int:
    if not init_ros(args, "recorder"):
        return 2
    stop = {"signal": None}

    def on_signal(signum, _frame) -> None:
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        node = RecorderNode()
    except (RecorderError, ParameterError) as error:
        print(f"recorder: refusing to start: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while stop["signal"] is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.close()
        try:
            executor.shutdown()
        except Exception:  # noqa: BLE001
            pass
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
