"""The simulator node with PX4 in the loop: the plant is the physics of three PX4 SITL instances (fpr_sim.px4.hil_loop).

Everything the simulator node publishes (/fpr/state, the ground truth, /droneN/state, poses,
markers, /clock, diagnostics) and its ROS lockstep are the simulator node's: the passive
controller, the attitude controllers' setpoint pass-through and the MAVLink bridge run unchanged.
What differs is the plant's input: not the commands' thrust and torques but the rotor models driven
by PX4's HIL_ACTUATOR_CONTROLS (PX4's attitude and rate loops replace the sliding-mode torques; the
bridge streams the same commands to PX4 as attitude setpoints). The commands of each step are still
awaited before the step is taken, so the bridge has forwarded the setpoints answering the state.

While the three PX4s are not all armed the plant is held (hil_loop's docstring) and the state of
the same step is published again at each exchange, so the controllers keep answering it and the
bridge keeps a fresh setpoint stream (PX4 needs one before OFFBOARD). Parameters: the simulator's,
plus `px4_sitl_file` (default: the shipped fpr_sim/config/px4_sitl.yaml). A PX4 that does not
connect, dies or stays silent stops the node with a line naming it (exit 2) rather than hanging; late answers and the
share of late exchanges are on /diagnostics.

One clock (docs/px4.md): PX4's lockstep time (the HIL time, from 0 at the first exchange) goes out on
PX4_CLOCK_TOPIC every `telemetry_every_steps` plant steps, held or not: the MAVLink bridge runs on it
(use_sim_time, its /clock remapped there), since /clock stands while the plant is held and PX4 does not. In
lockstep, once the plant moves, it integrates past a state only when the bridge reports that state's setpoints
sent (SETPOINT_PROGRESS_TOPIC, fpr_sim.px4.setpoint_gate; the reports come on a helper node of their own, spun in
a thread beside the node's executor, since the wait blocks the node's callback).
"""
from __future__ import annotations

import sys

from fpr_msgs.msg import SetpointProgress
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import ParameterError
from fpr_control.interface.ros_interface import (PX4_CLOCK_TOPIC, SETPOINT_PROGRESS_TOPIC, TELEMETRY_QOS, declare,
                                                 run_node)
from fpr_control.maths.trajectory import MissionError

from fpr_sim.px4.hil_config import HilConfig
from fpr_sim.px4.hil_link import HilLink, HilLockstep, HilPeerError
from fpr_sim.px4.hil_loop import START_TIME_US, Px4Loop
from fpr_sim.px4.setpoint_gate import SetpointGate
from fpr_sim.plant.plant import PlantError
from fpr_sim.nodes.simulator_node import SimulatorNode


