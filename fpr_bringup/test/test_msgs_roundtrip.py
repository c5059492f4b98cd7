"""Round-trip of every fpr_msgs interface through a real ROS 2 graph (marker `ros`).

A separate process (this file run as a script, ``--publish PREFIX``) publishes one filled
instance of each message type of fpr_msgs -- every field set to a non-default value -- on
``PREFIX/<Type>``; the test process subscribes, receives them and compares field by field.
The list of types comes from the package's ament index entry, so a message added later is
covered without touching this test. Services and actions are checked for import,
construction and (de)serialisation through their type support.

Discovery is localhost-only (root conftest.py sets ROS_AUTOMATIC_DISCOVERY_RANGE and a
private ROS_DOMAIN_ID); every wait is bounded so the test never hangs.
"""
from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
import time
import uuid

import pytest

try:  # imports guarded so that the file also loads when the workspace is not sourced
    import numpy as np
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message, serialize_message
    from rosidl_parser import definition as rdef
except ImportError:  # pragma: no cover - conftest skips `ros` tests then
    if os.environ.get("FPR_REQUIRE_ROS") == "1":
        raise

pytestmark = pytest.mark.ros

EXPECTED = {
    "msg": {"RobotState", "DroneState", "AttitudeSetpoint", "DroneCommand",
            "PassiveReference", "ControllerStatus", "LinkStatus"},
    "srv": {"ResetSimulation", "VehicleCommand"},
    "action": {"RunMission"},
}
RECEIVE_TIMEOUT_S = 30.0       # all messages must arrive within this
PUBLISHER_LIFETIME_S = 60.0    # the publisher process exits by itself after this
PUBLISH_PERIOD_S = 0.2


# ------------------------------------------------------------------ interface discovery
def interface_names(kind: str) -> list[str]:
    """Names of fpr_msgs' interfaces of a kind ('msg', 'srv', 'action'), from the ament index."""
    from ament_index_python.packages import get_resource  # noqa: PLC0415
    content, _ = get_resource("rosidl_interfaces", "fpr_msgs")
    names = set()
    for line in content.splitlines():
        line = line.strip()
        if line.startswith(kind + "/") and "." in line:
            names.add(line.split("/", 1)[1].rsplit(".", 1)[0])
    return sorted(names)


def interface_class(kind: str, name: str):
    return getattr(importlib.import_module(f"fpr_msgs.{kind}"), name)


# ------------------------------------------------------------------ filling by introspection
_INT_RANGES = {
    "octet": (0, 255), "char": (0, 255), "uint8": (0, 255), "int8": (-128, 127),
    "uint16": (0, 65535), "int16": (-32768, 32767), "uint32": (0, 2**32 - 1),
    "int32": (-2**31, 2**31 - 1), "uint64": (0, 2**64 - 1), "int64": (-2**63, 2**63 - 1),
}


def _value(t, seed: int):
    """A deterministic non-default value of rosidl type `t` (exact in float32)."""
    if isinstance(t, rdef.BasicType):
        tn = t.typename
        if tn == "boolean":
            return seed % 2 == 0  # alternates inside arrays; scalar seeds are chosen even
        if tn in ("float", "double", "long double"):
            # distinct for distinct seeds (catches swapped elements), sign alternates
            return (-1) ** seed * (1.5 * (seed % 1000) + 0.25)
        lo, hi = _INT_RANGES[tn]
        v = 1 + seed % min(hi, 200)
        if tn == "octet":
            return bytes([v])
        if tn == "char":
            return chr(ord("A") + seed % 26)
        return v if lo <= v <= hi else 1
    if isinstance(t, rdef.AbstractString):
        return f"fpr-{seed}-\u00e9" if isinstance(t, rdef.AbstractWString) else f"fpr-{seed}"
    if isinstance(t, rdef.NamespacedType):
        cls = getattr(importlib.import_module(".".join(t.namespaces)), t.name)
        return fill(cls(), seed)
    if isinstance(t, rdef.Array):
        return [_value(t.value_type, seed + k) for k in range(t.size)]
    if isinstance(t, rdef.AbstractSequence):
        n = 3
        if isinstance(t, rdef.BoundedSequence):
            n = min(n, t.maximum_size)
        return [_value(t.value_type, seed + k) for k in range(n)]
    raise TypeError(f"unhandled rosidl type {t!r}")


def fill(msg, seed: int = 2):
    """Set every field of `msg` (recursively) to a non-default value; return msg."""
    for i, (name, t) in enumerate(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES)):
        s = seed + 10 * i
        if isinstance(t, rdef.BasicType) and t.typename == "boolean":
            s = 0  # scalar bool: True (the default is False)
        setattr(msg, name, _value(t, s))
    return msg


def differences(a, b, path: str = "") -> list[str]:
    """Field-by-field comparison of two messages; returns the differing field paths."""
    if hasattr(a, "get_fields_and_field_types"):
        if type(a) is not type(b):
            return [f"{path or '<msg>'}: type {type(a).__name__} != {type(b).__name__}"]
        out = []
        for name in a.get_fields_and_field_types():
            out += differences(getattr(a, name), getattr(b, name), f"{path}.{name}" if path else name)
        return out
    if isinstance(a, (list, tuple, np.ndarray)) or isinstance(b, (list, tuple, np.ndarray)):
        la, lb = list(a), list(b)
        if len(la) != len(lb):
            return [f"{path}: length {len(la)} != {len(lb)}"]
        out = []
        for k, (x, y) in enumerate(zip(la, lb)):
            out += differences(x, y, f"{path}[{k}]")
        return out
    if isinstance(a, float) or isinstance(b, float):
        if not (a == b or (math.isnan(a) and math.isnan(b))):
            return [f"{path}: {a!r} != {b!r}"]
        return []
    if a != b:
        return [f"{path}: {a!r} != {b!r}"]
    return []


