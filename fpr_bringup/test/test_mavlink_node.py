"""The MAVLink bridge node end to end (marker `ros`): the installed `mavlink_bridge` executable against three fake
PX4 processes (px4_responder) on free 127.0.0.1 UDP ports, driven and observed through a real ROS 2
graph (localhost discovery, the per-run ROS_DOMAIN_ID of the root conftest).

- DroneCommand at 100 Hz for the three drones -> SET_ATTITUDE_TARGET with the quaternion and thrust computed
  here independently of fpr_control.interface.frames (axis permutations), at the configured 50 Hz;
- telemetry and LinkStatus topics carry the responders' configured NED/FRD pose converted to ENU/FLU;
- /fpr/vehicle_command: arm all, then offboard_start after streaming, answered with the COMMAND_ACKs;
- NaN and mis-addressed commands are rejected, counted on /diagnostics, never sent, and the node lives on;
- attitude_rates mode sends the attitude and the world-z yaw rate of T(eta_d) @ eta_dot_d (type_mask 3);
- a command PX4 refuses (TEMPORARILY_REJECTED, with a STATUSTEXT reason) is answered with the reason, and
  the land and emergency_stop after it are answered too;
- /fpr/emergency_stop is answered, and the stream stops, while three /fpr/vehicle_command calls wait for
  COMMAND_ACKs the vehicle never sends (every thread of that service busy);
- the vehicle-command executor survives a callback that raises, and gives up loudly when it keeps failing;
- a bad thrust scaling makes the node refuse to start: exit 2, the message names the parameter.

The tests that start a bridge of their own run it, and their ROS side, in a DDS domain of their own
(PRIVATE_DOMAIN_ID), so that it never serves /fpr/vehicle_command beside the module rig's bridge, whatever order
the tests run in. Every wait is bounded; every process is ended by the fixtures, also when a test fails.
"""
from __future__ import annotations

import math
import os
import random
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from independent_frames import FRD_FROM_FLU, NED_FROM_ENU, bryant, quat_matrix, wait_until

try:  # guarded so that the file loads when the workspace is not sourced (conftest skips `ros` tests then)
    import rclpy
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray
    from fpr_msgs.msg import DroneCommand, DroneState, LinkStatus
    from fpr_msgs.srv import VehicleCommand
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
    from sensor_msgs.msg import BatteryState

    from fpr_bringup.mavlink.node import SupervisedExecutor
    from px4_responder import ResponderProcess
except ImportError:  # pragma: no cover
    if os.environ.get("FPR_REQUIRE_ROS") == "1":
        raise

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 30.0
COMMAND_RATE_HZ = 100.0
GRAVITY = 9.81
# Frame changes from the axis definitions (ENU x, y, z = NED y, x, -z; FLU x, y, z = FRD x, -y, -z).

# What the fake PX4 of drone i reports (NED/FRD), and what the test commands to it (ENU/FLU).
PX4_POSITION_NED = {1: (1.0, 2.0, -3.0), 2: (-0.5, 0.25, -1.5), 3: (4.0, -1.0, -0.5)}
PX4_VELOCITY_NED = {1: (0.5, -0.2, 0.1), 2: (0.0, 0.3, -0.4), 3: (-0.1, 0.0, 0.2)}
PX4_RATES_FRD = {1: (0.1, 0.2, 0.3), 2: (-0.2, 0.05, 0.0), 3: (0.0, -0.1, 0.15)}
PX4_BATTERY = (15.8, 7.5, 0.8)
COMMAND_ETA = {1: (0.1, -0.2, 0.3), 2: (-0.15, 0.05, -1.0), 3: (0.0, 0.25, 2.5)}
COMMAND_ETA_DOT = {1: (0.2, -0.1, 0.3), 2: (0.0, 0.4, -0.2), 3: (-0.3, 0.0, 0.1)}
COMMAND_THRUST_N = {1: 20.0, 2: 23.9, 3: 27.5}
# The root conftest gives each run a domain in 1..200; the standalone bridges take one above (Fast DDS needs < 233).
PRIVATE_DOMAIN_ID = 201 + os.getpid() % 20