class Px4SimulatorNode(SimulatorNode):
    def declare_plant_parameters(self) -> None:
        self.px4_file = declare(self, "px4_sitl_file", "", "PX4 SITL rotor/sensor/link parameter file "
                                "(empty: fpr_sim/config/px4_sitl.yaml)")

    def __init__(self, **node_options) -> None:
        super().__init__(**node_options)
        self.hil_config = HilConfig.from_yaml(self.px4_file or config_path("px4_sitl.yaml", "fpr_sim"))
        link = self.hil_config.link
        links = [HilLink(f"px4 instance {i}", link.base_port + i) for i in range(3)]
        lockstep = HilLockstep(links, link.answer_timeout_s, link.late_after_s)
        self.px4 = Px4Loop(self.plant, self.params, self.hil_config, lockstep)
        self.get_logger().info(f"waiting for three PX4 SITL instances on TCP {link.base_port}..{link.base_port + 2}")
        try:
            lockstep.connect(link.connect_timeout_s)
        except HilPeerError:
            lockstep.close()
            raise
        self.get_logger().info("three PX4s connected; the plant is held until all three are armed")
        simulator_values = self.diagnostics.extra
        self.diagnostics.extra = lambda: (*simulator_values(), *self.link_values(), *self.gate_values())
        self.create_timer(1.0, self.report_links)
        self.px4_clock_publisher = self.create_publisher(Clock, PX4_CLOCK_TOPIC, 10)
        self._px4_clock = Clock()
        rate = self.params.control_rate_hz
        self.gate = SetpointGate(link.bridge_timeout_s, self.core.timer.timing.resend_after_s,
                                 lambda step: round(step * 1e9 / rate))
        self.gate_node = Node(f"{self.get_name()}_setpoint_progress", namespace=self.get_namespace(),
                              context=self.context, use_global_arguments=False, start_parameter_services=False)
        self.gate_node.create_subscription(
            SetpointProgress, SETPOINT_PROGRESS_TOPIC,
            lambda m: self.gate.report(m.forwarding, m.step, m.clear_until.sec * 1_000_000_000 + m.clear_until.nanosec),
            TELEMETRY_QOS)

    def link_values(self) -> list[tuple[str, object]]:
        """The PX4 links' counters on /diagnostics (fpr-demo --px4 reports the late share from them)."""
        lockstep = self.px4.lockstep
        values: list[tuple[str, object]] = [
            ("px4_holding", self.px4.holding), ("px4_time_s", f"{self.px4.time_us * 1e-6:.3f}"),
            ("px4_exchanges", lockstep.exchanges), ("px4_late_exchanges", lockstep.late_exchanges),
            ("px4_late_share", f"{lockstep.late_share:.6f}"), ("px4_bad_outputs", self.px4.bad_outputs)]
        for i, link in enumerate(lockstep.links):
            stats = link.stats
            values += [(f"px4_{i}_answers", stats.answers), (f"px4_{i}_late_answers", stats.late_answers),
                       (f"px4_{i}_stale_answers", stats.stale_answers), (f"px4_{i}_lies", stats.lies),
                       (f"px4_{i}_worst_wait_ms", f"{stats.worst_wait_s * 1e3:.1f}")]
        return values

    def gate_values(self) -> list[tuple[str, object]]:
        """The wait for the bridge's setpoints on /diagnostics (in fpr-demo's summary with the other px4_ values)."""
        stats = self.gate.stats
        return [("px4_bridge_reports", stats.reports), ("px4_bridge_waits", stats.waits),
                ("px4_bridge_resends", stats.resends), ("px4_bridge_timeouts", stats.timeouts),
                ("px4_bridge_lies", stats.lies), ("px4_bridge_bypassed", self.gate.bypassed),
                ("px4_bridge_worst_wait_ms", f"{stats.worst_wait_s * 1e3:.1f}")]

    def publish_state(self) -> None:
        self.gate.published(self.core.step)  # first: the bridge may report on this state before publish returns
        super().publish_state()

    def integrate(self) -> bool:
        """The plant driven by PX4's motor outputs through the rotor models (the commands' u1 and tau unused), once
        the bridge has sent this state's setpoints (lockstep, the plant moving); PX4's clock published."""
        if self.core.lockstep and not self.px4.holding:
            problem = self.gate.wait(self.core.step, self.resend_state)
            if problem:
                self.get_logger().error(problem)
                self.diagnostics.problem("bridge", problem)
        try:
            moved = self.px4.step(self.core.state, self.core.next_state)
        except HilPeerError as error:
            self.get_logger().error(f"PX4 in the loop stopped: {error}")
            self.refusal = str(error)  # run_node stops the node with this line
            raise PlantError(f"PX4 in the loop stopped: {error}") from error
        if self.px4.steps % self.core.schedule.telemetry_every == 0:
            self._px4_clock.clock.sec, self._px4_clock.clock.nanosec = divmod(
                (self.px4.time_us - START_TIME_US) * 1000, 1_000_000_000)
            self.px4_clock_publisher.publish(self._px4_clock)
        return moved

    def report_links(self) -> None:
        lockstep = self.px4.lockstep
        for link in lockstep.links:
            s = link.stats
            self.diagnostics.problem(f"{link.name} lies", f"{s.lies} lying answers" if s.lies else None)
        self.diagnostics.problem("px4 hold", "plant held: not all three PX4s armed" if self.px4.holding else None)
        gate = self.gate
        self.diagnostics.problem("bridge", gate.last_problem if gate.bypassed else None)
        lies = gate.stats.lies
        self.diagnostics.problem("bridge lies", f"{lies} lying setpoint reports" if lies else None)
        self.get_logger().info(
            f"px4: t = {self.px4.time_us * 1e-6:.2f} s, exchanges {lockstep.exchanges}, late share "
            f"{lockstep.late_share:.3f}, worst waits "
            + ", ".join(f"{link.stats.worst_wait_s * 1e3:.1f} ms" for link in lockstep.links)
            + (", holding" if self.px4.holding else ""), throttle_duration_sec=5.0)


    def destroy_node(self) -> None:
        gate_node = getattr(self, "gate_node", None)
        if gate_node is not None:
            gate_node.destroy_node()
        super().destroy_node()


def setpoint_progress_executor(node: Px4SimulatorNode) -> list:
    """The bridge's reports on an executor of their own (run_node's `background`): the wait blocks the node's."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node.gate_node)
    return [executor]


def main(args=None) -> int:
    return run_node(Px4SimulatorNode, (ParameterError, MissionError, FileNotFoundError, HilPeerError), args,
                    background=setpoint_progress_executor)


if __name__ == "__main__":
    sys.exit(main())
