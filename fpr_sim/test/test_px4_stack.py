"""The whole `fpr-launch --px4` stack, and `fpr-demo --px4`, as processes against three fake PX4s (HIL peers and MAVLink
autopilots): PX4's motor outputs fly the plant, the bridge streams the controllers' setpoints to the right vehicles, a
dead PX4 is named, the demo arms the PX4s and writes its report.

Each fake PX4 is two peers, as a PX4 SITL instance is: a simulator-API peer (fake_px4_hil: TCP to
px4_simulator, answers HIL_SENSOR with the motor outputs of a levelling loop around a fixed thrust)
and a MAVLink autopilot (px4_responder in fpr_bringup/test: UDP to the bridge, records every setpoint). The
instances are numbered from a random first instance K (link.base_port 4560 + K of a px4_sitl.yaml
copy), so the ports are 4560 + K + i and 14540 + K + i and the system ids K + i + 1, as for real
PX4 instances K..K + 2, away from a PX4 SITL that may run on this machine. Every wait watches the
processes (process_watch): a node or fake autopilot that dies ends it at once, naming it and its last lines.
"""
import math
import random
import threading
import time

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters

from fake_px4_hil import ROTOR, FakePx4Hil
from process_watch import Watched, wait_until, watch_popen, watch_stack

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PARAMS = RobotParameters.from_yaml(config_path("params.yaml"))
HOVER_OUTPUT = 0.5  # each fake PX4 holds 4 x 15 N x 0.5 = 30 N: the robot (7.3 kg, 71.6 N) climbs
FLOWN_STEPS = 400
SETTLED_STEP = 100  # the motors' lag (20 ms) settled: 5 time constants after the plant starts (held until
#                     the three fake PX4s have answered once, which varies on a loaded machine)
TIMEOUT_S = 600.0  # wall seconds for the stack to start (kernels load) and fly; generous on a loaded machine
# The fake autopilots count on the wall clock, the bridge on PX4's (the simulation's): at a real-time factor r its
# 50 Hz stream is 50 r Hz of wall time (r was 0.015 on a loaded machine while the plant was held), so they take a
# gap of up to this many wall seconds as a live stream and keep OFFBOARD (PX4 itself counts in its own time).
WALL_CLOCK_AUTOPILOT = ("--stream-gap-s", "60", "--offboard-loss-s", "60")


class Lines:
    """The stack's output (a file-like object for Stack), kept for the test to look at."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self._lock = threading.Lock()

    def write(self, text: str) -> None:
        with self._lock:
            self.lines.append(text)

    def flush(self) -> None:
        pass

    def has(self, fragment: str) -> bool:
        with self._lock:
            return any(fragment in line for line in self.lines)

    def text(self) -> str:
        with self._lock:
            return "".join(self.lines)


class Listener:
    """A test-side node recording the ground truth and each drone's command thrust."""

    def __init__(self) -> None:
        import rclpy
        from fpr_msgs.msg import DroneCommand, RobotState
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("px4_stack_test", context=self.context)
        # Best effort, as the critical path is published, but deep: this Python executor may lag the 1 kHz stack.
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.truth: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # step -> (q, q_dot)
        self.thrusts: dict[int, list[float]] = {1: [], 2: [], 3: []}
        self.node.create_subscription(RobotState, "/fpr/state_truth",
                                      lambda m: self.truth.setdefault(int(m.step), (np.array(m.q), np.array(m.q_dot))),
                                      deep)
        self.command_subscriptions = [
            self.node.create_subscription(DroneCommand, f"/drone{index}/command",
                                          lambda m, i=index: self.thrusts[i].append(float(m.thrust)), deep)
            for index in (1, 2, 3)]
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except Exception:  # noqa: BLE001 - the context shut down under the spin
            pass

    def commands_matched(self) -> bool:
        """Whether the controllers' command publishers are in this node's graph (the truth's publisher may be seen
        long before the controllers' process)."""
        return all(subscription.get_publisher_count() > 0 for subscription in self.command_subscriptions)

    def close(self) -> None:
        self.context.try_shutdown()
        self.thread.join(timeout=5.0)