# ------------------------------------------------------------------ independent frame maths
def t_matrix(eta):
    """omega_body = T(eta) eta_dot for R = Rx Ry Rz, from omega = R^T (phi_dot x + Rx theta_dot y + Rx Ry psi_dot z)."""
    phi, theta, _ = eta
    rx = bryant((phi, 0.0, 0.0))
    ry = bryant((0.0, theta, 0.0))
    rotation = bryant(eta)
    columns = [rotation.T @ np.array([1.0, 0.0, 0.0]), rotation.T @ rx @ np.array([0.0, 1.0, 0.0]),
               rotation.T @ rx @ ry @ np.array([0.0, 0.0, 1.0])]
    return np.stack(columns, axis=1)


def matrix_quat(rotation):
    """(w, x, y, z) of a rotation matrix with no half turn in it (w > 0), enough for the test attitudes."""
    w = 0.5 * math.sqrt(max(1.0 + np.trace(rotation), 0.0))
    return (w, (rotation[2, 1] - rotation[1, 2]) / (4 * w), (rotation[0, 2] - rotation[2, 0]) / (4 * w),
            (rotation[1, 0] - rotation[0, 1]) / (4 * w))


PX4_ATTITUDE_ENU_FLU = {1: bryant((0.2, -0.1, 0.7)), 2: bryant((-0.05, 0.1, -2.0)), 3: bryant((0.0, 0.0, 0.3))}


def px4_quat_ned_frd(index):
    return matrix_quat(NED_FROM_ENU @ PX4_ATTITUDE_ENU_FLU[index] @ FRD_FROM_FLU)


def expected_setpoint_rotation(index):
    return NED_FROM_ENU @ bryant(COMMAND_ETA[index]) @ FRD_FROM_FLU


def hover_thrust(thrust_n, hover_throttle, mass_kg):
    return hover_throttle * thrust_n / (mass_kg * GRAVITY)


# ------------------------------------------------------------------ helpers
def free_udp_ports(count):
    """`count` free UDP ports below the kernel's ephemeral range: DDS participants (the bridge's own
    among them) bind ephemeral ports as they start, and once took a port handed out here."""
    try:
        ephemeral_low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        ephemeral_low = 32768
    rng = random.Random()
    ports = []
    while len(ports) < count:
        port = rng.randrange(20000, ephemeral_low)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
        if port not in ports:
            ports.append(port)
    return ports


def bridge_executable() -> Path:
    return Path(get_package_prefix("fpr_bringup")) / "lib" / "fpr_bringup" / "mavlink_bridge"


def shipped_parameters() -> dict:
    path = Path(get_package_share_directory("fpr_bringup")) / "config" / "mavlink_bridge.yaml"
    return yaml.safe_load(path.read_text())["/**"]["ros__parameters"]


def write_parameters(path: Path, parameters: dict) -> Path:
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}, sort_keys=False))
    return path


class BridgeProcess:
    """The installed bridge executable in its own process, output in a log file; always ended by stop()."""

    def __init__(self, params_file: Path, log_path: Path, *extra: str, domain_id: int | None = None) -> None:
        self.log_path = log_path
        self.command = [str(bridge_executable()), "--ros-args", "--params-file", str(params_file), *extra]
        self._log = open(log_path, "wb")
        env = dict(os.environ, **({} if domain_id is None else {"ROS_DOMAIN_ID": str(domain_id)}))
        self.process = subprocess.Popen(self.command, stdout=self._log, stderr=subprocess.STDOUT, env=env)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def stop(self) -> int | None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5.0)
        self._log.close()
        return self.process.returncode


