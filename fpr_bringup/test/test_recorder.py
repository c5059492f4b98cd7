"""The recorder: schema text, the rosbag2 MCAP layout, and a live record / read-back of fpr messages."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.ros

N_MESSAGES = 300
TOPICS = {"/fpr/state_truth": "fpr_msgs/msg/RobotState", "/fpr/reference": "fpr_msgs/msg/PassiveReference",
          "/fpr/controller_status": "fpr_msgs/msg/ControllerStatus", "/drone2/command": "fpr_msgs/msg/DroneCommand",
          "/clock": "rosgraph_msgs/msg/Clock", "/fpr/markers": "visualization_msgs/msg/MarkerArray",
          "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
# logged at the latest simulation time the recorder saw: no stamp, or (diagnostics) a stamp on the wall clock
UNSTAMPED = ("/fpr/markers", "/diagnostics")
WALL_EPOCH_S = 1_797_000_000  # a wall-clock time (2026), as the simulator stamps its /diagnostics


def recorder_executable() -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("fpr_bringup")) / "lib" / "fpr_bringup" / "recorder")


# ---------------------------------------------------------------------- messages of each topic
def make_messages(k: int) -> dict:
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from fpr_msgs.msg import ControllerStatus, DroneCommand, PassiveReference, RobotState
    from rosgraph_msgs.msg import Clock
    from visualization_msgs.msg import Marker, MarkerArray

    stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
    state = RobotState(step=k, q=[k + 0.01 * i for i in range(18)], q_dot=[-k - 0.5 * i for i in range(18)])
    state.header.stamp, state.header.frame_id = stamp, "world"
    reference = PassiveReference(step=k, q_p=[0.1 * i + k for i in range(9)], q_p_dot=[1e-3 * k] * 9,
                                 q_p_ddot=[-1e-6 * k * i for i in range(9)])
    reference.header.stamp = stamp
    status = ControllerStatus(step=k, mission_state=("running", "done")[k % 2], mission_time=k * 1e-3,
                              singularity_margin=0.5 + k, thrust_saturated=[k % 2 == 0, True, False],
                              tracking_error=[1e-4 * i * k for i in range(9)])
    status.header.stamp = stamp
    command = DroneCommand(step=k, drone_index=2, thrust=10.0 + k * 1e-3, eta_desired=[0.1, -0.2, 1e-3 * k],
                           eta_dot_desired=[k, 0.0, -k], saturated=bool(k % 3 == 0))
    command.header.stamp, command.header.frame_id = stamp, "drone2"
    command.torque.x, command.torque.y, command.torque.z = 1e-3 * k, -2e-3 * k, 0.25
    marker = Marker(ns="platform", id=k, type=Marker.SPHERE)
    marker.header.frame_id, marker.pose.position.z = "world", 0.5 + 1e-3 * k
    diagnostics = DiagnosticArray()
    diagnostics.header.stamp = Time(sec=WALL_EPOCH_S + k, nanosec=0)
    return {"/fpr/state_truth": state, "/fpr/reference": reference, "/fpr/controller_status": status,
            "/drone2/command": command, "/clock": Clock(clock=stamp), "/fpr/markers": MarkerArray(markers=[marker]),
            "/diagnostics": diagnostics}


def assert_same(original, decoded, path: str = "") -> None:
    """Field-by-field comparison of an rclpy message and an mcap_ros2 decoded message."""
    for field in original.get_fields_and_field_types():
        value, other = getattr(original, field), getattr(decoded, field)
        if hasattr(value, "get_fields_and_field_types"):
            assert_same(value, other, f"{path}{field}.")
        elif isinstance(value, list) and value and hasattr(value[0], "get_fields_and_field_types"):
            assert len(other) == len(value), f"{path}{field} length"
            for index, (item, decoded_item) in enumerate(zip(value, other)):
                assert_same(item, decoded_item, f"{path}{field}[{index}].")
        elif isinstance(value, (str, bool, int, float)):
            assert other == value, f"{path}{field}: {other!r} != {value!r}"
        else:  # arrays (numpy or list)
            assert [type(v)(o) for v, o in zip(list(value), list(other))] == list(value), f"{path}{field}"
            assert len(list(other)) == len(list(value)), f"{path}{field} length"


# ---------------------------------------------------------------------- in-process (no nodes)
def test_schema_text_holds_every_dependency_in_ros2msg_layout():
    from fpr_bringup.recorder_node import DEFAULT_TOPICS, MessageTypes
    from mcap_ros2._dynamic import generate_dynamic

    types = MessageTypes()
    text, _ = types.store.generate_msgdef(types.ensure("fpr_msgs/DroneCommand"), ros_version=2)
    for dependency in ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Vector3"):
        assert f"{'=' * 80}\nMSG: {dependency}\n" in text
    assert text.count("MSG: ") == 3
    for type_name in set(DEFAULT_TOPICS.values()):
        definition, _ = types.store.generate_msgdef(types.ensure(type_name), ros_version=2)
        assert type_name in generate_dynamic(type_name, definition), type_name


@pytest.mark.parametrize("type_name", ["fpr_msgs/msg/RobotState", "fpr_msgs/msg/DroneCommand",
                                       "fpr_msgs/msg/ControllerStatus", "visualization_msgs/msg/MarkerArray"])
def test_type_hash_is_the_one_rosidl_computed(type_name):
    """rosbags' RIHS01 of a type registered from its .msg text = the hash rosidl wrote beside it at build time."""
    import json

    from fpr_bringup.recorder_node import MessageTypes, msg_file

    hashes = {entry["type_name"]: entry["hash_string"]
              for entry in json.loads(msg_file(type_name).with_suffix(".json").read_text())["type_hashes"]}
    types = MessageTypes()
    assert types.store.hash_rihs01(types.ensure(type_name)) == hashes[type_name]