def vertical_lift(tilts_cos: np.ndarray, vertical_speed: float, duration: float) -> float:
    """Closed form of the climb: the robot as one rigid body of mass M under three thrusts of HOVER_OUTPUT x
    60 N (the motor lag long settled), tilted by the drones' attitudes, and gravity, no drag, from a vertical
    speed: z gained over `duration` seconds."""
    mass = PARAMS.platform_mass + 3 * (PARAMS.leg_mass + PARAMS.drone_mass)
    acceleration = 4 * ROTOR.max_rotor_thrust * HOVER_OUTPUT * float(np.sum(tilts_cos)) / mass - PARAMS.gravity
    return vertical_speed * duration + 0.5 * acceleration * duration ** 2


def watch_responders(responders) -> list[Watched]:
    return [watch_popen(f"fake autopilot {i} (px4_responder)", responder.process, responder.log_path)
            for i, responder in enumerate(responders)]


def body_z_vertical(eta: np.ndarray) -> float:
    """z component of R e_z for R = Rx(phi) Ry(theta) Rz(psi) (docs/conventions.md): cos(phi) cos(theta)."""
    return math.cos(eta[0]) * math.cos(eta[1])


@pytest.fixture
def px4_stack(tmp_path):
    from fpr_bringup.launch_stack import Stack
    from px4_responder import ResponderProcess
    from fpr_bringup.stack import StackOptions

    first = random.randint(100, 240)
    text = config_path("px4_sitl.yaml", "fpr_sim").read_text()
    assert "base_port: 4560" in text
    sitl = tmp_path / "px4_sitl.yaml"
    sitl.write_text(text.replace("base_port: 4560", f"base_port: {4560 + first}"))
    responders = [ResponderProcess(14540 + first + i, tmp_path / f"autopilot{i}.jsonl", system_id=first + i + 1,
                                   duration_s=TIMEOUT_S, extra_args=WALL_CLOCK_AUTOPILOT).start() for i in range(3)]
    options = StackOptions(backend="px4_sitl", px4_sitl_file=str(sitl), mission=str(config_path("mission_short.yaml")),
                           noise=False, drag=False, monitored=True)
    output = Lines()
    # The simulator starts once the listener reads the ground truth: it publishes the held step 0 only then.
    nodes = [spec if spec.label != "simulator" else
             type(spec)(**{**spec.__dict__, "parameters": spec.parameters + (("min_truth_subscribers", 1),)})
             for spec in options.nodes()]
    stack = Stack(nodes, output=output, announce=output)
    peers: list[FakePx4Hil] = []
    listener = None
    try:
        listener = Listener()
        stack.start()
        yield stack, output, responders, listener, peers, first
    finally:
        stack.stop()
        for peer in peers:
            peer.stop()
        for responder in responders:
            responder.stop()
        if listener is not None:
            listener.close()


