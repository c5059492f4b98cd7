"""The recorder node: writes topics, still serialised (CDR), to an MCAP file in rosbag2 layout.

A recording is a folder holding `metadata.yaml` (rosbag2 bag information, version 8,
storage_identifier mcap) and `<folder name>_0.mcap` (profile ros2; channels with message encoding
`cdr`, schemas in `ros2msg` encoding: the .msg text of the type followed by each dependency's
text after a line of 80 '=' and `MSG: pkg/Name`, as rosbag2's MCAP plugin writes them). It opens in
Foxglove Studio and PlotJuggler, and `ros2 bag play` / `ros2 bag info` read it on a full install.

* Subscriptions are `raw=True`: the node never deserialises a message, it only copies bytes.
* Log time = the simulation time of the message, as `ros2 bag record --use-sim-time` records:
  its header stamp (step * dt, set by the simulator) for types whose first field is a
  std_msgs/Header or a builtin_interfaces/Time (e.g. /clock), else the latest stamp received on
  any topic (`SimulationClock`; 0 before the first). So a replay and Foxglove's timeline run at
  the simulation's pace, whatever the lockstep's speed. Publish time = the wall clock (ns since
  the epoch) at reception, as rosbag2 keeps the send time there: what a real-time factor needs.
* QoS: the control topics (state, ground truth, reference, per-drone state/setpoint/command) are
  read with fpr_control.ros_interface.CONTROL_QOS (RELIABLE, VOLATILE, KEEP_LAST) but a deeper
  queue (parameter `queue_depth`, default 1000): compatible with every publisher of the stack,
  and a burst of 1 kHz messages is buffered instead of dropped while the recorder catches up.
  Other topics: RELIABLE, VOLATILE, same depth (BEST_EFFORT if their publishers are).
* Start of a lockstep run: the simulator waits for a subscriber of /fpr/state_truth before its
  step 0 (`min_truth_subscribers`), so the recorder subscribes to that topic last, once each of
  its other control topics has matched a publisher, and GATE_SETTLE_S later (the publisher's side
  of a match is a discovery message of its own). A discovery that is slow for one pair of
  processes then delays the start instead of costing the bag the first steps of a topic (best
  effort: only the publishers know when they match). If some control topic has no publisher
  after `match_timeout_s`, the recorder warns, naming it, and subscribes anyway (0 = subscribe to
  everything at once). Its timers run on the steady clock, so under use_sim_time they do not
  wait for a /clock that only starts with the lockstep.
* SIGINT / SIGTERM: the node stops taking messages, finishes the MCAP file (summary, index) and
  writes metadata.yaml, so the recording is complete and readable; then exits 0.

Parameters: `output` (folder, required; must not hold a recording unless `overwrite`), `topics`
(string array: 'name' or 'name:pkg/msg/Type'; default: every fpr topic but the markers),
`queue_depth`, `compression` ('zstd', 'lz4' or 'none'), `overwrite`, `match_timeout_s` (default 10).

`read_recording(folder)` reads a recording back: topic -> [(log_time_ns, decoded message)];
`publish_times(folder, topic)` the wall-clock reception times of one topic.
"""
from __future__ import annotations

import re
import shutil
import signal
import struct
import sys
import time
from pathlib import Path
from typing import Any, Iterable

import yaml

GATE_TOPIC = "/fpr/state_truth"  # the topic whose subscriber the lockstep simulator waits for
GATE_SETTLE_S = 0.5  # after the recorder's readers matched: time for the publishers to match them too
METADATA_VERSION = 8  # rosbag2 bag information format (Jazzy reads 1..9)
SEPARATOR = "=" * 80

DEFAULT_TOPICS: dict[str, str] = {
    "/fpr/state": "fpr_msgs/msg/RobotState",
    "/fpr/state_truth": "fpr_msgs/msg/RobotState",
    "/fpr/reference": "fpr_msgs/msg/PassiveReference",
    "/fpr/controller_status": "fpr_msgs/msg/ControllerStatus",
    **{f"/drone{i}/state": "fpr_msgs/msg/DroneState" for i in (1, 2, 3)},
    **{f"/drone{i}/setpoint": "fpr_msgs/msg/AttitudeSetpoint" for i in (1, 2, 3)},
    **{f"/drone{i}/command": "fpr_msgs/msg/DroneCommand" for i in (1, 2, 3)},
    "/fpr/platform_pose": "geometry_msgs/msg/PoseStamped",
    **{f"/drone{i}/pose": "geometry_msgs/msg/PoseStamped" for i in (1, 2, 3)},
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
KNOWN_TYPES: dict[str, str] = {**DEFAULT_TOPICS, "/fpr/markers": "visualization_msgs/msg/MarkerArray"}
CONTROL_TOPICS = frozenset({"/fpr/state", "/fpr/state_truth", "/fpr/reference",
                            *(f"/drone{i}/{name}" for i in (1, 2, 3) for name in ("state", "setpoint", "command"))})

PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                             "int32", "uint32", "int64", "uint64", "string", "wstring"})


