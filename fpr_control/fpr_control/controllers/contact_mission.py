"""Contact phases of a mission: which segments push with what force along which direction, and whether they can.

A mission file's segment may carry a `contact:` mapping beside its `to:` and `duration:`
(fpr_control/config/mission_wall_push.yaml):

    - {to: {y: 0.2}, duration: 4.0, contact: {force: 5.0, direction: [1.0, 0.0, 0.0], stiffness: 0.0}}

- `force` (N, >= 0): the force the tool pushes with along `direction`, a unit vector of the world (the
  controller's belief: the normal of the wall it believes in, the axis of the hole). Along it the
  tool is force-controlled (`interaction_control`); the force ramps from the previous segment's
  (0 after a free segment) along the segment's 9th-degree blend, as the motion does, so a phase of
  force 0 after one of 5 N ramps the push down before the tool is let go.
- `stiffness` (N/m, >= 0): the admittance of the other translational axes; 0 keeps them position-controlled.
  A phase with force 0 and a stiffness is compliant only.

The phases are checked against the drones before the mission flies (`check_contact_schedule`): at
each sample of a phase, the thrusts of eq. (26) that follow the reference and push with the force
(J^T t = M q_p_ddot + c + J_t^T (F n, 0)) must stay within drone.max_thrust and keep an upward part of
at least drone.min_thrust_z; otherwise the error names the segment, the drone and the thrust.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.thrust_allocation import solve_thrusts
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.tool_jacobian import tool_jacobian
from fpr_control.maths.trajectory import Mission, MissionError

PHASE_KEYS = ("force", "direction", "stiffness")
# A segment's row of `ContactSchedule.table()`: force-controlled (1/0), force at its start, at its end, direction
# (3), stiffness.
PHASE_WIDTH = 7
MAX_PHASE_FORCE_N = 1e3
CHECK_SAMPLES = 11   # per phase: its ends and nine points between


@dataclass(frozen=True)
class ContactPhase:
    """One segment's contact: push `force` (N) along the unit `direction` (world), `stiffness` (N/m) elsewhere."""

    force: float
    direction: np.ndarray
    stiffness: float

    @property
    def force_controlled(self) -> bool:
        """A phase with a direction is force-controlled along it, also at force 0 (the end of a ramp down)."""
        return bool(self.direction.any())


@dataclass(frozen=True)
class ContactSchedule:
    """A mission's phases, one entry per segment (None: a free segment, flown by the paper's controller)."""

    phases: tuple[ContactPhase | None, ...]

    @property
    def has_contact(self) -> bool:
        return any(phase is not None for phase in self.phases)

    def table(self) -> np.ndarray:
        """(N, PHASE_WIDTH) rows as `interaction_control` reads them (one zero row for a mission without segments)."""
        rows = np.zeros((max(len(self.phases), 1), PHASE_WIDTH))
        previous: ContactPhase | None = None
        for index, phase in enumerate(self.phases):
            if phase is not None:
                start = previous.force if previous is not None and previous.force_controlled and \
                    bool(np.allclose(previous.direction, phase.direction)) else 0.0
                rows[index] = [float(phase.force_controlled), start, phase.force, *phase.direction, phase.stiffness]
            previous = phase
        return rows

    @classmethod
    def free(cls, mission: Mission) -> "ContactSchedule":
        return cls((None,) * len(mission.durations))

    @classmethod
    def from_segments(cls, segments: Sequence[Any]) -> "ContactSchedule":
        """The `contact:` entries of a mission document's segments (MissionError naming a malformed one)."""
        return cls(tuple(_phase(segment.get("contact"), number) if isinstance(segment, Mapping) else None
                         for number, segment in enumerate(segments, start=1)))