class RosSide:
    """The test's own node: publishes commands, records every topic the bridge publishes, calls the service."""

    def __init__(self, count: int = 3, domain_id: int | None = None) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("bridge_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.latest: dict[tuple[str, int], object] = {}
        self.counts: dict[tuple[str, int], int] = {}
        self.diagnostics: list = []
        control_qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                                 durability=DurabilityPolicy.VOLATILE)
        self.command_publishers = {i: self.node.create_publisher(DroneCommand, f"/drone{i}/command", control_qos)
                                   for i in range(1, count + 1)}
        topics = {"link_status": LinkStatus, "telemetry/pose": PoseStamped, "telemetry/twist": TwistStamped,
                  "telemetry/battery": BatteryState, "telemetry/state": DroneState}
        for i in range(1, count + 1):
            for name, kind in topics.items():
                qos = control_qos if name == "telemetry/state" else 10
                self.node.create_subscription(kind, f"/drone{i}/{name}",
                                              lambda message, key=(name, i): self._store(key, message), qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._store_diagnostics, 10)
        self.client = self.node.create_client(VehicleCommand, "/fpr/vehicle_command")
        self.emergency_client = self.node.create_client(VehicleCommand, "/fpr/emergency_stop")
        self._stop = threading.Event()
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()
        # command feeder state
        self.inject_nan = threading.Event()
        self.rates = dict(COMMAND_ETA_DOT)
        self.feeding = threading.Event()
        self.commands_sent = 0
        self.max_feed_gap_s = 0.0  # longest pause of the feeder itself (to tell a slow test from a slow bridge)
        self._feeder = threading.Thread(target=self._feed, daemon=True)
        self._feeder.start()

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _store(self, key, message):
        with self.lock:
            self.latest[key] = message
            self.counts[key] = self.counts.get(key, 0) + 1

    def _store_diagnostics(self, message):
        with self.lock:
            self.diagnostics.append(message)

    def get(self, name, index):
        with self.lock:
            return self.latest.get((name, index))

    def count(self, name, index):
        with self.lock:
            return self.counts.get((name, index), 0)

    def _command(self, index, thrust=None, eta=None, drone_index=None) -> DroneCommand:
        message = DroneCommand()
        message.header.stamp = self.node.get_clock().now().to_msg()
        message.step = self.commands_sent
        message.drone_index = index if drone_index is None else drone_index
        message.thrust = COMMAND_THRUST_N[index] if thrust is None else thrust
        message.eta_desired = list(COMMAND_ETA[index] if eta is None else eta)
        message.eta_dot_desired = list(self.rates[index])
        return message

    def _feed(self):
        period = 1.0 / COMMAND_RATE_HZ
        next_time = time.monotonic()
        last_feed = None
        while not self._stop.is_set():
            if self.feeding.is_set():
                now = time.monotonic()
                if last_feed is not None:
                    self.max_feed_gap_s = max(self.max_feed_gap_s, now - last_feed)
                last_feed = now
                for index, publisher in self.command_publishers.items():
                    publisher.publish(self._command(index))
                    if index == 2 and self.inject_nan.is_set():
                        publisher.publish(self._command(2, thrust=math.nan))
                        publisher.publish(self._command(2, eta=(math.nan, 0.0, 0.0)))
                        publisher.publish(self._command(2, drone_index=3))  # addressed to another drone
                self.commands_sent += 1
            next_time += period
            self._stop.wait(max(0.0, next_time - time.monotonic()))

    def call_async(self, drone_index, command, force=False, client=None):
        client = client or self.client
        assert client.wait_for_service(timeout_sec=START_TIMEOUT_S), f"no {client.srv_name} service"
        return client.call_async(VehicleCommand.Request(drone_index=drone_index, command=command, force=force))

    def call(self, drone_index, command, force=False, timeout_s=15.0, client=None):
        future = self.call_async(drone_index, command, force, client)
        assert wait_until(future.done, timeout_s), f"{command} unanswered after {timeout_s} s"
        return future.result()

    def vehicle_values(self, index):
        """Key/value pairs of the latest diagnostic status of drone `index`, or {}."""
        with self.lock:
            arrays = list(self.diagnostics)
        for array in reversed(arrays):
            for status in array.status:
                if status.name == f"fpr mavlink bridge drone {index}":
                    return {item.key: item.value for item in status.values}
        return {}

    def close(self):
        self._stop.set()
        self._feeder.join(timeout=5.0)
        self._spinner.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def make_parameters(ports, **changes) -> dict:
    """The shipped parameter file, pointed at `ports`, with fast link timing for the tests."""
    parameters = shipped_parameters()
    # command_stale_ms 1 s: these tests check content, rates and commands, not the failsafe (test_mavlink_core
    # does), and a loaded test machine may pause the Python command feeder for longer than the 200 ms default.
    parameters.update(link_timeout_s=1.0, arm_max_heartbeat_age_s=0.6, ack_timeout_s=0.5, status_rate_hz=10.0,
                      command_stale_ms=1000.0)
    for index, port in enumerate(ports, start=1):
        parameters[f"vehicle{index}"]["connection"] = f"udpin:127.0.0.1:{port}"
    parameters["vehicle_count"] = len(ports)
    for index in range(len(ports) + 1, 4):
        parameters.pop(f"vehicle{index}", None)
    parameters.update(changes)
    return parameters


