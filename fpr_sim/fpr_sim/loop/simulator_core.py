"""ROS-free core of the simulator node: the plant's steps, the commands they integrate, and when what goes out.

The ROS node (`fpr_sim.nodes.simulator_node`) is a thin shell around one `SimulatorCore`: it
declares the parameters, turns messages into numbers and numbers into messages, and calls

    core = SimulatorCore(params, mission, seed=0, lockstep=True, max_steps=0, plant_log_steps=0,
                         send_plant_log=publish_rows, timing=LockstepTiming(...), schedule=OutputSchedule(...))
    core.offer_command(i, step, thrust, torque, eta_desired)  # True: the step's commands are in, advance
    core.advance()                        # StepOutcome: TAKEN, HELD (the plant did not move) or REFUSED
    core.measure()                        # this step's measured (q, q_dot), one noise draw per step
    core.schedule.due(core.step, core.telemetry_forced())   # which outputs this state carries
    core.reset(q, q_dot)                  # ValueError if implausible
    core.timer.resend_due(now), core.timer.lateness(...)   # lockstep: re-send, report
    core.diagnostic_values()              # the simulator's values on /diagnostics
    core.contact, core.contact_step       # with a scene the tool can touch: the last step's contact wrench

What the node's docstring promises (lockstep waits for three answers, free-running holds each
drone's newest command, a max_steps run holds at its last step, a step beyond the limits of
`fpr_control.interface.state_limits` ends the run, a reset opens a new sequence RESET_STEP_GAP
steps ahead, the scene is the plant's alone) is decided here; times are passed in (monotonic
seconds), so all of it runs in a test without ROS and without waiting.
"""
from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fpr_control.common.parameters import RobotParameters
from fpr_control.interface.lockstep import RESET_STEP_GAP, HeldCommands, StepAnswers
from fpr_control.interface.state_limits import state_violation
from fpr_control.interface.step_log import PLANT_LOG_COLUMNS, PLANT_LOG_OPTIONAL, StepBlock
from fpr_control.maths.kinematics import leg_tip_positions
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.trajectory import Mission

from fpr_sim.loop.closed_loop import initial_coordinates
from fpr_sim.loop.step_timing import FreeRunningClock
from fpr_sim.plant.actuators import Actuators
from fpr_sim.plant.noise import MeasurementNoise
from fpr_sim.plant.plant import Plant, PlantError
from fpr_sim.plant.scene import Scene
from fpr_sim.plant.sensing import Sensing
from fpr_sim.plant.wind import Wind

HELD_CLOCK_PERIOD_S = 0.1  # /clock re-sent at this period while the plant holds at max_steps
FIRST_COMMAND_RESEND_S = 0.01  # free-running: the first state is re-sent at this period until every drone answers
SETTLE_S = 0.3  # the controllers must be seen connected this long before the start: their own links match too


class StepOutcome(enum.Enum):
    TAKEN = "taken"  # the plant moved to the next step
    HELD = "held"  # the plant did not move (PX4 not armed): the same step is published and answered again
    REFUSED = "refused"  # the plant cannot go on: the run ended (`SimulatorCore.failure`)


@dataclass(frozen=True)
class OutputSchedule:
    """Every how many steps each output beside the measured state goes out (the state goes out every step)."""

    truth_every: int = 10
    telemetry_every: int = 10  # /clock and the drones' states
    pose_every: int = 10  # poses and TF
    path_every: int = 200
    marker_every: int = 50

    def due(self, step: int, forced: bool) -> tuple[bool, bool, bool, bool, bool]:
        """(truth, telemetry, poses, path, markers) of `step`; `forced`: truth and telemetry whatever the step."""
        return (forced or step % self.truth_every == 0, forced or step % self.telemetry_every == 0,
                step % self.pose_every == 0, step % self.path_every == 0, step % self.marker_every == 0)


@dataclass(frozen=True)
class LockstepTiming:
    """Lockstep: how long a step's commands may be missing before its state is re-sent, and reported."""

    resend_after_s: float = 0.1
    command_timeout_s: float = 1.0
    startup_grace_s: float = 5.0  # the first step's timeout, if longer: the controllers' links may still match