def test_stamp_reader_reads_a_header_or_a_time_first_and_nothing_else():
    from builtin_interfaces.msg import Time
    from fpr_msgs.msg import RobotState
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from visualization_msgs.msg import MarkerArray

    from fpr_bringup.recorder_node import MessageTypes

    types = MessageTypes()
    state = RobotState(step=4)
    state.header.stamp = Time(sec=3, nanosec=250)
    assert types.stamp_reader("fpr_msgs/msg/RobotState")(serialize_message(state)) == 3_000_000_250
    assert types.stamp_reader("rosgraph_msgs/msg/Clock")(serialize_message(Clock(clock=Time(sec=7)))) == 7 * 10**9
    assert types.stamp_reader("visualization_msgs/msg/MarkerArray") is None
    assert serialize_message(MarkerArray())  # (the type exists: None above is not a failed look-up)


@pytest.mark.parametrize("bad, named", [("fpr_msgs/msg/NoSuchType", "NoSuchType.msg missing"),
                                        ("no_such_package/msg/X", "message package 'no_such_package' not found"),
                                        ("RobotState", "not a message type name")])
def test_an_unknown_type_is_refused_by_name(bad, named):
    from fpr_bringup.recorder_node import MessageTypes, RecorderError

    with pytest.raises(RecorderError, match=named):
        MessageTypes().ensure(bad)


def test_a_type_with_a_missing_dependency_registers_nothing(tmp_path, monkeypatch):
    import fpr_bringup.recorder_node as recorder

    texts = {"demo_msgs/msg/Outer": "demo_msgs/Inner inner\nfloat64 x\n"}   # Inner's .msg is missing

    def msg_file(type_name):
        if type_name not in texts:
            raise recorder.RecorderError(f"no message definition for {type_name}")
        path = tmp_path / type_name.replace("/", "_")
        path.write_text(texts[type_name])
        return path

    monkeypatch.setattr(recorder, "msg_file", msg_file)
    types = recorder.MessageTypes()
    with pytest.raises(recorder.RecorderError, match="demo_msgs/msg/Inner"):
        types.ensure("demo_msgs/msg/Outer")
    assert "demo_msgs/msg/Outer" not in types.store.fielddefs
    texts["demo_msgs/msg/Inner"] = "uint8 level\n"   # once it is installed, both are
    assert types.ensure("demo_msgs/Outer") == "demo_msgs/msg/Outer"
    assert "uint8 level" in types.store.generate_msgdef("demo_msgs/msg/Outer", ros_version=2)[0]


