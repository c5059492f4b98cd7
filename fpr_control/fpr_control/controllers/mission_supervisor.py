"""Mission supervision without ROS: which state a mission is in, its time in state steps, its tracking-error statistics.

States: 'idle' (no mission yet: hold the first measured configuration until a goal comes),
'pending' (a mission starts at the next state), 'running', 'done' (its duration has passed: the
last reference is held), 'holding' (a mission was replaced by holding a measured configuration:
cancelled, aborted, or a new sequence of states). Mission time is counted in state steps,
(step - start step) * dt, never from a wall clock, so a lockstep run is exactly repeatable. The
statistics are those of Table II: mean and largest |q_p - q_p^d| per coordinate while running. A
mission with contact phases also has a `contact_monitor.ContactMonitor`, fed the estimated contact
wrench of every answer while running (`on_contact`).
"""
from __future__ import annotations

import numpy as np

from fpr_control.controllers.contact_monitor import ContactEvent, ContactMonitor

STATES = ("idle", "pending", "running", "done", "holding")


class MissionSupervisor:
    """One mission at a time, fed the step of every state taken and the tracking error answered for it."""

    def __init__(self, dt: float, state: str = "pending") -> None:
        if state not in STATES:
            raise ValueError(f"mission state '{state}': expected one of {', '.join(STATES)}")
        self.dt = float(dt)
        self.state = state
        self.duration = 0.0
        self.start_step: int | None = None
        self.last_step = -1
        self.error_sum, self.error_max, self.error_count = np.zeros(9), np.zeros(9), 0
        self.contact: ContactMonitor | None = None

    @property
    def mission_time(self) -> float:
        return 0.0 if self.start_step is None else (self.last_step - self.start_step) * self.dt

    @property
    def has_state(self) -> bool:
        return self.last_step >= 0

    def begin(self, duration: float, contact: ContactMonitor | None = None) -> None:
        """A new mission of `duration` s, started at the next state; its statistics start from zero. contact: the
        monitor of its contact phases (None: it has none)."""
        self.contact = contact
        self.duration = float(duration)
        self.state = "pending"
        self.error_sum[:], self.error_max[:], self.error_count = 0.0, 0.0, 0

    def hold(self) -> None:
        self.state = "holding"

    def on_state(self, step: int) -> None:
        """A state of `step` is taken (before the controller answers it)."""
        self.last_step = int(step)
        if self.state == "pending":
            self.start_step, self.state = self.last_step, "running"

    def on_answer(self, tracking_error: np.ndarray) -> bool:
        """The controller answered the last state with this tracking error; True when the mission just ended."""
        if self.state != "running":
            return False
        error = np.abs(tracking_error)
        self.error_sum += error
        np.maximum(self.error_max, error, out=self.error_max)
        self.error_count += 1
        if self.mission_time >= self.duration:
            self.state = "done"
            return True
        return False

    def on_contact(self, wrench: np.ndarray) -> list[ContactEvent]:
        """The estimated contact wrench (6,) of the last answer; the contact events it made reportable."""
        if self.contact is None or self.state != "running":
            return []
        return self.contact.update(self.mission_time, wrench)

    @property
    def mean_abs_error(self) -> np.ndarray:
        return self.error_sum / max(self.error_count, 1)