def test_px4_stack_flies_on_the_fake_px4s_outputs_streams_the_setpoints_and_names_a_dead_px4(px4_stack):
    stack, output, responders, listener, peers, first = px4_stack
    watched = watch_stack(stack) + watch_responders(responders)
    waiting = f"waiting for three PX4 SITL instances on TCP {4560 + first}"
    wait_until(lambda: output.has(waiting), TIMEOUT_S, watched, f"px4_simulator's '{waiting}'")
    wait_until(listener.commands_matched, TIMEOUT_S, watched, "the controllers' commands in the test's graph")
    time.sleep(0.5)  # their side of the match: a flight of a few hundred steps can be over before a late one
    peers += [FakePx4Hil(4560 + first + i, hover_output=HOVER_OUTPUT) for i in range(3)]
    for peer in peers:
        peer.start()
    flown_s = FLOWN_STEPS * PARAMS.dt
    wait_until(lambda: (stack.monitor.sim_time or 0.0) >= flown_s - 1e-9, TIMEOUT_S, watched,
               f"{flown_s:g} s of simulated flight")
    assert all(peer.error is None for peer in peers), [peer.error for peer in peers]

    # The plant flew on PX4's outputs: the closed-form climb of three 30 N thrusts, level and centred.
    assert {0, SETTLED_STEP, FLOWN_STEPS} <= set(listener.truth), sorted(listener.truth)[:5]
    (start, _), (settled, settled_rate), (end, _) = (listener.truth[k] for k in (0, SETTLED_STEP, FLOWN_STEPS))
    tilts = np.array([body_z_vertical(settled[9 + 3 * i:12 + 3 * i]) for i in range(3)])
    climb = vertical_lift(tilts, settled_rate[2], (FLOWN_STEPS - SETTLED_STEP) * PARAMS.dt)
    assert climb > 0.05
    assert end[2] - settled[2] == pytest.approx(climb, rel=0.02), (end[2] - settled[2], climb)  # measured: 0.5 %
    np.testing.assert_allclose(end[:2], start[:2], atol=0.02)  # three equal thrusts: no sideways drift
    np.testing.assert_allclose(end[9:18], start[9:18], atol=0.05)  # the fakes hold their attitude

    # The bridge streamed the controllers' commands to each autopilot, addressed to its system id, the thrust
    # normalised by 4 x max_rotor_thrust (60 N, px4_sitl.yaml's rotors).
    for index, responder in enumerate(responders, start=1):
        setpoints = responder.records("setpoint")
        assert len(setpoints) > 5, f"autopilot {index}: {len(setpoints)} setpoints"
        assert {s["target_system"] for s in setpoints} == {first + index}
        assert not responder.records("setpoint_ignored")
        commanded = np.array(listener.thrusts[index]) / 60.0
        assert commanded.size > FLOWN_STEPS // 2
        thrusts = np.array([s["thrust"] for s in setpoints])
        assert np.all((thrusts >= commanded.min() - 1e-3) & (thrusts <= commanded.max() + 1e-3)), \
            (index, thrusts.min(), thrusts.max(), commanded.min(), commanded.max())

    # A PX4 that dies is named: px4_simulator stops with the instance's name, fpr-launch reports the node.
    peers[1].stop()
    assert stack.wait(timeout=60.0) == "died", output.text()[-3000:]
    label, _code = stack.failure
    assert label == "simulator"
    assert f"px4 instance 1 (TCP {4561 + first})" in stack.failure_message(), stack.failure_message()


def connect_when_listening(port: int, deadline_s: float, watched: list[Watched]) -> FakePx4Hil:
    """A disarmed fake PX4 HIL peer connected to px4_simulator's port, retried while the node is not listening yet."""
    connected: list[FakePx4Hil] = []

    def try_to_connect() -> bool:
        peer = FakePx4Hil(port, hover_output=0.398, armed=False)  # the robot's hover: 23.9 N of 60 N per drone
        peer.start()
        peer.join(0.3)
        if peer.is_alive():
            connected.append(peer)
        return bool(connected)

    wait_until(try_to_connect, deadline_s, watched, f"px4_simulator listening on TCP {port}", poll_s=0.5)
    return connected[0]