class ResendTimer:
    """When the state of the current step went out, and whether to send it again or report it late."""

    def __init__(self, timing: LockstepTiming, now: float) -> None:
        self.timing = timing
        self.waiting_since = now  # when the state of the current step first went out
        self.sent_at = now  # when it last went out
        self.resends = 0
        self.reported_step: int | None = None  # the step whose lateness was last reported

    def sent(self, now: float) -> None:
        """The state of a step went out for the first time."""
        self.waiting_since = self.sent_at = now

    def resend_due(self, now: float) -> bool:
        """Lockstep: the commands have been missing for resend_after_s since the state last went out."""
        return now - self.sent_at >= self.timing.resend_after_s

    def first_command_resend_due(self, now: float) -> bool:
        """Free-running: a drone has not answered yet and the first state went out FIRST_COMMAND_RESEND_S ago."""
        return now - self.sent_at >= FIRST_COMMAND_RESEND_S

    def held_clock_due(self, now: float) -> bool:
        """While held: /clock goes out again now (every HELD_CLOCK_PERIOD_S); counts it as sent."""
        if now - self.sent_at < HELD_CLOCK_PERIOD_S:
            return False
        self.sent_at = now
        return True

    def lateness(self, now: float, step: int, first_step: bool, missing: list[int]) -> str:
        """Why `step` is late, once per step past its timeout (the first step's is the startup grace, if longer);
        '' if it is not, or was already reported."""
        late = now - self.waiting_since
        timing = self.timing
        timeout = max(timing.command_timeout_s, timing.startup_grace_s) if first_step else timing.command_timeout_s
        if late <= timeout or self.reported_step == step:
            return ""
        self.reported_step = step
        return (f"step {step}: no command from drone(s) {missing} for {late:.2f} s; its state is re-sent every "
                f"{timing.resend_after_s:g} s")


class StartGate:
    """The start waits for the controllers: seen connected without a break for SETTLE_S."""

    def __init__(self) -> None:
        self.started = False
        self.connected_since: float | None = None

    def update(self, connected: bool, now: float) -> bool:
        """Whether started, given whether the controllers are connected now; True once they stayed so."""
        if not connected:
            self.connected_since = None
        elif self.connected_since is None:
            self.connected_since = now
        elif now - self.connected_since > SETTLE_S:
            self.started = True
        return self.started