def test_bag_writer_round_trip_and_metadata(tmp_path):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    from fpr_bringup.recorder_node import BagWriter, RecorderError, read_metadata, read_recording

    bag = BagWriter(tmp_path / "bag")
    for topic, type_name in TOPICS.items():
        bag.add_topic(topic, type_name, [QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT)])
    bag.add_topic("/never", "geometry_msgs/PoseStamped")  # no message: listed with count 0
    sent = []
    for k in range(20):
        for topic, message in make_messages(k).items():
            bag.write(topic, serialize_message(message), log_time=1_000 + k)
            sent.append((topic, message))
    bag.close()
    assert sorted(p.name for p in (tmp_path / "bag").iterdir()) == ["bag.mcap", "metadata.yaml"]
    received = read_recording(tmp_path / "bag")
    assert {topic: len(v) for topic, v in received.items()} == {topic: 20 for topic in TOPICS}
    for topic in TOPICS:
        originals = [m for t, m in sent if t == topic]
        for k, (original, (log_time, decoded)) in enumerate(zip(originals, received[topic])):
            assert_same(original, decoded)
            assert log_time == 1_000 + k
    from rosbags.highlevel import AnyReader   # a rosbag2 reader, decoding with the bag's own definitions

    with AnyReader([tmp_path / "bag"]) as reader:
        states = [reader.deserialize(data, connection.msgtype) for connection, _t, data
                  in reader.messages([c for c in reader.connections if c.topic == "/fpr/state_truth"])]
    assert [int(state.step) for state in states] == list(range(20))
    assert list(states[3].q) == [m for t, m in sent if t == "/fpr/state_truth"][3].q.tolist()
    metadata = read_metadata(tmp_path / "bag")
    assert metadata["message_count"] == 20 * len(TOPICS) and metadata["storage_identifier"] == "mcap"
    assert metadata["version"] == 8 and metadata["relative_file_paths"] == ["bag.mcap"]
    assert metadata["starting_time"]["nanoseconds_since_epoch"] == 1_000
    assert metadata["duration"]["nanoseconds"] == 19
    listed = {t["topic_metadata"]["name"]: t for t in metadata["topics_with_message_count"]}
    assert listed["/never"]["message_count"] == 0 and listed["/never"]["topic_metadata"]["offered_qos_profiles"] == ""
    qos = yaml.safe_load(listed["/fpr/reference"]["topic_metadata"]["offered_qos_profiles"])
    assert (qos[0]["depth"], qos[0]["reliability"]) == (7, 2)   # as offered: BEST_EFFORT is rmw's 2
    with pytest.raises(RecorderError, match="not empty"):
        BagWriter(tmp_path / "bag")
    with pytest.raises(RecorderError, match="compression 'lz4' unknown"):
        BagWriter(tmp_path / "other", compression="lz4")
    assert not (tmp_path / "other").exists()
    BagWriter(tmp_path / "bag", overwrite=True).close()
    assert read_metadata(tmp_path / "bag")["message_count"] == 0