class RecorderError(Exception):
    """A configuration the recorder refuses (exit code 2)."""


# ---------------------------------------------------------------------- message definitions
def _split_type(type_name: str) -> tuple[str, str]:
    """'pkg/msg/Name' or 'pkg/Name' -> ('pkg', 'Name')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise RecorderError(f"'{type_name}' is not a message type name (expected pkg/msg/Name)")


def msg_file(type_name: str) -> Path:
    """The installed .msg file of a message type (share/<pkg>/msg/<Name>.msg)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    package, name = _split_type(type_name)
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    except PackageNotFoundError as error:
        raise RecorderError(f"message package '{package}' not found (type {type_name})") from error
    if not path.is_file():
        raise RecorderError(f"no message definition for {type_name}: {path} missing")
    return path


def field_types(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text, as 'pkg/Name', in order of appearance."""
    found = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        base = re.sub(r"\[.*?\]$", "", token)  # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)  # bounded strings: string<=10
        if base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            dependency_package, name = _split_type(base)
        else:
            dependency_package, name = package, base
        found.append(f"{dependency_package}/{name}")
    return found


def message_definition(type_name: str) -> str:
    """The concatenated ros2msg schema text of a type with all its dependencies (rosbag2 / mcap_ros2 layout)."""
    package, name = _split_type(type_name)
    top = msg_file(type_name).read_text()
    parts = [top.rstrip("\n")]
    seen: set[str] = {f"{package}/{name}"}

    def visit(text: str, owner_package: str) -> None:
        for dependency in field_types(text, owner_package):
            if dependency in seen:
                continue
            seen.add(dependency)
            dependency_text = msg_file(dependency).read_text()
            parts.append(f"{SEPARATOR}\nMSG: {dependency}\n{dependency_text.rstrip(chr(10))}")
            visit(dependency_text, dependency.split("/")[0])

    visit(top, package)
    return "\n".join(parts) + "\n"


def type_description_hash(type_name: str) -> str:
    """RIHS01 hash of the type from its installed .json description ('' if unavailable)."""
    import json

    try:
        path = msg_file(type_name).with_suffix(".json")
        for entry in json.loads(path.read_text()).get("type_hashes", []):
            if entry.get("type_name") == type_name:
                return entry.get("hash_string", "")
    except (RecorderError, OSError, ValueError):
        pass
    return ""


def stamp_reader(type_name: str):
    """A function raw CDR bytes -> header stamp in ns, if the type's first field is a Header or a Time; else None."""
    for raw in msg_file(type_name).read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or "=" in line:
            continue  # comments and constants take no room in the message
        if line.split()[0] not in ("std_msgs/Header", "builtin_interfaces/Time"):
            return None
        little, big = struct.Struct("<iI"), struct.Struct(">iI")

        def read(data: bytes) -> int | None:
            if len(data) < 12:
                return None
            sec, nanosec = (little if data[1] == 1 else big).unpack_from(data, 4)
            return max(sec, 0) * 1_000_000_000 + nanosec

        return read
    return None


def qos_yaml(profiles: Iterable[Any]) -> str:
    """rosbag2's `offered_qos_profiles` string (YAML list, integer enums as in metadata version 8)."""
    entries = []
    for qos in profiles:
        def duration(value) -> dict:
            nanoseconds = int(getattr(value, "nanoseconds", 0))
            if nanoseconds <= 0 or nanoseconds >= 2**63 - 1:  # 'infinite'/unspecified, as rosbag2 writes it
                return {"sec": 9223372036, "nsec": 854775807}
            return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}
        entries.append({"history": int(qos.history), "depth": int(qos.depth), "reliability": int(qos.reliability),
                        "durability": int(qos.durability), "deadline": duration(qos.deadline),
                        "lifespan": duration(qos.lifespan), "liveliness": int(qos.liveliness),
                        "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
                        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions)})
    return yaml.safe_dump(entries, sort_keys=False, default_flow_style=False) if entries else ""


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
    """One rosbag2 MCAP recording: register topics, add raw CDR messages, close() writes the summary and metadata."""

    def __init__(self, folder: str | Path, compression: str = "zstd", overwrite: bool = False) -> None:
        from mcap.writer import CompressionType, Writer

        self.folder = Path(folder).expanduser().resolve()
        if self.folder.exists() and any(self.folder.iterdir()):
            if not overwrite:
                raise RecorderError(f"output folder {self.folder} is not empty (set overwrite:=true to replace it)")
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.folder.name}_0.mcap"
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise RecorderError(f"compression '{compression}' unknown; expected one of {sorted(kinds)}")
        self._stream = open(self.folder / self.file_name, "wb")
        self._writer = Writer(self._stream, compression=kinds[compression])
        self._writer.start(profile="ros2", library="fpr_bringup recorder (rosbag2 layout)")
        self.compression = "" if compression == "none" else compression
        self.topics: dict[str, dict[str, Any]] = {}  # name -> type, channel, count, qos, hash
        self._schemas: dict[str, int] = {}
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos: str = "") -> None:
        if topic in self.topics:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(type_name, "ros2msg",
                                                                    message_definition(type_name).encode())
        self.topics[topic] = {"type": type_name, "channel": None, "count": 0, "qos": offered_qos,
                              "hash": type_description_hash(type_name)}

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None) -> None:
        entry = self.topics[topic]
        if entry["channel"] is None:  # the channel is written with the first message, once its QoS is known
            entry["channel"] = self._writer.register_channel(
                topic, "cdr", self._schemas[entry["type"]],
                {"offered_qos_profiles": entry["qos"], "topic_type_hash": entry["hash"]})
        entry["count"] += 1
        self._writer.add_message(entry["channel"], log_time, data,
                                 log_time if publish_time is None else publish_time, entry["count"])
        if self.first_ns is None or log_time < self.first_ns:
            self.first_ns = log_time
        if self.last_ns is None or log_time > self.last_ns:
            self.last_ns = log_time

    @property
    def message_count(self) -> int:
        return sum(entry["count"] for entry in self.topics.values())

    def metadata(self) -> dict:
        start = self.first_ns or 0
        duration = (self.last_ns - self.first_ns) if self.first_ns is not None else 0
        count = self.message_count
        return {"rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": entry["type"], "serialization_format": "cdr",
                                    "offered_qos_profiles": entry["qos"], "type_description_hash": entry["hash"]},
                 "message_count": entry["count"]} for name, entry in self.topics.items()],
            "compression_format": "",  # chunk compression lives inside the MCAP file, as rosbag2 does it
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": {},
            "ros_distro": "jazzy",
        }}

    def close(self) -> Path:
        """Finish the MCAP file (summary and indexes) and write metadata.yaml; idempotent."""
        if not self.closed:
            self.closed = True
            self._writer.finish()
            self._stream.close()
            (self.folder / "metadata.yaml").write_text(yaml.safe_dump(self.metadata(), sort_keys=False))
        return self.folder