def responder_args(index):
    # "--key=value": values starting with '-' would otherwise read as options
    return ("--heartbeat-rate=5", "--telemetry-rate=30",
            "--position-ned=" + ",".join(map(str, PX4_POSITION_NED[index])),
            "--velocity-ned=" + ",".join(map(str, PX4_VELOCITY_NED[index])),
            "--quat-ned-frd=" + ",".join(f"{value:.12f}" for value in px4_quat_ned_frd(index)),
            "--rates-frd=" + ",".join(map(str, PX4_RATES_FRD[index])),
            "--battery=" + ",".join(map(str, PX4_BATTERY)))


@pytest.mark.faults
def test_a_refused_command_is_answered_and_so_are_land_and_emergency_stop(tmp_path):
    port, = free_udp_ports(1)
    reason = "Disarming denied: vehicle in flight"
    ros = RosSide(count=1, domain_id=PRIVATE_DOMAIN_ID)
    bridge = BridgeProcess(write_parameters(tmp_path / "deny.yaml", make_parameters([port])), tmp_path / "deny.log",
                           domain_id=PRIVATE_DOMAIN_ID)
    responder = ResponderProcess(port, tmp_path / "px4_deny.jsonl", system_id=1, duration_s=120.0,
                                 extra_args=(*responder_args(1), "--deny=disarm", "--deny-result=1",
                                             f"--deny-reason={reason}"))
    try:
        responder.start()
        assert wait_until(lambda: ros.get("link_status", 1) is not None and ros.get("link_status", 1).connected,
                          START_TIMEOUT_S), bridge.log()
        for _ in range(2):  # the same refusal twice: the second used to find a dead executor
            refused = ros.call(1, "disarm", force=False)
            assert not refused.success
            assert "MAV_RESULT_TEMPORARILY_REJECTED" in refused.message and reason in refused.message, refused.message
        landed = ros.call(1, "land")
        assert landed.success, landed.message
        stopped = ros.call(1, "emergency_stop")
        assert stopped.success, stopped.message
        assert bridge.process.poll() is None, bridge.log()
        assert "Logger severity" not in bridge.log() and "executor stopped" not in bridge.log()
        assert reason in bridge.log()  # the vehicle's STATUSTEXT is logged too
    finally:
        ros.close()
        bridge.stop()
        responder.stop()


@pytest.mark.faults
def test_emergency_stop_is_answered_while_every_command_thread_waits(tmp_path):
    port, = free_udp_ports(1)
    ros = RosSide(count=1, domain_id=PRIVATE_DOMAIN_ID)
    parameters = make_parameters([port], ack_timeout_s=2.0)  # an unanswered arm waits 3 x 2 s
    bridge = BridgeProcess(write_parameters(tmp_path / "estop.yaml", parameters), tmp_path / "estop.log",
                           domain_id=PRIVATE_DOMAIN_ID)
    responder = ResponderProcess(port, tmp_path / "px4_estop.jsonl", system_id=1, duration_s=120.0,
                                 extra_args=(*responder_args(1), "--drop-ack=arm"))
    try:
        responder.start()
        assert wait_until(lambda: ros.get("link_status", 1) is not None and ros.get("link_status", 1).connected,
                          START_TIMEOUT_S), bridge.log()
        other = ros.call(1, "arm", client=ros.emergency_client)
        assert not other.success and "only stops" in other.message, other.message
        ros.feeding.set()
        assert wait_until(lambda: len(responder.records("setpoint")) > 10, 10.0), bridge.log()
        stuck = [ros.call_async(1, "arm") for _ in range(3)]  # the vehicle never answers: 3 threads wait
        assert wait_until(lambda: bridge.log().count("vehicle command arm for drone 1") == 3, 10.0), bridge.log()
        stopped = ros.call(1, "emergency_stop", client=ros.emergency_client)
        assert stopped.success and "drone 1: accepted" in stopped.message, stopped.message
        assert not any(future.done() for future in stuck)  # answered while every command thread still waits
        land_at = [record["t"] for record in responder.records("command") if record["command"] == 21][0]
        assert not [record for record in responder.records("setpoint") if record["t"] > land_at]
        for future in stuck:  # and they are answered too, in the end
            assert wait_until(future.done, 15.0)
            assert not future.result().success and "timeout" in future.result().message, future.result().message
        assert wait_until(lambda: ros.get("link_status", 1).failsafe_state == "emergency_stop", 5.0)
        assert bridge.process.poll() is None, bridge.log()
    finally:
        ros.close()
        bridge.stop()
        responder.stop()


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """Three fake PX4s, the bridge process and the test's ROS node, for the module's tests."""
    folder = tmp_path_factory.mktemp("bridge_node")
    ports = free_udp_ports(3)
    parameters = make_parameters(ports)
    params_file = write_parameters(folder / "bridge.yaml", parameters)
    responders, bridge, ros = [], None, None
    try:
        ros = RosSide()
        bridge = BridgeProcess(params_file, folder / "bridge.log")
        for index, port in enumerate(ports, start=1):
            responders.append(ResponderProcess(port, folder / f"px4_{index}.jsonl", system_id=index,
                                               duration_s=300.0, extra_args=responder_args(index)).start())
        assert wait_until(lambda: all(ros.get("link_status", i) is not None and ros.get("link_status", i).connected
                                      for i in (1, 2, 3)), START_TIMEOUT_S), \
            f"bridge never reported three connected links:\n{bridge.log()}"
        yield {"ros": ros, "bridge": bridge, "responders": responders, "parameters": parameters}
    finally:
        if ros is not None:
            ros.close()
        if bridge is not None:
            bridge.stop()
        for responder in responders:
            responder.stop()