def test_the_default_topics_are_every_fpr_topic_with_the_markers():
    from fpr_control.interface import ros_interface as ri

    from fpr_bringup.recorder_node import (DEFAULT_TOPICS, SIMULATION_STAMPED, WALL_CLOCK_TOPIC, RecorderError,
                                           parse_topics)

    fpr_topics = {ri.STATE_TOPIC, ri.TRUTH_TOPIC, ri.REFERENCE_TOPIC, ri.STATUS_TOPIC, ri.PLATFORM_POSE_TOPIC,
                  ri.PLANT_LOG_TOPIC, ri.REFERENCE_LOG_TOPIC,
                  ri.MARKERS_TOPIC, ri.SCENE_MARKERS_TOPIC, ri.CONTACT_WRENCH_TOPIC, ri.CONTACT_ESTIMATE_TOPIC,
                  ri.DIAGNOSTICS_TOPIC, "/clock",
                  *(ri.drone_topic(i, name) for i in (1, 2, 3) for name in ("state", "setpoint", "command", "pose"))}
    assert set(DEFAULT_TOPICS) == fpr_topics
    assert DEFAULT_TOPICS["/fpr/markers"] == "visualization_msgs/msg/MarkerArray"
    assert SIMULATION_STAMPED == fpr_topics - {"/diagnostics"}   # stamped on each node's clock: the wall's, often
    assert parse_topics(["fpr/markers", "/x:std_msgs/msg/String"]) == {
        "/fpr/markers": "visualization_msgs/msg/MarkerArray", "/x": "std_msgs/msg/String"}
    with pytest.raises(RecorderError, match="the recorder's own channel"):
        parse_topics([WALL_CLOCK_TOPIC])