def test_fpr_demo_px4_arms_the_fake_px4s_and_writes_the_simulated_demos_report(tmp_path):
    import json
    import subprocess
    import sys

    from px4_responder import ResponderProcess
    from fpr_control.interface.frames import bryant_to_quat_ned_frd
    from fpr_control.maths.trajectory import Mission
    from fpr_sim.loop.closed_loop import initial_coordinates

    first = random.randint(100, 240)
    sitl = tmp_path / "px4_sitl.yaml"
    sitl.write_text(
        config_path("px4_sitl.yaml", "fpr_sim").read_text().replace("base_port: 4560", f"base_port: {4560 + first}")
    )
    mission = config_path("mission_short.yaml")
    q0, _ = initial_coordinates(PARAMS, Mission.from_yaml(mission))
    # Each autopilot reports the attitude its drone starts with: the demo arms once the estimates agree.
    responders = [ResponderProcess(
        14540 + first + i, tmp_path / f"autopilot{i}.jsonl", system_id=first + i + 1, duration_s=TIMEOUT_S,
        extra_args=(*WALL_CLOCK_AUTOPILOT,
                    "--quat-ned-frd", ",".join(f"{v:.9f}" for v in bryant_to_quat_ned_frd(q0[9 + 3 * i:12 + 3 * i]))))
        .start() for i in range(3)]
    out = tmp_path / "out"
    demo_log = tmp_path / "demo.log"
    with open(demo_log, "wb") as log:  # a file, not a pipe: nobody reads the demo's output while the test waits
        demo = subprocess.Popen([sys.executable, "-m", "fpr_bringup.demo", "--px4", "--px4-sitl-file", str(sitl),
                                 "--mission", str(mission), "--duration", "0.3", "--out", str(out)],
                                stdout=log, stderr=subprocess.STDOUT)
    watched = [watch_popen("fpr-demo --px4", demo, demo_log), *watch_responders(responders)]
    peers = []
    done = threading.Event()

    def arm_as_the_autopilots_are_armed() -> None:  # one PX4: its HIL outputs arm with its MAVLink side
        while not done.wait(0.05):
            for peer, responder in zip(peers, responders):
                peer.armed = peer.armed or any(c["command"] == 400 and c["result"] == 0
                                               for c in responder.records("command"))

    arming = threading.Thread(target=arm_as_the_autopilots_are_armed, daemon=True)
    try:
        peers += [connect_when_listening(4560 + first + i, TIMEOUT_S, watched) for i in range(3)]
        arming.start()
        demo.wait(timeout=TIMEOUT_S)
    finally:
        done.set()
        if demo.poll() is None:
            demo.kill()
        for peer in peers:
            peer.stop()
        for responder in responders:
            responder.stop()
    stdout = demo_log.read_text(errors="replace")
    assert demo.returncode == 0, stdout[-3000:]
    for responder in responders:  # OFFBOARD first, then armed: each autopilot saw both, in that order
        commands = [(c["command"], c["result"]) for c in responder.records("command") if c["command"] in (176, 400)]
        assert commands[-2:] == [(176, 0), (400, 0)], commands
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration_s"] == pytest.approx(0.3)
    assert set(summary) >= {"mean_abs_error", "max_abs_error", "real_time_factor", "seed", "controller_parameters"}
    px4 = summary["px4"]
    assert px4["px4_exchanges"] > 0
    # The late share is the share of exchanges in which some instance answered late: it agrees with the exchange
    # counters and with each instance's own count of late answers (one late answer makes its exchange late).
    late = [px4[f"px4_{i}_late_answers"] for i in range(3)]
    assert max(late) <= px4["px4_late_exchanges"] <= min(sum(late), px4["px4_exchanges"]), px4
    assert px4["px4_late_share"] == pytest.approx(px4["px4_late_exchanges"] / px4["px4_exchanges"], abs=1e-6)
    assert all(0 < px4[f"px4_{i}_answers"] <= peer.sensors for i, peer in enumerate(peers)), px4
    # The plant waited for the bridge's setpoints (One clock, docs/px4.md): it reported, never lied nor timed out.
    assert px4["px4_bridge_reports"] > 0 and px4["px4_bridge_lies"] == 0 and px4["px4_bridge_timeouts"] == 0, px4
    assert (out / "recording" / "metadata.yaml").is_file()
    assert (out / "fig6_passive_coordinates.png").is_file() and (out / "tracking_errors.png").is_file()
    assert "Table II" in stdout and "PX4 in the loop: late answers at" in stdout