def test_telemetry_and_link_status_are_enu(rig):
    ros = rig["ros"]
    for index in (1, 2, 3):
        assert wait_until(lambda: all(ros.get(name, index) is not None for name in
                                      ("telemetry/pose", "telemetry/twist", "telemetry/battery", "telemetry/state")),
                          10.0), f"drone {index}: telemetry missing"
        position_enu = NED_FROM_ENU.T @ np.array(PX4_POSITION_NED[index])
        velocity_enu = NED_FROM_ENU.T @ np.array(PX4_VELOCITY_NED[index])
        rates_flu = FRD_FROM_FLU.T @ np.array(PX4_RATES_FRD[index])
        attitude = PX4_ATTITUDE_ENU_FLU[index]

        pose = ros.get("telemetry/pose", index)
        assert pose.header.frame_id == "world"
        position = pose.pose.position
        np.testing.assert_allclose([position.x, position.y, position.z], position_enu, atol=1e-5)
        orientation = pose.pose.orientation
        np.testing.assert_allclose(quat_matrix((orientation.w, orientation.x, orientation.y, orientation.z)), attitude,
                                   atol=1e-5)

        twist = ros.get("telemetry/twist", index).twist
        np.testing.assert_allclose([twist.linear.x, twist.linear.y, twist.linear.z], velocity_enu, atol=1e-5)
        np.testing.assert_allclose([twist.angular.x, twist.angular.y, twist.angular.z], attitude @ rates_flu,
                                   atol=1e-5)

        state = ros.get("telemetry/state", index)
        assert state.drone_index == index and state.step >= 1
        np.testing.assert_allclose([state.position.x, state.position.y, state.position.z], position_enu, atol=1e-5)
        np.testing.assert_allclose([state.velocity.x, state.velocity.y, state.velocity.z], velocity_enu, atol=1e-5)
        np.testing.assert_allclose(bryant(state.eta), attitude, atol=1e-5)
        np.testing.assert_allclose(t_matrix(state.eta) @ np.array(state.eta_dot), rates_flu, atol=1e-5)

        battery = ros.get("telemetry/battery", index)
        assert battery.voltage == pytest.approx(PX4_BATTERY[0], abs=1e-3)
        assert battery.current == pytest.approx(-PX4_BATTERY[1], abs=1e-3)  # ROS: negative when discharging
        assert battery.percentage == pytest.approx(PX4_BATTERY[2], abs=1e-3)

        link = ros.get("link_status", index)
        assert link.drone_index == index and link.system_id == index and link.connected
        assert link.flight_mode == "AUTO_LOITER" and not link.armed
        assert 0.0 <= link.heartbeat_age < 1.0
    # new samples keep coming (responders stream at 30 Hz), and the state's step counts them
    before = ros.get("telemetry/state", 1).step
    assert wait_until(lambda: ros.get("telemetry/state", 1).step >= before + 10, 5.0)
    # /diagnostics comes at its own low rate: wait for a status that reports the link up
    assert wait_until(lambda: ros.vehicle_values(1).get("connected") == "True", 10.0), ros.vehicle_values(1)
    assert ros.vehicle_values(1).get("system_id") == "1"


