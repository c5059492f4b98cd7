"""Lockstep bookkeeping without ROS: which messages are in sequence, when a source restarted, which answers are in.

Every control message carries the step k of the state it belongs to. A reader trusts a step only
in sequence: the step it answered last (a re-send: answer the same again) or at most
MAX_STEP_JUMP ahead of it. Anything else (below the last step, or far ahead: a forged or a
confused peer) is dropped and counted, and starts a candidate sequence; once
RESYNC_CONFIRMATIONS messages of one candidate sequence came with no message in sequence between
them (a restarted simulator begins at 0 again, a reset moves its counter RESET_STEP_GAP ahead),
the reader follows it and reports a resynchronisation, on which it forgets what it holds
(filters, observers). The simulator announces a new sequence, at start and after a reset, by
sending its first state twice, and the passive controller the setpoints answering it, so readers
follow it at once; one lying message
cannot move a reader, since the next message in sequence cancels its candidate.
"""
from __future__ import annotations

import enum

import numpy as np

MAX_STEP_JUMP = 1000
RESYNC_CONFIRMATIONS = 2
RESET_STEP_GAP = 2 * MAX_STEP_JUMP


class Verdict(enum.Enum):
    NEW = "new"  # the next step: answer it
    REPEAT = "repeat"  # the step of the last answer, re-sent: send the same answer again
    OLD = "old"  # below the last step: dropped
    JUMP = "jump"  # more than MAX_STEP_JUMP ahead: dropped
    RESYNC = "resync"  # a new sequence confirmed: forget what is held, answer it


class StepSequence:
    """The steps of one stream of messages (e.g. the robot states a controller reads)."""

    def __init__(self, max_jump: int = MAX_STEP_JUMP, confirmations: int = RESYNC_CONFIRMATIONS) -> None:
        self.max_jump = max_jump
        self.confirmations = confirmations
        self.last: int | None = None
        self.dropped = 0
        self.resyncs = 0
        self._candidate: tuple[int, int] | None = None  # (last step, messages) of a sequence not yet followed

    def classify(self, step: int) -> Verdict:
        step = int(step)
        if self.last is None:
            self.last, self._candidate = step, None
            return Verdict.NEW
        if step == self.last:
            self._candidate = None
            return Verdict.REPEAT
        if self.last < step <= self.last + self.max_jump:
            self.last, self._candidate = step, None
            return Verdict.NEW
        candidate_last, count = self._candidate or (None, 0)
        continues = candidate_last is not None and candidate_last <= step <= candidate_last + self.max_jump
        count = count + 1 if continues else 1
        if count >= self.confirmations:
            self.last, self._candidate = step, None
            self.resyncs += 1
            return Verdict.RESYNC
        self._candidate = (step, count)
        self.dropped += 1
        return Verdict.OLD if step < self.last else Verdict.JUMP

    def forget(self) -> None:
        """The next message starts a sequence (NEW)."""
        self.last, self._candidate = None, None

    def explain(self, verdict: Verdict, step: int) -> str:
        """Why a message was dropped or followed, for the log and /diagnostics."""
        if verdict is Verdict.OLD:
            return f"step {step} is below the last step {self.last}"
        if verdict is Verdict.JUMP:
            return f"step {step} is more than {self.max_jump} steps ahead of the last step {self.last}"
        return f"step {step}: {verdict.value}"


class StepAnswers:
    """The simulator's side: which of `count` answers (one per drone) to the current step are in."""

    def __init__(self, count: int) -> None:
        self.step = 0
        self.received = np.zeros(count, dtype=bool)
        self.ahead = 0  # answers to a step not yet published: a forged or confused peer

    def begin(self, step: int) -> None:
        self.step = int(step)
        self.received[:] = False

    def offer(self, index: int, step: int) -> bool:
        """Record the answer of `index` (0-based) if it answers the current step; whether it does."""
        if int(step) != self.step:
            self.ahead += int(step) > self.step
            return False
        self.received[index] = True
        return True

    @property
    def complete(self) -> bool:
        return bool(self.received.all())

    @property
    def missing(self) -> list[int]:
        """1-based indices whose answer to the current step is not in."""
        return [int(i) + 1 for i in np.flatnonzero(~self.received)]


class HeldCommands:
    """The free-running simulator's side: the newest command of each of `count` drones, held until the next.

    A real actuator keeps its last input until a new one comes, so the plant integrates each
    drone's newest command, however late it came: a command answering an older state than the one
    already taken (a reordered or re-sent message) is never applied again. `step_integrated()`
    counts, per drone, the steps integrated on a command taken for an earlier step (`held`) and
    the age of the command in force (`age`: the steps between the state it answers and this one).
    """

    def __init__(self, count: int) -> None:
        # Plain lists of `count` drones: these run at every free-running step, where numpy's per-call cost dominates.
        self.answered = [-1] * count  # the step each drone's command in force answers
        self.renewed = [False] * count  # a new command came since the last integration
        self.held = [0] * count
        self.age = [0] * count

    def offer(self, index: int, step: int) -> bool:
        """Whether the command of `index` (0-based) answering `step` is newer than the one in force (take it)."""
        if int(step) <= self.answered[index]:
            return False
        self.answered[index] = int(step)
        self.renewed[index] = True
        return True

    @property
    def complete(self) -> bool:
        """Every drone has a command in force."""
        return min(self.answered) >= 0

    def step_integrated(self, step: int) -> None:
        """The plant integrated from `step` on the commands in force."""
        for drone, answered in enumerate(self.answered):
            if answered >= 0:
                self.held[drone] += not self.renewed[drone]
                self.age[drone] = step - answered
            self.renewed[drone] = False

    def restart(self, step: int) -> None:
        """A new sequence from `step` on (a reset): no command answering a state before it is taken."""
        self.answered = [int(step) - 1] * len(self.answered)
        self.renewed = [False] * len(self.answered)
