"""Spinning helpers and node processes shared by the ROS tests of fpr_bringup."""
import signal
import subprocess
import time
from pathlib import Path


INSTALL = Path(__file__).resolve().parents[2] / "install"
NODE_EXECUTABLES = {"simulator": INSTALL / "fpr_sim/lib/fpr_sim/simulator",
                    "passive_controller": INSTALL / "fpr_control/lib/fpr_control/passive_controller",
                    "attitude_controller": INSTALL / "fpr_control/lib/fpr_control/attitude_controller",
                    "attitude_controllers": INSTALL / "fpr_control/lib/fpr_control/attitude_controllers",
                    "controllers": INSTALL / "fpr_control/lib/fpr_control/controllers",
                    "state_estimator": INSTALL / "fpr_control/lib/fpr_control/state_estimator",
                    "recorder": INSTALL / "fpr_bringup/lib/fpr_bringup/recorder"}


def spin_until(node, condition, timeout: float) -> bool:
    """Spin `node` until `condition()` holds or `timeout` seconds pass; returns whether it held."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if condition():
            return True
    return False


def spin_future(node, future, timeout: float):
    """Spin `node` until `future` is done (asserting it is within `timeout` s); its result."""
    import rclpy

    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    assert future.done(), "no answer in time"
    return future.result()


def start_node(name: str, *arguments: str) -> subprocess.Popen:
    """The node's executable with the shipped parameter file and `arguments` (inside --ros-args), output merged."""
    from fpr_control.common.config_files import config_path

    return subprocess.Popen([str(NODE_EXECUTABLES[name]), "--ros-args", "--params-file",
                             str(config_path("params.yaml")), *arguments],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop_node(process: subprocess.Popen, timeout: float = 15.0) -> str:
    """SIGINT (SIGKILL after `timeout`), then the whole output."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
    return process.communicate()[0]