def test_commands_become_set_attitude_target_at_the_configured_rate(rig):
    ros, responders, parameters = rig["ros"], rig["responders"], rig["parameters"]
    ros.feeding.set()
    assert wait_until(lambda: all(len(r.records("setpoint")) > 100 for r in responders), 15.0), \
        f"setpoints missing:\n{rig['bridge'].log()}"
    time.sleep(1.0)
    for index, responder in enumerate(responders, start=1):
        records = responder.records("setpoint")
        recent = records[-40:]
        thrust_model = parameters[f"vehicle{index}"]["thrust_model"]
        expected_thrust = hover_thrust(COMMAND_THRUST_N[index], thrust_model["hover_throttle"],
                                       thrust_model["mass_kg"])
        for record in recent:
            assert record["target_system"] == index and record["src_system"] == parameters["source_system"]
            assert record["type_mask"] == 7  # attitude + thrust, body rates ignored (setpoint_mode attitude)
            np.testing.assert_allclose(quat_matrix(record["q"]), expected_setpoint_rotation(index), atol=1e-6)
            assert record["thrust"] == pytest.approx(expected_thrust, abs=1e-6)
        t_end = records[-1]["t"]
        times = [record["t"] for record in records if record["t"] >= t_end - 1.0]
        rate = (len(times) - 1) / (times[-1] - times[0])
        assert 0.8 * parameters["setpoint_rate_hz"] <= rate <= 1.2 * parameters["setpoint_rate_hz"], rate
        link = ros.get("link_status", index)
        assert link.failsafe_state == "none", f"feeder paused up to {ros.max_feed_gap_s:.3f} s"
    assert wait_until(lambda: ros.get("link_status", 1).setpoint_rate > 0.8 * parameters["setpoint_rate_hz"], 3.0)


def test_nan_and_misaddressed_commands_are_rejected_and_counted(rig):
    ros, bridge, responders = rig["ros"], rig["bridge"], rig["responders"]
    ros.feeding.set()
    assert wait_until(lambda: ros.vehicle_values(2), 10.0)
    rejected_before = int(ros.vehicle_values(2).get("commands_rejected_by_node", "0"))
    seen_before = len(responders[1].records("setpoint"))
    ros.inject_nan.set()
    try:
        assert wait_until(lambda: int(ros.vehicle_values(2).get("commands_rejected_by_node", "0"))
                          >= rejected_before + 30, 10.0), "NaN commands not counted on /diagnostics"
    finally:
        ros.inject_nan.clear()
    assert bridge.process.poll() is None, f"bridge died:\n{bridge.log()}"
    values = ros.vehicle_values(2)
    assert values["last_reject_reason"], values
    time.sleep(0.5)
    records = responders[1].records("setpoint")
    assert len(records) > seen_before + 20  # the stream went on
    for record in records:
        assert all(math.isfinite(value) for value in [*record["q"], record["thrust"], *record["rates"]])
    np.testing.assert_allclose(quat_matrix(records[-1]["q"]), expected_setpoint_rotation(2), atol=1e-6)
    assert ros.get("link_status", 2).failsafe_state == "none"  # the valid commands kept it fresh
    # drone 3 never took drone 2's mis-addressed copy as its own: its commands are all its own
    assert all(np.allclose(quat_matrix(r["q"]), expected_setpoint_rotation(3), atol=1e-6)
               for r in responders[2].records("setpoint")[-50:])


