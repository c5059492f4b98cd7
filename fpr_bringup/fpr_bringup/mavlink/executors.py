"""The executors of the bridge's vehicle-command services: supervised thread pools beside the node's own executor."""
from __future__ import annotations

import os
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable

from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

EMERGENCY_STOP_THREADS = 16  # emergency stops that may wait for their ACKs at once (fpr_bringup.mavlink.node)


def exit_loudly(reason: str) -> None:
    """Take the bridge down at once with exit status 1 and the reason on stderr (SupervisedExecutor's last
    resort): PX4's own offboard-loss failsafe (COM_OF_LOSS_T) then takes over, as for a crash."""
    print(f"mavlink_bridge: {reason}; exiting with status 1", file=sys.stderr, flush=True)
    os._exit(1)


class SupervisedExecutor(MultiThreadedExecutor):
    """A MultiThreadedExecutor that survives its callbacks. rclpy's spin re-raises the exception of a
    finished callback (MultiThreadedExecutor._spin_once_impl: future.result()), which ends spin() for good:
    the service then stops answering. Here the exception is logged with its traceback, counted
    (`failures`, on /diagnostics) and spinning resumes; more than `max_failures` within `window_s`
    means the executor itself is broken, and `give_up` (default: exit_loudly) takes the node down."""

    def __init__(self, logger, num_threads: int = 3, max_failures: int = 5, window_s: float = 10.0,
                 give_up: Callable[[str], None] = exit_loudly, context=None) -> None:
        super().__init__(num_threads=num_threads, context=context)
        self._logger = logger
        self._recent_failures: deque = deque(maxlen=max_failures + 1)
        self._window_s = window_s
        self._give_up = give_up
        self._stopping = False
        self._last_error: Exception | None = None
        self.failures = 0
        self.last_failure = ""

    def spin(self) -> None:
        while not self._stopping and self.context.ok():
            try:
                self.spin_once()
            except ExternalShutdownException:
                return
            except Exception as error:  # a callback's bug: report it and keep serving
                self._record_failure(error)

    def _record_failure(self, error: Exception) -> None:
        if error is self._last_error:
            return  # rclpy may re-raise a failed callback's exception from a later spin_once too
        self._last_error = error
        now = time.monotonic()
        self.failures += 1
        self.last_failure = repr(error)
        self._recent_failures.append(now)
        self._logger.error(f"vehicle-command executor: a callback raised {error!r} (failure {self.failures}); "
                           f"spinning on\n{''.join(traceback.format_exception(error))}")
        window = self._recent_failures
        if len(window) == window.maxlen and now - window[0] <= self._window_s:
            self._stopping = True
            self._give_up(f"vehicle-command executor failed {len(window)} times within {self._window_s:g} s "
                          f"(last: {error!r})")

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        self._stopping = True
        return super().shutdown(timeout_sec)


def vehicle_command_executors(node) -> list:
    """Each service's helper node of the bridge `node` on a SupervisedExecutor of its own, spun beside the node
    (fpr_bringup.mavlink.node's docstring); `node.command_executors` is set to them."""
    executors = []
    for helper, threads in ((node.service_node, 3), (node.emergency_node, EMERGENCY_STOP_THREADS)):
        executor = SupervisedExecutor(node.get_logger(), num_threads=threads, context=node.context)
        executor.add_node(helper)
        executors.append(executor)
    node.command_executors = executors
    return executors


