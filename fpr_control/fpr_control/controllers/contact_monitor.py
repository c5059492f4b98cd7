"""What a run reports of its contacts, from the sensorless wrench estimate and the mission's phases: no ROS.

Three events, each an interval of mission time with its worst value, judged on the contact
wrench the controller estimates (`contact_wrench_estimate`: it is what a robot knows), against its
own thresholds (`interaction.contact_threshold`, `interaction.max_force`):

- `contact_lost`: in a force phase whose setpoint is at least twice the threshold, the push felt
  along the phase's direction falls below the threshold;
- `unexpected_contact`: out of every contact phase, a felt force above the threshold;
- `excessive_force`: anywhere, a felt force above max_force.

An event is reported once it has lasted PERSIST_S (the estimate's noise crosses a threshold for
single steps); it ends at the first step without it. The same monitor serves the in-process run
(`contact_events` over a record's estimates) and a node fed one estimate per step (`update`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import blend

EVENTS = ("contact_lost", "unexpected_contact", "excessive_force")
PERSIST_S = 0.05


@dataclass
class ContactEvent:
    kind: str
    start: float     # s of mission time, when the condition began
    end: float       # s, the last step it held
    worst: float     # N: the lowest push felt (contact_lost), else the largest force felt

    def as_dict(self) -> dict:
        return {"kind": self.kind, "start": self.start, "end": self.end, "worst": self.worst}


class ContactMonitor:
    """Fed (mission time, estimated contact wrench) per step; `events` holds what lasted PERSIST_S."""

    def __init__(self, params: RobotParameters, ends: np.ndarray, phases: np.ndarray) -> None:
        self.threshold, self.max_force = params.contact_threshold, params.max_force
        self.ends, self.phases = np.asarray(ends, dtype=float), np.asarray(phases, dtype=float)
        self.events: list[ContactEvent] = []
        self._open: dict[str, ContactEvent] = {}

    def setpoint(self, t: float) -> tuple[np.ndarray, float, bool]:
        """(the phase's row, its force setpoint at t, whether t is in a contact phase)."""
        count = len(self.phases)
        index = int(np.clip(np.searchsorted(self.ends, t, side="right") - 1, 0, count - 1))
        row = self.phases[index]
        span = self.ends[index + 1] - self.ends[index] if len(self.ends) > index + 1 else 1.0
        shape = float(blend(np.array([(t - self.ends[index]) / span]), 0)[0, 0])
        return row, row[1] + (row[2] - row[1]) * shape, bool(row[0] > 0.0 or row[6] > 0.0)

    def update(self, t: float, wrench: np.ndarray) -> list[ContactEvent]:
        """One step; returns the events that became reportable at it."""
        row, force, in_phase = self.setpoint(t)
        felt = float(np.linalg.norm(wrench[:3]))
        push = -float(row[3:6] @ wrench[:3])
        now = {"contact_lost": (row[0] > 0.0 and force >= 2.0 * self.threshold and push < self.threshold, push),
               "unexpected_contact": (not in_phase and felt > self.threshold, felt),
               "excessive_force": (felt > self.max_force, felt)}
        reported = []
        for kind, (happening, value) in now.items():
            event = self._open.get(kind)
            if not happening:
                self._open.pop(kind, None)
                continue
            if event is None:
                event = self._open[kind] = ContactEvent(kind, t, t, value)
            event.end = t
            event.worst = min(event.worst, value) if kind == "contact_lost" else max(event.worst, value)
            if event not in self.events and event.end - event.start >= PERSIST_S - 1e-12:
                self.events.append(event)
                reported.append(event)
        return reported

    def active(self) -> list[ContactEvent]:
        """The reported events that still hold at the last step."""
        return [event for event in self._open.values() if event in self.events]

    def summary(self) -> dict:
        """{kind: [event dicts]} for every kind (empty lists: none happened)."""
        return {kind: [event.as_dict() for event in self.events if event.kind == kind] for kind in EVENTS}


def contact_events(params: RobotParameters, ends: np.ndarray, phases: np.ndarray, times: np.ndarray,
                   wrenches: np.ndarray) -> dict:
    """The monitor run over a whole record (times (N,), estimated wrenches (N, 6)): its `summary`."""
    monitor = ContactMonitor(params, ends, phases)
    for t, wrench in zip(times.tolist(), np.asarray(wrenches)):
        monitor.update(t, wrench)
    return monitor.summary()