# ---------------------------------------------------------------------- a live recorder node
def start_recorder(folder: Path, topics, *extra: str) -> subprocess.Popen:
    entries = "[" + ", ".join(f"'{topic}'" for topic in topics) + "]"
    return subprocess.Popen([recorder_executable(), "--ros-args", "-p", f"output:={folder}", "-p",
                             f"topics:={entries}", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def stop(process: subprocess.Popen, signum=signal.SIGINT, timeout: float = 20.0) -> tuple[int, str]:
    process.send_signal(signum)
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
        raise AssertionError(f"recorder did not stop within {timeout} s:\n{err}")
    return process.returncode, out + err


@pytest.mark.timeout(120)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_recorder_records_what_was_published(tmp_path, ros_context, signum):
    import rclpy
    from fpr_control.interface.ros_interface import CONTROL_QOS, TELEMETRY_QOS
    from mcap.reader import make_reader

    from fpr_bringup.recorder_node import WALL_CLOCK_TOPIC, read_metadata, read_recording, reception_times

    folder = tmp_path / "recording"
    recorder = start_recorder(folder, TOPICS)
    node = rclpy.create_node("recorder_test_publisher", context=ros_context)
    try:
        samples = make_messages(0)
        # the stack's QoS: telemetry RELIABLE, the critical path BEST_EFFORT, the rest the default
        qos = {"/fpr/state_truth": TELEMETRY_QOS, "/fpr/reference": TELEMETRY_QOS, "/drone2/command": CONTROL_QOS}
        publishers = {topic: node.create_publisher(type(samples[topic]), topic, qos.get(topic, 10))
                      for topic in TOPICS}
        wait_for(lambda: all(p.get_subscription_count() > 0 for p in publishers.values()), recorder,
                 "the recorder's subscriptions", timeout=60)
        time.sleep(0.5)  # matching both ways
        wall_start = time.time_ns()
        sent = {topic: [] for topic in TOPICS}
        for k in range(N_MESSAGES):
            for topic, message in make_messages(k).items():
                publishers[topic].publish(message)
                sent[topic].append(message)
            time.sleep(0.001)   # about the stack's pace: bursts of 2,000 a second outrun KEEP_LAST(10) on a busy host
        time.sleep(1.5)
        wall_end = time.time_ns()
    finally:
        node.destroy_node()
        code, output = stop(recorder, signum)
    assert code == 0, output

    metadata = read_metadata(folder)
    assert metadata["version"] == 8 and metadata["storage_identifier"] == "mcap"
    assert metadata["relative_file_paths"] == ["recording.mcap"]
    recorded = {**TOPICS, WALL_CLOCK_TOPIC: "rosgraph_msgs/msg/Clock"}  # the truth's reception times besides
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in metadata["topics_with_message_count"]}
    assert counts == {topic: N_MESSAGES for topic in recorded}
    types_ = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in metadata["topics_with_message_count"]}
    assert types_ == recorded
    for entry in metadata["topics_with_message_count"]:
        assert entry["topic_metadata"]["serialization_format"] == "cdr"
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
        name = entry["topic_metadata"]["name"]
        if name != WALL_CLOCK_TOPIC:   # written by the recorder: no publisher
            offered = yaml.safe_load(entry["topic_metadata"]["offered_qos_profiles"])[0]["reliability"]
            assert offered == (2 if name == "/drone2/command" else 1), name   # what each publisher offered
    assert metadata["message_count"] == N_MESSAGES * len(recorded)
    assert metadata["files"][0]["message_count"] == metadata["message_count"]

    received = read_recording(folder)
    for topic in TOPICS:
        assert len(received[topic]) == N_MESSAGES, topic
        for k, (original, (log_time, decoded)) in enumerate(zip(sent[topic], received[topic])):
            assert_same(original, decoded, f"{topic}: ")
            if topic not in UNSTAMPED:
                assert log_time == k * 1_000_000   # the k-th message has stamp k ms: simulation time
    for topic in UNSTAMPED:   # the latest stamp seen: a simulation time, never the wall clock
        log_times = [log_time for log_time, _message in received[topic]]
        assert set(log_times) <= {k * 1_000_000 for k in range(N_MESSAGES)}, topic
        assert log_times[-1] >= (N_MESSAGES - 2) * 1_000_000, topic
    arrivals = reception_times(folder)
    assert len(arrivals) == N_MESSAGES and arrivals == sorted(arrivals)   # one per state, arriving in step order
    assert wall_start <= arrivals[0] and arrivals[-1] <= wall_end
    assert [t for t, _m in received[WALL_CLOCK_TOPIC]] == [t for t, _m in received["/fpr/state_truth"]]
    assert metadata["starting_time"]["nanoseconds_since_epoch"] == 0
    assert metadata["duration"]["nanoseconds"] == (N_MESSAGES - 1) * 1_000_000

    with open(folder / "recording.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count == metadata["message_count"]
    assert {s.name: s.encoding for s in summary.schemas.values()} == {t: "ros2msg" for t in recorded.values()}
    assert {c.topic: c.message_encoding for c in summary.channels.values()} == {t: "cdr" for t in recorded}


@pytest.mark.timeout(120)
def test_recorder_records_the_latched_scene_published_before_it_started(tmp_path, ros_context):
    """The simulator sends the scene's markers once, at its start: a recorder that matches later still gets them."""
    import rclpy
    from fpr_control.interface.ros_interface import LATCHED_QOS, SCENE_MARKERS_TOPIC
    from visualization_msgs.msg import Marker, MarkerArray

    from fpr_bringup.recorder_node import read_recording

    node = rclpy.create_node("recorder_test_scene", context=ros_context)
    folder = tmp_path / "recording"
    publisher = node.create_publisher(MarkerArray, SCENE_MARKERS_TOPIC, LATCHED_QOS)
    publisher.publish(MarkerArray(markers=[Marker(ns="scene_planes", id=1, type=Marker.CUBE)]))
    recorder = start_recorder(folder, [SCENE_MARKERS_TOPIC])
    try:
        wait_for(lambda: publisher.get_subscription_count() > 0, recorder, "the recorder's subscription", timeout=60)
        time.sleep(1.0)   # the late joiner's history request and its answer
    finally:
        code, output = stop(recorder, signal.SIGINT)
        node.destroy_node()
    assert code == 0, output
    recorded = read_recording(folder)[SCENE_MARKERS_TOPIC]
    assert [(m.ns, m.id) for _t, message in recorded for m in message.markers] == [("scene_planes", 1)]


def wait_for(condition, recorder: subprocess.Popen | None, what: str, timeout: float = 30.0) -> float:
    """Seconds until condition() holds; fails if the recorder (when given) exits or the timeout passes."""
    start = time.monotonic()
    while not condition():
        assert recorder is None or recorder.poll() is None, recorder.communicate()
        assert time.monotonic() - start < timeout, f"{what}: not within {timeout} s"
        time.sleep(0.02)
    return time.monotonic() - start


@pytest.mark.timeout(120)
def test_recorder_takes_the_ground_truth_last_once_the_control_topics_have_publishers(tmp_path, ros_context):
    """The lockstep simulator starts on the truth subscriber: no other control topic may still be unmatched.

    The patient recorder runs on simulated time with no /clock at all (the simulator publishes it
    only once the lockstep has started): its gate must run on the steady clock.
    """
    import rclpy
    from fpr_control.interface.ros_interface import TELEMETRY_QOS
    from fpr_msgs.msg import PassiveReference, RobotState

    from fpr_bringup.recorder_node import GATE_SETTLE_S, WALL_CLOCK_TOPIC, read_metadata

    node = rclpy.create_node("recorder_gate_test", context=ros_context)
    patient = start_recorder(tmp_path / "patient", ("/fpr/state_truth", "/fpr/reference"),
                             "-p", "match_timeout_s:=60", "-p", "use_sim_time:=true")
    try:
        truth = node.create_publisher(RobotState, "/fpr/state_truth", TELEMETRY_QOS)
        wait_for(lambda: node.count_subscribers("/fpr/reference") > 0, patient, "the recorder's reference reader")
        time.sleep(1.0)
        assert truth.get_subscription_count() == 0, "ground truth taken before /fpr/reference had a publisher"
        reference = node.create_publisher(PassiveReference, "/fpr/reference", TELEMETRY_QOS)
        waited = wait_for(lambda: truth.get_subscription_count() > 0, patient, "the truth subscription after the match")
        assert waited >= GATE_SETTLE_S  # the publishers' side of the match gets its time
        assert reference.get_subscription_count() == 1
    finally:
        code, output = stop(patient)
    assert code == 0 and "no publisher matched" not in output, output
    assert {t["topic_metadata"]["name"] for t in read_metadata(tmp_path / "patient")["topics_with_message_count"]} \
        == {"/fpr/state_truth", "/fpr/reference", WALL_CLOCK_TOPIC}

    wait_for(lambda: truth.get_subscription_count() == 0, None, "the patient recorder's truth reader to go")
    hasty = start_recorder(tmp_path / "hasty", ("/fpr/state_truth", "/drone1/command"), "-p", "match_timeout_s:=0.5")
    try:
        wait_for(lambda: truth.get_subscription_count() > 0, hasty, "the truth subscription after the timeout")
    finally:
        code, output = stop(hasty)
        node.destroy_node()
    assert code == 0, output
    assert "no publisher matched on /drone1/command within 0.5 s" in output, output


@pytest.mark.timeout(60)
@pytest.mark.parametrize("setting, named", [("queue_depth:=deep", "queue_depth"),
                                            ("match_timeout_s:=-1.0", "match_timeout_s")])
def test_recorder_refuses_a_bad_parameter_in_one_line(tmp_path, setting, named):
    process = subprocess.run([recorder_executable(), "--ros-args", "-p", f"output:={tmp_path / 'bag'}",
                              "-p", setting], capture_output=True, text=True, timeout=50)
    assert process.returncode == 2, process.stderr
    assert process.stderr.strip().splitlines()[-1].startswith("recorder: refusing to start: parameter "
                                                              f"'{named}'"), process.stderr
    assert "Traceback" not in process.stderr and not (tmp_path / "bag").exists()


@pytest.mark.timeout(60)
def test_recorder_refuses_a_folder_holding_files(tmp_path):
    folder = tmp_path / "busy"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me")
    process = subprocess.run([recorder_executable(), "--ros-args", "-p", f"output:={folder}"],
                             capture_output=True, text=True, timeout=50)
    assert process.returncode == 2
    assert process.stderr.strip().splitlines()[-1].startswith("recorder: refusing to start:")
    assert (folder / "notes.txt").read_text() == "keep me"


# ---------------------------------------------------------------------- fpr-demo's run record from a recording
def test_unstamped_messages_are_logged_at_the_latest_simulation_time():
    from fpr_bringup.recorder_node import SimulationClock

    clock = SimulationClock()
    assert clock.log_time(None) == 0                     # before any stamp
    assert clock.log_time(5_000_000) == 5_000_000        # a stamped message: its stamp
    assert clock.log_time(None) == 5_000_000
    assert clock.log_time(3_000_000) == 3_000_000        # a late, older stamp keeps its own time...
    assert clock.log_time(None) == 5_000_000             # ...and does not move the clock back


def test_demo_joins_the_plant_log_and_the_reference_log_by_step():
    from types import SimpleNamespace as S

    import numpy as np

    from fpr_bringup.demo import build_record, check_steps, recorded_real_time_factor

    def plant_block(first, count):
        steps = range(first, first + count)
        return S(first_step=first, count=count, q=[k + 0.1 * i for k in steps for i in range(18)],
                 q_dot=[0.0] * (18 * count), thrust=[10.0 * d + k for k in steps for d in (1, 2, 3)],
                 torque=[v for k in steps for d in (1, 2, 3) for v in (k, d, -1.0)],
                 eta_desired=[v for k in steps for d in (1, 2, 3) for v in (d, k, -k)])

    def reference_block(first, count):
        return S(first_step=first, count=count, q_p=[-k for k in range(first, first + count) for _ in range(9)],
                 q_p_dot=[0.0] * (9 * count), q_p_ddot=[0.0] * (9 * count))

    resent = plant_block(2, 2)
    resent.q = [99.0] * 36  # steps 2 and 3 again: the first rows received must win
    messages = {  # the plant log lacks step 5 (a block lost); the reference log came out of order
        "/fpr/plant_log": [(0, plant_block(0, 4)), (0, resent), (0, plant_block(4, 1)),
                           (0, plant_block(6, 3))],
        "/fpr/reference_log": [(0, reference_block(4, 4)), (0, reference_block(0, 4))],
        # the truth at its telemetry rate, received 2 ms of wall clock apart for 1 ms steps
        "/fpr/state_truth": [(0, S(step=k)) for k in (0, 0, 1, 2, 3, 4, 5, 6)],
    }
    record, steps, counts = build_record(messages, dt=1e-3, limit_s=None)
    assert steps == [0, 1, 2, 3, 4, 6, 7]  # the steps both logs hold (the reference ends at 7)
    assert counts == {"/fpr/plant_log": 8, "/fpr/reference_log": 8}
    assert check_steps(steps).startswith("1 gap(s)")
    row = steps.index(3)
    assert record.time[row] == pytest.approx(3e-3)
    assert record.coordinates[row, 1] == pytest.approx(3.1)
    assert np.all(record.reference[row] == -3)
    assert list(record.attitude_setpoint[row]) == [1, 3, -3, 2, 3, -3, 3, 3, -3]
    assert list(record.thrust[row]) == [13.0, 23.0, 33.0]
    assert record.torque[row].tolist() == [[3, 1, -1], [3, 2, -1], [3, 3, -1]]
    assert not record.contact_wrench.any()   # a plant that cannot touch anything sends no contact rows
    touching = plant_block(0, 4)
    touching.contact_wrench = [v for k in range(4) for v in (k, 0.0, -2.0 * k, 0.1, 0.0, 0.0)]
    record, _, _ = build_record({**messages, "/fpr/plant_log": [(0, touching)]}, dt=1e-3, limit_s=None)
    assert record.contact_wrench[3].tolist() == [3.0, 0.0, -6.0, 0.1, 0.0, 0.0]
    record, steps, _ = build_record(messages, dt=1e-3, limit_s=3e-3)
    assert steps == [0, 1, 2] and check_steps(steps) == ""
    broken = plant_block(9, 2)
    broken.thrust = broken.thrust[:-1]
    with pytest.raises(ValueError, match="says 2 rows but its 'thrust' holds 5 values"):
        build_record({**messages, "/fpr/plant_log": [(0, broken)]}, dt=1e-3, limit_s=None)
    # a held first step (its truth sent twice), then 2 ms of wall clock per 1 ms step: half real time
    received_ns = [1_000_000_000 + 2_000_000 * k for k in range(len(messages["/fpr/state_truth"]))]
    assert recorded_real_time_factor(messages, received_ns, 1e-3) == pytest.approx(6e-3 / 12e-3)
    assert np.isnan(recorded_real_time_factor(messages, received_ns[:-1], 1e-3))