def test_vehicle_command_service_arms_and_starts_offboard(rig):
    ros, responders = rig["ros"], rig["responders"]
    ros.feeding.set()
    bad = ros.call(0, "takeoff")
    assert not bad.success and "unknown command" in bad.message
    bad = ros.call(7, "arm")
    assert not bad.success and "drone_index 7" in bad.message

    armed = ros.call(0, "arm")
    assert armed.success, armed.message
    assert all(f"drone {i}: accepted" in armed.message for i in (1, 2, 3)), armed.message
    for responder in responders:
        commands = responder.records("command")
        assert any(c["command"] == 400 and c["params"][0] == 1.0 and c["result"] == 0 for c in commands), commands
    assert wait_until(lambda: all(ros.get("link_status", i).armed for i in (1, 2, 3)), 5.0)

    assert wait_until(lambda: all(r.records("setpoint") and
                                  r.records("setpoint")[-1]["t"] - r.records("setpoint")[0]["t"] > 1.5
                                  for r in responders), 10.0)
    offboard = ros.call(0, "offboard_start")
    assert offboard.success, offboard.message
    for responder in responders:
        assert any(m["main"] == 6 for m in responder.records("mode")), responder.records("mode")
    assert wait_until(lambda: all(ros.get("link_status", i).offboard and ros.get("link_status", i).flight_mode
                                  == "OFFBOARD" for i in (1, 2, 3)), 5.0)

    stopped = ros.call(2, "offboard_stop")
    assert stopped.success and stopped.message.startswith("offboard_stop: drone 2: accepted"), stopped.message
    assert wait_until(lambda: ros.get("link_status", 2).flight_mode == "AUTO_LOITER", 5.0)
    disarmed = ros.call(0, "disarm")
    assert disarmed.success, disarmed.message
    assert wait_until(lambda: not any(ros.get("link_status", i).armed for i in (1, 2, 3)), 5.0)


@pytest.mark.faults
def test_bad_thrust_scaling_refuses_to_start(tmp_path):
    ports = free_udp_ports(3)
    parameters = make_parameters(ports)

    def exit_code_and_log(name):
        bridge = BridgeProcess(write_parameters(tmp_path / f"{name}.yaml", parameters), tmp_path / f"{name}.log",
                               domain_id=PRIVATE_DOMAIN_ID)
        try:
            return bridge.process.wait(timeout=START_TIMEOUT_S), bridge.log()
        finally:
            bridge.stop()

    parameters["vehicle2"]["thrust_model"] = {"model": "max_thrust", "max_thrust_N": 0.01}
    code, log = exit_code_and_log("bad")
    assert code == 2, log
    assert "refusing to start" in log and "vehicle2.thrust_model.max_thrust_N" in log, log

    del parameters["vehicle2"]["thrust_model"]
    code, log = exit_code_and_log("missing")
    assert code == 2, log
    assert "parameter 'vehicle2.thrust_model' is missing" in log, log


@pytest.mark.faults
def test_an_unknown_key_in_the_file_or_on_the_command_line_refuses_to_start(tmp_path):
    """Issue 25: a misspelt key used to leave its default in force without a word."""
    def exit_code_and_log(name, parameters, *extra):
        bridge = BridgeProcess(write_parameters(tmp_path / f"{name}.yaml", parameters), tmp_path / f"{name}.log",
                               *extra, domain_id=PRIVATE_DOMAIN_ID)
        try:
            return bridge.process.wait(timeout=START_TIMEOUT_S), bridge.log()
        finally:
            bridge.stop()

    misspelt = make_parameters(free_udp_ports(3))
    misspelt["vehicle2"]["thrust_modle"] = misspelt["vehicle2"].pop("thrust_model")
    code, log = exit_code_and_log("file", misspelt)
    assert code == 2, log
    assert "refusing to start" in log, log
    assert "'vehicle2.thrust_modle.model' (did you mean 'vehicle2.thrust_model.model'?)" in log, log

    code, log = exit_code_and_log("command_line", make_parameters(free_udp_ports(3)), "-p", "failsafe_hover_sec:=5.0")
    assert code == 2, log
    assert "'failsafe_hover_sec' (did you mean 'failsafe_hover_s'?)" in log, log


