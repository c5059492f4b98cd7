"""Live gain tuning on a running controller node: a new gain is applied, a bad value or a model key refused."""
import time

import numpy as np
import pytest

from ros_probe import spin_until, start_node, stop_node

pytestmark = pytest.mark.ros


def _set(node, client, name, value):
    from rclpy.parameter import Parameter

    future = client.set_parameters([Parameter(name, value=value)])
    assert spin_until(node, future.done, 10), f"no answer to setting {name}"
    return future.result().results[0]


def _command_for(ros_node, setpoint_publisher, commands, step):
    from fpr_msgs.msg import AttitudeSetpoint

    setpoint = AttitudeSetpoint(drone_index=1, step=step)
    setpoint.measured_eta = [0.05, -0.02, 0.0]
    setpoint.thrust_world.z = 20.0
    for _ in range(20):   # re-sent as the simulator's watchdog would: an answer lost before discovery settled
        setpoint_publisher.publish(setpoint)
        if spin_until(ros_node, lambda: any(c.step == step for c in commands), 0.5):
            return next(c for c in commands if c.step == step)
    raise AssertionError(f"no command for step {step}")


def test_a_running_attitude_controller_takes_new_gains_and_refuses_bad_ones(ros_node):
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand
    from rclpy.parameter_client import AsyncParameterClient

    from fpr_control.controllers.attitude_controller import AttitudeController
    from fpr_control.common.config_files import config_path
    from fpr_control.common.parameters import RobotParameters
    from fpr_control.interface.ros_interface import CONTROL_QOS, drone_topic

    process = start_node("attitude_controller", "-p", "drone_index:=1", "-r", "__ns:=/drone1",
                         "-p", "control.attitude_observer_gain:=0.0")
    try:
        commands = []
        ros_node.create_subscription(DroneCommand, drone_topic(1, "command"), commands.append, CONTROL_QOS)
        setpoints = ros_node.create_publisher(AttitudeSetpoint, drone_topic(1, "setpoint"), CONTROL_QOS)
        client = AsyncParameterClient(ros_node, "/drone1/attitude_controller")
        assert spin_until(ros_node, lambda: client.services_are_ready(), 20)
        assert spin_until(ros_node, lambda: setpoints.get_subscription_count()
                          and ros_node.count_publishers(drone_topic(1, "command")), 20)
        time.sleep(0.5)
        before = _command_for(ros_node, setpoints, commands, 1)
        assert _set(ros_node, client, "control.smc_ks", 30).successful          # an integer for a float: taken
        after = _command_for(ros_node, setpoints, commands, 2)
        # Independent expectation: the pure controller with the new gain, on the same state and setpoint.
        expected = {}
        for ks in (10.0, 30.0):
            params = RobotParameters.from_yaml(config_path("params.yaml")).replace(smc_ks=ks,
                                                                                   attitude_observer_gain=0.0)
            _, torque = AttitudeController(params, drones=1).update(np.array([0.05, -0.02, 0.0]), np.zeros(3),
                                                                   np.array([0, 0, 20.0]), np.zeros(3), np.zeros(3),
                                                                   np.zeros(3))
            expected[ks] = torque
        np.testing.assert_allclose([before.torque.x, before.torque.y, before.torque.z], expected[10.0], atol=1e-12)
        np.testing.assert_allclose([after.torque.x, after.torque.y, after.torque.z], expected[30.0], atol=1e-12)
        refused = _set(ros_node, client, "control.smc_ks", -1.0)
        assert not refused.successful and "out of range" in refused.reason
        refused = _set(ros_node, client, "drone.mass", 2.0)
        assert not refused.successful and "read-only" in refused.reason.lower()
        unchanged = _command_for(ros_node, setpoints, commands, 3)   # still the accepted gain
        np.testing.assert_allclose([unchanged.torque.x, unchanged.torque.y, unchanged.torque.z], expected[30.0],
                                   atol=1e-12)
        assert process.poll() is None
    finally:
        output = stop_node(process)
    assert "retuned control.smc_ks 10 -> 30" in output and "Traceback" not in output