def _phase(entry: Any, number: int) -> ContactPhase | None:
    if entry is None:
        return None
    where = f"segment {number}, contact"
    if not isinstance(entry, Mapping) or set(entry) - set(PHASE_KEYS):
        raise MissionError(f"{where}: expected a mapping of {', '.join(PHASE_KEYS)}, got {entry!r}")
    try:
        force, stiffness = float(entry.get("force", 0.0)), float(entry.get("stiffness", 0.0))
        direction = np.asarray(entry.get("direction", [0.0, 0.0, 0.0]), dtype=float)
    except (TypeError, ValueError) as error:
        raise MissionError(f"{where}: {error}") from error
    if not (np.isfinite(force) and 0.0 <= force <= MAX_PHASE_FORCE_N and np.isfinite(stiffness) and stiffness >= 0):
        raise MissionError(f"{where}: force {force} N must be in [0, {MAX_PHASE_FORCE_N:g}] and stiffness "
                           f"{stiffness} N/m at least 0")
    norm = float(np.linalg.norm(direction)) if direction.shape == (3,) and np.all(np.isfinite(direction)) else 0.0
    if force > 0.0 and norm < 1e-6:
        raise MissionError(f"{where}: a force phase needs a 'direction' of 3 numbers (the world direction the tool "
                           f"pushes along), got {entry.get('direction')!r}")
    return ContactPhase(force, direction / norm if norm > 0.0 else np.zeros(3), stiffness)


def load_contact_mission(path: str | Path) -> tuple[Mission, ContactSchedule]:
    """A mission file and its contact phases (a file without any gives a free schedule)."""
    mission = Mission.from_yaml(path)
    document = yaml.safe_load(Path(path).read_text())["mission"]
    return mission, ContactSchedule.from_segments(document.get("segments") or [])


def check_contact_schedule(mission: Mission, schedule: ContactSchedule, params: RobotParameters,
                           model: ReducedModel | None = None) -> None:
    """MissionError unless every force phase can be pushed within the drones' thrust limits (module docstring)."""
    if params.drone_count != 3:   # the check's thrusts are the three-drone solution, as the force control's
        raise MissionError(f"geometry.drone_count = {params.drone_count}: contact phases run 3 drones only for now "
                           "(docs/n_drones.md)")
    if len(schedule.phases) != len(mission.durations):
        raise MissionError(f"the contact schedule has {len(schedule.phases)} segments, the mission "
                           f"{len(mission.durations)}")
    model = model or ReducedModel(params)
    jacobian = np.empty((9, 9))
    ends = np.concatenate([[0.0], np.cumsum(mission.durations)])
    for index, phase in enumerate(schedule.phases):
        if phase is None or not phase.force_controlled:
            continue
        push = np.concatenate([phase.force * phase.direction, np.zeros(3)])
        for t in np.linspace(ends[index], ends[index + 1], CHECK_SAMPLES):
            q, q_dot, q_ddot = mission.evaluate(float(t), order=2)
            pushing = tool_jacobian(q, params.tool_tip_position).T @ push
            generalized = model.generalized_forces(q, q_dot, q_ddot) + pushing
            model.jacobian(q, out=jacobian)
            thrusts = solve_thrusts(jacobian, generalized).reshape(3, 3)
            _check_thrusts(thrusts, params, f"segment {index + 1} at t = {t:.3f} s: pushing {phase.force:g} N along "
                           f"{np.round(phase.direction, 3).tolist()}")


def _check_thrusts(thrusts: np.ndarray, params: RobotParameters, where: str) -> None:
    for drone, thrust in enumerate(thrusts, start=1):
        size = float(np.linalg.norm(thrust))
        if not np.isfinite(size) or size > params.max_thrust:
            raise MissionError(f"{where} needs a thrust of {size:.1f} N from drone {drone}, more than "
                               f"drone.max_thrust = {params.max_thrust:g} N")
        if thrust[2] < params.min_thrust_z:
            raise MissionError(f"{where} needs drone {drone} to pull with an upward thrust of {thrust[2]:.2f} N, "
                               f"below drone.min_thrust_z = {params.min_thrust_z:g} N")