def test_help_needs_no_configuration_and_points_to_the_shipped_file(tmp_path):
    executable = Path(get_package_prefix("fpr_bringup")) / "lib" / "fpr_bringup" / "fpr-mavlink-bridge"
    result = subprocess.run([str(executable), "--help"], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    shipped = Path(get_package_share_directory("fpr_bringup")) / "config" / "mavlink_bridge.yaml"
    assert shipped.is_file() and f"--params-file {shipped}" in result.stdout, result.stdout
    for name in ("setpoint_rate_hz: a number in [5.0, 250.0]", "vehicleN.thrust_model.max_thrust_N"):
        assert name in result.stdout


def test_attitude_rates_mode_sends_the_world_yaw_rate_feedforward(tmp_path):
    port, = free_udp_ports(1)
    parameters = make_parameters([port], setpoint_mode="attitude_rates")
    ros = RosSide(count=1, domain_id=PRIVATE_DOMAIN_ID)
    bridge = BridgeProcess(write_parameters(tmp_path / "rates.yaml", parameters), tmp_path / "rates.log",
                           domain_id=PRIVATE_DOMAIN_ID)
    responder = ResponderProcess(port, tmp_path / "px4_rates.jsonl", system_id=1, duration_s=120.0,
                                 extra_args=responder_args(1))
    try:
        responder.start()
        ros.feeding.set()
        assert wait_until(lambda: len(responder.records("setpoint")) > 20, 20.0), bridge.log()
        eta, eta_dot = np.array(COMMAND_ETA[1]), np.array(COMMAND_ETA_DOT[1])
        yaw_rate_down = (NED_FROM_ENU @ bryant(eta) @ t_matrix(eta) @ eta_dot)[2]  # omega about world z, NED
        for record in responder.records("setpoint")[-10:]:
            assert record["type_mask"] == 3, f"failsafe hover? feeder paused up to {ros.max_feed_gap_s:.3f} s"
            np.testing.assert_allclose(record["rates"], [0.0, 0.0, yaw_rate_down], atol=1e-6)
            np.testing.assert_allclose(quat_matrix(record["q"]), expected_setpoint_rotation(1), atol=1e-6)
        # a NaN rate is rejected in this mode, and the stream goes on with the last valid command
        ros.rates[1] = (math.nan, 0.0, 0.0)
        assert wait_until(lambda: int(ros.vehicle_values(1).get("commands_rejected_by_node", "0")) > 10, 10.0)
        assert bridge.process.poll() is None
        assert all(math.isfinite(v) for r in responder.records("setpoint") for v in r["rates"])
    finally:
        ros.close()
        bridge.stop()
        responder.stop()


class _Flaky:
    """A timer callback that raises `failures` times, then counts its calls."""

    def __init__(self, failures):
        self.failures, self.calls = failures, 0

    def __call__(self):
        self.calls += 1
        if self.calls <= self.failures:
            raise RuntimeError(f"injected failure {self.calls}")


def _spin_in_thread(executor):
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    return thread


@pytest.mark.faults
def test_the_command_executor_survives_a_callback_that_raises():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("flaky", context=context)
    client_node = rclpy.create_node("flaky_client", context=context)
    given_up = []
    executor = SupervisedExecutor(node.get_logger(), num_threads=2, max_failures=5, window_s=10.0,
                                  give_up=given_up.append, context=context)
    try:
        flaky = _Flaky(failures=2)
        node.create_timer(0.05, flaky)
        node.create_service(VehicleCommand, "/flaky/command", lambda request, response: response)
        executor.add_node(node)
        thread = _spin_in_thread(executor)
        assert wait_until(lambda: flaky.calls >= 4, 5.0)
        client = client_node.create_client(VehicleCommand, "/flaky/command")
        client_executor = SingleThreadedExecutor(context=context)
        client_executor.add_node(client_node)
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(VehicleCommand.Request(drone_index=1, command="arm"))
        client_executor.spin_until_future_complete(future, timeout_sec=5.0)
        assert future.done(), "the service stopped answering after a callback raised"
        assert executor.failures == 2 and "injected failure 2" in executor.last_failure and not given_up
        assert thread.is_alive()
        client_executor.shutdown(timeout_sec=1.0)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        client_node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.faults
def test_the_command_executor_gives_up_loudly_when_it_keeps_failing():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("broken", context=context)
    given_up = []
    executor = SupervisedExecutor(node.get_logger(), num_threads=2, max_failures=3, window_s=10.0,
                                  give_up=given_up.append, context=context)
    try:
        node.create_timer(0.02, _Flaky(failures=10**6))
        executor.add_node(node)
        thread = _spin_in_thread(executor)
        thread.join(timeout=5.0)
        assert not thread.is_alive(), "spin should end once the executor gives up"
        assert executor.failures == 4 and len(given_up) == 1 and "4 times within 10 s" in given_up[0]
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
