"""The HIL physics' wait for the MAVLink bridge (fpr_sim.px4.setpoint_gate) against fake bridges in a thread: one that
reports on time, late (after a resend), never, only from the past, or lies (a step not published, a clear_until
before its own step or far beyond it). Wall-clock timeouts are short; nothing asserts how long a wait took."""
import threading

import pytest

from fpr_sim.px4.setpoint_gate import MAX_LEAD_S, SetpointGate

RATE_HZ = 1000.0
TICK_NS = 20_000_000  # the bridge's 50 Hz ticks


def step_ns(step):
    return round(step * 1e9 / RATE_HZ)


def clear_after(step):
    """The honest clear_until after sending step's command: the next tick."""
    return (step_ns(step) // TICK_NS + 1) * TICK_NS


@pytest.fixture
def gate():
    return SetpointGate(timeout_s=0.5, resend_after_s=0.05, step_ns=step_ns)


def later(delay_s, action):
    timer = threading.Timer(delay_s, action)
    timer.start()
    return timer


def test_no_report_yet_means_no_bridge_in_the_loop(gate):
    gate.published(20)
    assert not gate.engaged
    assert gate.wait(20, resend=lambda: pytest.fail("no bridge: nothing to resend for")) == ""
    assert gate.stats.waits == 0


def test_a_cleared_step_passes_and_the_next_tick_waits_for_its_report(gate):
    gate.published(0)
    assert gate.report(True, 0, clear_after(0))
    for step in range(1, 20):  # inside the tick the bridge has already cleared
        gate.published(step)
        assert gate.wait(step, resend=lambda: None) == ""
    gate.published(20)
    resends = []
    timer = later(0.02, lambda: gate.report(True, 20, clear_after(20)))
    assert gate.wait(20, resend=lambda: resends.append(1)) == ""  # returned on the report, within the timeout
    timer.join()
    assert gate.stats.waits == 1 and gate.stats.timeouts == 0 and not gate.bypassed


def test_a_lost_command_is_asked_again_by_resending_the_state(gate):
    gate.published(0)
    gate.report(True, 0, clear_after(0))
    gate.published(20)

    def resend():  # the controllers answer the state again; the bridge now has the command and reports
        if not resends:
            later(0.01, lambda: gate.report(True, 20, clear_after(20)))
        resends.append(1)

    resends = []
    assert gate.wait(20, resend) == ""
    assert len(resends) >= 1 and gate.stats.resends >= 1 and not gate.bypassed


@pytest.mark.parametrize("silent", [True, False])
def test_a_bridge_silent_or_behind_ends_the_wait_and_is_bypassed_until_it_catches_up(gate, silent):
    gate.published(0)
    gate.report(True, 0, clear_after(0))
    gate.published(20)
    ticker = threading.Event()

    def report_the_past():  # reports, but never beyond step 0's tick
        while not ticker.wait(0.05):
            gate.report(True, 0, clear_after(0))

    thread = None if silent else threading.Thread(target=report_the_past, daemon=True)
    if thread is not None:
        thread.start()
    try:
        problem = gate.wait(20, resend=lambda: None)
    finally:
        ticker.set()
        if thread is not None:
            thread.join()
    assert ("silent" in problem) == silent and ("behind" in problem) == (not silent), problem
    assert "step 20" in problem and gate.bypassed and gate.stats.timeouts == 1
    gate.published(40)  # the plant goes on without waiting
    assert gate.wait(40, resend=lambda: pytest.fail("bypassed: no wait")) == ""
    assert gate.report(True, 40, clear_after(40))  # caught up with the newest state: waited for again
    assert not gate.bypassed
    gate.published(60)
    assert gate.wait(60, resend=lambda: None) != ""  # and it is silent again: one more timeout
    assert gate.stats.timeouts == 2


@pytest.mark.parametrize("step, clear_until, why", [
    (21, clear_after(21), "a step not published yet"),
    (20, step_ns(20), "clear_until at or before its step"),
    (20, step_ns(20) + round(MAX_LEAD_S * 1e9) + 1, "more than"),
])
def test_a_lying_bridge_is_counted_and_ignored(gate, step, clear_until, why):
    gate.published(0)
    gate.report(True, 0, clear_after(0))
    gate.published(20)
    assert not gate.report(True, step, clear_until)
    assert gate.stats.lies == 1 and why in gate.last_problem
    assert "silent" in gate.wait(20, resend=lambda: None)  # the lie cleared nothing; nothing true came


def test_a_bridge_that_has_sent_nothing_yet_is_waited_for(gate):
    gate.published(0)
    assert gate.report(True, 0, 0)  # forwarding, nothing sent yet: honest, and it clears nothing
    assert gate.engaged and gate.stats.lies == 0
    later(0.02, lambda: gate.report(True, 0, clear_after(0)))
    assert gate.wait(0, resend=lambda: None) == "" and gate.stats.waits == 1


def test_a_lie_is_not_taken_as_a_first_report(gate):
    gate.published(0)
    assert not gate.report(True, 5, clear_after(5))
    assert not gate.engaged


def test_no_vehicle_forwarding_means_nothing_to_wait_for(gate):
    gate.published(0)
    gate.report(True, 0, clear_after(0))
    gate.published(20)
    assert gate.report(False, 0, 0)  # failsafe or emergency stop: no setpoint will come for this state
    assert gate.wait(20, resend=lambda: pytest.fail("nothing to wait for")) == ""
