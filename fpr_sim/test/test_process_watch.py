"""process_watch's wait (the one test_px4_stack.py waits with): a child that dies ends it at once, named, its last lines
shown; a condition that holds returns; a live child that never helps times out naming what was awaited."""
import subprocess
import sys
import time

import pytest

from process_watch import ProcessExited, wait_until, watch_popen, watch_stack

DIES_AT_ONCE = "import sys; print('loading the kernels'); sys.stderr.write('fatal: no PX4 on TCP 4560\\n'); sys.exit(3)"


def start(tmp_path, code):
    log_path = tmp_path / "child.log"
    with open(log_path, "wb") as log:
        process = subprocess.Popen([sys.executable, "-c", code], stdout=log, stderr=subprocess.STDOUT)
    return process, log_path


def test_a_child_that_dies_at_once_ends_a_600_s_wait_within_seconds_named_with_its_last_lines(tmp_path):
    process, log_path = start(tmp_path, DIES_AT_ONCE)
    began = time.monotonic()
    with pytest.raises(ProcessExited) as raised:
        wait_until(lambda: False, 600.0, [watch_popen("px4_simulator", process, log_path)], "the simulator's banner")
    assert time.monotonic() - began < 5.0
    message = str(raised.value)
    assert "px4_simulator exited with code 3 while waiting for the simulator's banner" in message, message
    assert "loading the kernels" in message and "fatal: no PX4 on TCP 4560" in message, message


def test_a_condition_that_holds_returns_even_if_the_child_has_done_its_part_and_exited(tmp_path):
    process, log_path = start(tmp_path, "print('done')")
    process.wait(timeout=30.0)
    wait_until(lambda: True, 1.0, [watch_popen("helper", process, log_path)], "anything")


def test_a_live_child_that_never_helps_times_out_naming_what_was_awaited(tmp_path):
    process, log_path = start(tmp_path, "import time; time.sleep(60)")
    try:
        with pytest.raises(AssertionError, match="the controllers' commands: not within 0.3 s") as raised:
            wait_until(lambda: False, 0.3, [watch_popen("slow", process, log_path)], "the controllers' commands")
        assert not isinstance(raised.value, ProcessExited)
    finally:
        process.kill()
        process.wait(timeout=10.0)


def test_a_stack_node_that_dies_at_once_is_named_with_its_last_lines(tmp_path):
    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import ProcessSpec

    output = tmp_path / "stack.log"
    with open(output, "w") as sink:
        stack = Stack([ProcessSpec("px4_simulator", (sys.executable, "-c", DIES_AT_ONCE))], output=sink, announce=sink,
                      monitor=False).start()
        try:
            began = time.monotonic()
            with pytest.raises(ProcessExited, match="(?s)px4_simulator exited with code 3.*fatal: no PX4"):
                wait_until(lambda: False, 600.0, watch_stack(stack), "the simulator's banner")
            assert time.monotonic() - began < 5.0
        finally:
            stack.stop()