# ---------------------------------------------------------------------- reading
def read_recording(folder: str | Path, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """A recording's messages: topic -> [(log_time_ns, decoded message)], in log-time order.

    `topics` limits the decoding to those topics (decoding is the slow part). Messages are the
    mcap_ros2 dynamic classes: fields as attributes (msg.header.stamp.sec, msg.q, msg.torque.x)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    folder = Path(folder)
    files = [folder / name for name in read_metadata(folder)["relative_file_paths"]] \
        if (folder / "metadata.yaml").is_file() else sorted(folder.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no MCAP file in {folder}")
    wanted = None if topics is None else list(topics)
    out: dict[str, list[tuple[int, Any]]] = {name: [] for name in wanted} if wanted else {}
    for path in files:
        with open(path, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages(topics=wanted,
                                                                                    log_time_order=True):
                out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def publish_times(folder: str | Path, topic: str) -> list[int]:
    """The publish times (the recorder's wall clock at reception, ns) of `topic`'s messages, in log-time order."""
    from mcap.reader import make_reader

    folder = Path(folder)
    times: list[int] = []
    for name in read_metadata(folder)["relative_file_paths"]:
        with open(folder / name, "rb") as stream:
            times += [message.publish_time for _schema, _channel, message
                      in make_reader(stream).iter_messages(topics=[topic], log_time_order=True)]
    return times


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
        topics[name] = type_name.strip() or KNOWN_TYPES.get(name)
    if not topics:
        raise RecorderError("no topics to record")
    return topics


def message_class(type_name: str):
    import importlib

    package, name = _split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as error:
        raise RecorderError(f"message type {type_name} cannot be imported: {error}") from error


def make_node_class():
    from fpr_control.ros_interface import CONTROL_QOS, declare, refuse_unknown_parameters
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    class RecorderNode(Node):
        def __init__(self, **kwargs) -> None:
            super().__init__("recorder", **kwargs)
            output = declare(self, "output", "", "recording folder (required; must not hold files unless overwrite)")
            entries = declare(self, "topics", [f"{n}:{t}" for n, t in DEFAULT_TOPICS.items()],
                              "topics to record: 'name' (type discovered) or 'name:pkg/msg/Type'")
            self.queue_depth = declare(self, "queue_depth", 1000, "messages buffered per topic while the recorder "
                                       "catches up", 1, 1_000_000)
            compression = declare(self, "compression", "zstd", "chunk compression: zstd, lz4 or none")
            overwrite = declare(self, "overwrite", False, "replace a recording already in the output folder")
            self.match_timeout = declare(self, "match_timeout_s", 10.0, f"seconds to wait, before subscribing to "
                                         f"{GATE_TOPIC}, for the other control topics to match a publisher (0: "
                                         "subscribe to everything at once)", 0.0, 3600.0)
            refuse_unknown_parameters(self)
            if not output:
                raise RecorderError("parameter 'output' (the recording folder) is required")
            self.wanted = parse_topics(entries)
            for name, type_name in self.wanted.items():
                if type_name:
                    message_definition(type_name)  # refuse a bad type before opening the file
            self.bag = BagWriter(output, compression, overwrite)
            self.control_qos = QoSProfile(reliability=CONTROL_QOS.reliability, durability=CONTROL_QOS.durability,
                                          history=HistoryPolicy.KEEP_LAST,
                                          depth=max(CONTROL_QOS.depth, self.queue_depth))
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
            if self.gated:
                self.bag.add_topic(GATE_TOPIC, self.wanted[GATE_TOPIC])  # listed even if the gate never opens
                self.gate_deadline = time.monotonic() + self.match_timeout
                self.matched_since: float | None = None
                self.gate_timer = self.create_timer(0.02, self.open_gate, clock=steady)
            if not self.all_typed_topics_subscribed():
                self.discovery_timer = self.create_timer(0.5, self.discover, clock=steady)
            self.get_logger().info(f"recording {len(self.wanted)} topics to {self.bag.folder / self.bag.file_name}")

        def subscribe(self, name: str, type_name: str, best_effort: bool = False) -> None:
            qos = self.control_qos if name in CONTROL_TOPICS else self.other_qos
            if best_effort:
                qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                                 history=HistoryPolicy.KEEP_LAST, depth=self.queue_depth)
            self._stamp_readers[name] = stamp_reader(type_name)
            self.bag.add_topic(name, type_name, self.offered_qos(name))
            self.subscriptions_by_topic[name] = self.create_subscription(
                message_class(type_name), name, lambda data, topic=name: self.on_message(topic, data), qos, raw=True)

        def offered_qos(self, name: str) -> str:
            try:
                return qos_yaml(info.qos_profile for info in self.get_publishers_info_by_topic(name))
            except Exception:  # noqa: BLE001 - graph queries are best effort
                return ""

        def held_back(self, name: str) -> bool:
            return self.gated and name == GATE_TOPIC and name not in self.subscriptions_by_topic

        def all_typed_topics_subscribed(self) -> bool:
            """Every wanted topic subscribed (or given up on), but the held-back gate topic: discovery is done."""
            return all(name in self.subscriptions_by_topic or self.held_back(name) for name in self.wanted)

        def open_gate(self) -> None:
            """Subscribe to GATE_TOPIC GATE_SETTLE_S after every other control topic has a matched publisher, or
            on timeout. (Control topics are all in KNOWN_TYPES, so they are subscribed from the start.)"""
            unmatched = [name for name, subscription in self.subscriptions_by_topic.items()
                         if name in CONTROL_TOPICS and subscription is not None
                         and subscription.get_publisher_count() == 0]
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
            for name, type_name in self.wanted.items():
                if (name in self.subscriptions_by_topic or self.held_back(name) or name not in known
                        or not known[name]):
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
            entry = self.bag.topics[topic]
            if entry["channel"] is None and not entry["qos"]:
                entry["qos"] = self.offered_qos(topic)  # a publisher exists now: record what it offers
            reader = self._stamp_readers.get(topic)
            self.bag.write(topic, data, self.clock.log_time(reader(data) if reader is not None else None), now)

        def close(self) -> Path:
            self.stopping = True
            # publishers seen during the run: fill in QoS for topics that had none at subscription time
            for name, entry in self.bag.topics.items():
                if not entry["qos"]:
                    entry["qos"] = self.offered_qos(name)
            folder = self.bag.close()
            self.get_logger().info(f"recording closed: {self.bag.message_count} messages in {folder}")
            return folder

    return RecorderNode


def main(args=None) -> int:
    import rclpy
    from fpr_control.parameters import ParameterError
    from fpr_control.ros_interface import init_ros

    if not init_ros(args, "recorder"):
        return 2
    stop = {"signal": None}

    def on_signal(signum, _frame) -> None:
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        node = make_node_class()()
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
