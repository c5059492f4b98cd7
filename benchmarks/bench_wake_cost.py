"""What the same work costs right after the process slept: a pure-Python loop, serialize_message and publish.

A lockstep node sleeps between messages (each waits for the previous hop), and on this VM the
first work after an idle period runs several times slower than in a tight loop (cold caches,
a descheduled virtual CPU). This prints the median cost of each operation back to back and
after sleeps of 0.1, 1 and 10 ms; the 1 ms column is the regime of the lockstep stack's nodes.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

TOPIC = "/bench/wake_cost"
PAUSES_S = (0.0, 1e-4, 1e-3, 1e-2)


def python_loop() -> int:
    total = 0
    for i in range(300):
        total += i * i
    return total


def median_after_pause(operation, pause_s: float, samples: int) -> float:
    """Median wall time of operation() in microseconds, each call preceded by a sleep of pause_s."""
    times = np.empty(samples)
    for k in range(samples + 20):  # the first 20: warm-up
        if pause_s:
            time.sleep(pause_s)
        start = time.perf_counter()
        operation()
        if k >= 20:
            times[k - 20] = time.perf_counter() - start
    return float(np.median(times)) * 1e6


def subscriber(seconds: float) -> None:
    """The other process: one subscription on an EventsExecutor, as the nodes have."""
    import rclpy
    from fpr_msgs.msg import RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, make_executor

    rclpy.init()
    node = rclpy.create_node("wake_cost_subscriber")
    node.create_subscription(RobotState, TOPIC, lambda _message: None, CONTROL_QOS)
    executor = make_executor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=300, help="calls per operation and pause (default 300)")
    parser.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscriber:
        subscriber(120.0)
        return

    import rclpy
    from fpr_msgs.msg import RobotState
    from rclpy.serialization import serialize_message

    from fpr_control.interface.ros_interface import CONTROL_QOS

    rclpy.init()
    node = rclpy.create_node("wake_cost_publisher")
    other = subprocess.Popen([sys.executable, __file__, "--subscriber"])
    try:
        publisher = node.create_publisher(RobotState, TOPIC, CONTROL_QOS)
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        if publisher.get_subscription_count() == 0:
            sys.exit("bench_wake_cost: the subscriber process never matched")
        time.sleep(0.5)
        message = RobotState(step=1, q=np.linspace(0.0, 1.0, 18), q_dot=np.linspace(-1.0, 0.0, 18))
        message.header.frame_id = "world"
        operations = {"pure-Python loop (300 additions)": python_loop,
                      "serialize_message(RobotState)": lambda: serialize_message(message),
                      "publish(RobotState), 1 subscriber process": lambda: publisher.publish(message)}
        print(f"median of {args.samples} calls, in microseconds, after a sleep of:")
        print(f"  {'':<44}" + "".join(f"{f'{p * 1e3:g} ms':>10}" for p in PAUSES_S))
        for label, operation in operations.items():
            costs = [median_after_pause(operation, pause, args.samples) for pause in PAUSES_S]
            print(f"  {label:<44}" + "".join(f"{cost:10.1f}" for cost in costs)
                  + f"   ({costs[2] / costs[0]:.1f}x at 1 ms)")
    finally:
        other.kill()
        other.wait()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