class SimulatorCore:
    """The plant, its step counter and the commands of each step; integrates only on a complete set of commands."""

    def __init__(self, params: RobotParameters, mission: Mission, *, seed: int = 0, lockstep: bool = True,
                 max_steps: int = 0, plant_log_steps: int = 0,
                 send_plant_log: Callable[[int, int, dict], None] | None = None,
                 timing: LockstepTiming = LockstepTiming(), schedule: OutputSchedule = OutputSchedule(),
                 integrate: Callable[[], bool] | None = None, now: float = 0.0, scene: Scene | None = None) -> None:
        self.params = params
        self.lockstep = lockstep
        self.max_steps = max_steps
        self.schedule = schedule
        self.plant = Plant(params, scene)  # the true world's scene, moved by the plant's scene.offset
        # With a scene the tool can touch: the contact wrench of the last step taken (world axes, torque about the
        # tool frame's origin; the RunRecord row of contact_step) and the paper coordinates of contact_step.
        self.contact = np.zeros(6)
        self.contact_step = -1
        self.contact_coordinates = np.zeros(18)
        self.model = ReducedModel(params)  # for the drone velocities a sensor reports, v = J q_p_dot
        self._jacobian = np.empty((9, 9))
        self.noise = MeasurementNoise(params, seed)
        # the true world between plant and controllers (off by default), as the in-process loop has it; indexed by
        # steps_taken, which a reset does not move: rotors, air and sensors go on through a reset
        self.sensing = Sensing(params, seed)
        self.actuators = Actuators(params)
        self.wind = Wind(params, seed)
        self._sensed_at = -1  # steps_taken of the last frame handed to the sensing (a step is published again)
        self.initial = initial_coordinates(params, mission)
        self.state = self.plant.to_internal(*self.initial)
        self.next_state = self.state.copy()  # scratch until the step is taken
        # plant.to_paper(self.state), once per step (paper_state; advance's limit check)
        self._paper: tuple[np.ndarray, np.ndarray] | None = None
        self.step = 0
        self.steps_taken = 0
        self.thrust = np.zeros(3)
        self.torque = np.zeros((3, 3))
        self.eta_desired = np.zeros((3, 3))  # what each command answered, for the plant log only
        self.answers = StepAnswers(3)  # lockstep: commands answering self.step
        self.held_commands = HeldCommands(3)  # free-running: each drone's newest command
        if plant_log_steps and send_plant_log is None:
            raise ValueError("a plant log needs send_plant_log, the receiver of its rows")
        columns = {name: width for name, width in PLANT_LOG_COLUMNS.items()
                   if self.plant.can_touch or name not in PLANT_LOG_OPTIONAL}  # no contact: no contact column
        self.plant_log = StepBlock(plant_log_steps, columns) if plant_log_steps else None
        self._send_plant_log = send_plant_log
        self.sequence_start = False  # the next state opens a sequence (start, reset): its telemetry goes out
        self.failure = ""  # why the run ended (the plant refused to step); nothing steps any more
        self.integrate = integrate or self.integrate_commands
        self.timer = ResendTimer(timing, now)
        self.start_gate = StartGate()
        self.free_running = FreeRunningClock(params.dt)

    @property
    def held(self) -> bool:
        """True once `max_steps` steps are taken: the plant stays at that step."""
        return bool(self.max_steps) and self.steps_taken >= self.max_steps

    # ------------------------------------------------------------------ commands and steps
    def offer_command(self, index: int, step: int, thrust: float, torque, eta_desired) -> bool:
        """Take drone `index`'s (1..3) command answering `step`; True when it completes, in lockstep, the commands of
        a step the plant may take (advance). ValueError for a command refused (a thrust out of range, a step not
        yet published); an answer to an older state (re-sent, reordered, late) is ignored."""
        if not 0.0 <= thrust <= 2.0 * self.params.max_thrust:  # NaN fails it too
            raise ValueError(f"thrust {thrust} outside [0, {2.0 * self.params.max_thrust}] N")
        if self.failure:
            return False
        if step > self.step:
            self.answers.ahead += 1
            raise ValueError(f"step {step} answers a state not yet published (now step {self.step})")
        if not (self.answers.offer(index - 1, step) if self.lockstep else self.held_commands.offer(index - 1, step)):
            return False  # already used or superseded
        self.thrust[index - 1] = thrust
        self.torque[index - 1] = torque
        if self.plant_log is not None:
            self.eta_desired[index - 1] = eta_desired
        return self.lockstep and self.answers.complete and not self.held

    def integrate_commands(self) -> bool:
        """Integrate self.state one step into self.next_state on the commands' thrust and torques (the default
        `integrate`); False would hold the plant. Raises PlantError or ValueError (state kept)."""
        thrust, torque = self.thrust, self.torque
        if self.actuators.active:
            thrust, torque = self.actuators.apply(self.steps_taken, (thrust, torque))
        wind = self.wind.velocity(self.steps_taken) if self.wind.active else None
        self.plant.step(self.state, thrust, torque, out=self.next_state, wind=wind)
        return True

    def advance(self) -> StepOutcome:
        """Integrate and take the step unless the next state would leave the limits (the run then ends); the next
        commands must answer the step reached."""
        try:
            moved = self.integrate()
            if moved:
                paper = self.plant.to_paper(self.next_state)
                violation = state_violation(*paper)
                if violation:
                    raise PlantError(f"the next state would leave the limits ({violation})")
        except (PlantError, ValueError) as error:
            self.end_run(f"plant step {self.step} refused: {error}")
            return StepOutcome.REFUSED
        if moved:
            self._take_step(paper)
        self.answers.begin(self.step)
        return StepOutcome.TAKEN if moved else StepOutcome.HELD

    def _take_step(self, paper: tuple[np.ndarray, np.ndarray]) -> None:
        if self.plant.can_touch:
            self.contact = self.plant.contact_wrench()
            self.contact_step, self.contact_coordinates = self.step, self.paper_state()[0]
        log = self.plant_log
        if log is not None:
            self._log_step(log)
        self.state, self.next_state = self.next_state, self.state
        self._paper = paper
        self.step += 1
        self.steps_taken += 1
        if log is not None and (log.full or self.held):
            self.flush_plant_log()

    def end_run(self, reason: str) -> None:
        """The plant cannot go on (a leg at its stop, a limit crossed): the run ends as a failure, `failure` says
        where and why (the first reason only)."""
        if not self.failure:
            self.failure = f"the run ends at step {self.step} ({self.step * self.params.dt:.3f} s): {reason}"

    def reset(self, q: np.ndarray, q_dot: np.ndarray) -> None:
        """Move the plant to (q, q_dot), opening a new sequence RESET_STEP_GAP steps ahead, so that no answer
        computed before the reset can match it; ValueError (nothing changed) for a state beyond the limits. The
        caller refuses a reset once the run ended."""
        violation = state_violation(q, q_dot)
        if violation:
            raise ValueError(f"implausible state: {violation}")
        state = self.plant.to_internal(q, q_dot)
        self.flush_plant_log()  # the rows before the reset
        self.state[:] = state
        self._paper = None
        self.sequence_start = True
        self.step += RESET_STEP_GAP
        self.answers.begin(self.step)
        self.held_commands.restart(self.step)

    def telemetry_forced(self) -> bool:
        """Whether this state's telemetry goes out whatever the step (the first of a sequence, the held last one);
        the sequence's opening is then used up."""
        forced = self.sequence_start or self.held
        self.sequence_start = False
        return forced

    # ------------------------------------------------------------------ what a sensor sees
    def paper_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q_dot) of self.state in the paper's coordinates, worked out once per step."""
        paper = self._paper
        if paper is None:
            paper = self._paper = self.plant.to_paper(self.state)
        return paper

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """This step's measured (q, q_dot): the truth with its noise (one draw per call), through the sensing's
        rates, latencies and faults when they are on (once per step: a state published again is the same frame)."""
        q, q_dot = self.paper_state()
        noisy = self.noise.apply(q, q_dot)
        if not self.sensing.active:
            return noisy
        if self._sensed_at != self.steps_taken:
            self.sensing.measure(self.steps_taken, *noisy)
            self._sensed_at = self.steps_taken
        latest = self.sensing.latest
        assert latest is not None  # measured at this step just above, or earlier at this step
        return latest[0].copy(), latest[1].copy()

    def drone_motion(self, measured_q: np.ndarray, measured_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The drones' positions (leg tips) and velocities (3 x 3 each) from the measured coordinates."""
        positions = leg_tip_positions(measured_q[:9], self.params)
        velocities = (self.model.jacobian(measured_q[:9], out=self._jacobian) @ measured_rate[:9]).reshape(3, 3)
        return positions, velocities

    # ------------------------------------------------------------------ plant log and diagnostics
    def _log_step(self, log: StepBlock) -> None:
        """The plant log's row of this step: its truth and the commands integrated from it."""
        q, q_dot = self.paper_state()
        if not log.continues(self.step):  # a reset between: its rows go out first
            self.flush_plant_log()
        contact = (self.contact,) if self.plant.can_touch else ()
        log.add(self.step, q, q_dot, self.thrust, self.torque.ravel(), self.eta_desired.ravel(), *contact)

    def flush_plant_log(self) -> None:
        """Hand the rows the plant log holds to `send_plant_log(first step, count, columns)` (nothing if it holds
        none, or there is no plant log)."""
        log, send = self.plant_log, self._send_plant_log
        if log is None or send is None:
            return
        first, count, columns = log.take()
        if count:
            send(first, count, columns)

    def diagnostic_values(self) -> tuple[tuple[str, object], ...]:
        """The simulator's values on /diagnostics: where it is, what it waits for, and, free-running, its pace."""
        values: tuple[tuple[str, object], ...] = (
            ("step", self.step),
            ("sim_time_s", f"{self.step * self.params.dt:.3f}"),
            ("mode", "lockstep" if self.lockstep else "free-running"),
            ("waiting_for", self.answers.missing),
            ("commands_ahead_of_step", self.answers.ahead),
            ("states_re_sent", self.timer.resends),
        )
        if self.sensing.active:
            values = (*values, *((f"sensing_{name}", counts) for name, counts in self.sensing.counts().items()))
        if self.lockstep:
            return values
        return (*values, ("achieved_rate_hz", f"{self.free_running.rate_hz():.1f}"),
                ("missed_deadlines", self.free_running.missed),
                ("steps_on_a_held_command", list(self.held_commands.held)),
                ("command_age_steps", list(self.held_commands.age)))