def default_fields(msg) -> list[str]:
    """Top-level fields of `msg` still equal to the default-constructed value."""
    ref = type(msg)()
    return [n for n in msg.get_fields_and_field_types()
            if not differences(getattr(msg, n), getattr(ref, n))]


def filled_messages() -> dict[str, object]:
    return {name: fill(interface_class("msg", name)(), seed=2 + 7 * k)
            for k, name in enumerate(interface_names("msg"))}



def _qos():
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


# ------------------------------------------------------------------ publisher process
def publisher_main(prefix: str) -> int:
    """Publish every filled fpr_msgs message on PREFIX/<Type> until killed or timed out."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("fpr_msgs_roundtrip_pub", context=ctx)
    try:
        msgs = filled_messages()
        pubs = {n: node.create_publisher(type(m), f"{prefix}/{n}", _qos()) for n, m in msgs.items()}
        print(f"publishing {sorted(msgs)} on {prefix}", flush=True)
        deadline = time.monotonic() + PUBLISHER_LIFETIME_S
        while time.monotonic() < deadline and ctx.ok():
            for n, m in msgs.items():
                pubs[n].publish(m)
            time.sleep(PUBLISH_PERIOD_S)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return 0


# ------------------------------------------------------------------ tests
def test_interface_list_complete():
    for kind, names in EXPECTED.items():
        assert names <= set(interface_names(kind)), f"fpr_msgs lacks {kind}: {names - set(interface_names(kind))}"


def test_fill_sets_every_field():
    for name, msg in filled_messages().items():
        assert not default_fields(msg), f"{name}: fields left at default: {default_fields(msg)}"


def test_robot_state_layout():
    from fpr_msgs.msg import RobotState  # noqa: PLC0415
    m = RobotState()
    assert len(m.q) == 18 and len(m.q_dot) == 18
    m.q = np.arange(18, dtype=float)
    assert m.q[17] == 17.0


def test_messages_roundtrip_between_processes(tmp_path):
    prefix = f"/fpr_test_{os.getpid()}_{uuid.uuid4().hex[:8]}"
    expected = filled_messages()
    assert set(EXPECTED["msg"]) <= set(expected)
    log_path = tmp_path / "publisher.log"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    with open(log_path, "w") as log:
        proc = subprocess.Popen([sys.executable, __file__, "--publish", prefix],
                                stdout=log, stderr=subprocess.STDOUT, env=env)
    received: dict[str, object] = {}
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("fpr_msgs_roundtrip_sub", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        for name, msg in expected.items():
            node.create_subscription(type(msg), f"{prefix}/{name}",
                                     lambda m, n=name: received.setdefault(n, m), _qos())
        deadline = time.monotonic() + RECEIVE_TIMEOUT_S
        while len(received) < len(expected) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            if proc.poll() is not None:
                break
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    pub_log = log_path.read_text()
    missing = sorted(set(expected) - set(received))
    assert not missing, (f"not received within {RECEIVE_TIMEOUT_S} s: {missing}; "
                         f"publisher exit code {proc.returncode}; publisher output:\n{pub_log}")
    for name, msg in expected.items():
        diff = differences(msg, received[name])
        assert not diff, f"{name} changed in transit: {diff}"


@pytest.mark.parametrize("kind,name", [("srv", n) for n in sorted(EXPECTED["srv"])]
                         + [("action", n) for n in sorted(EXPECTED["action"])])
def test_service_and_action_types(kind, name):
    cls = interface_class(kind, name)
    parts = ["Request", "Response"] if kind == "srv" else ["Goal", "Result", "Feedback"]
    for part in parts:
        sub = getattr(cls, part)
        default = sub()
        filled = fill(sub(), seed=5)
        assert not default_fields(filled), f"{name}.{part}: {default_fields(filled)}"
        back = deserialize_message(serialize_message(filled), sub)
        assert not differences(filled, back), differences(filled, back)
        assert not differences(default, deserialize_message(serialize_message(default), sub))
    if kind == "action":  # the generated goal/result services and feedback message
        for impl in ("SendGoalService", "GetResultService", "FeedbackMessage", "CancelGoalService",
                     "GoalStatusMessage"):
            assert getattr(cls.Impl, impl) is not None
        fb = cls.Impl.FeedbackMessage()
        fb.feedback = fill(cls.Feedback(), seed=3)
        back = deserialize_message(serialize_message(fb), cls.Impl.FeedbackMessage)
        assert not differences(fb, back)


def test_specific_service_fields():
    from fpr_msgs.action import RunMission  # noqa: PLC0415
    from fpr_msgs.srv import ResetSimulation, VehicleCommand  # noqa: PLC0415
    req = ResetSimulation.Request(use_initial=True)
    assert len(req.q) == 18 and len(req.q_dot) == 18 and req.use_initial
    vc = VehicleCommand.Request(drone_index=0, command="arm", force=False)
    assert vc.command == "arm"
    goal = RunMission.Goal(use_current_start=True, waypoints=[0.0] * 18, durations=[1.0, 2.0])
    assert len(goal.start) == 9 and len(goal.waypoints) == 18 and list(goal.durations) == [1.0, 2.0]
    res = RunMission.Result(success=True, coordinate_names=["x", "y"])
    assert list(res.coordinate_names) == ["x", "y"]


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--publish":
        sys.exit(publisher_main(sys.argv[2]))
    print(f"usage: {sys.argv[0]} --publish TOPIC_PREFIX", file=sys.stderr)
    sys.exit(2)
