"""The in-process closed loop (fpr_sim.loop.closed_loop): its compiled loop against the objects composed one call at a
time."""
import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop import report
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.plant.plant import PlantError


@pytest.fixture(scope="module")
def short_mission():
    return Mission.from_yaml(config_path("mission_short.yaml"))


def composed_step(loop, record):
    """One control period composed of the objects' public methods, as the nodes call them: the oracle of the
    compiled loop. Row loop.step_index of `record` is written."""
    loop.state = loop.plant.rechart(loop.state)   # a body due to change chart changes it first, as in the loop
    q, q_dot = loop.plant.to_paper(loop.state)
    measured_q, measured_rate = loop.noise.apply(q, q_dot) if loop.noise else (q, q_dot)
    loop.sensing.measure(loop.step_index, measured_q, measured_rate)   # None between frames: the last one is held
    measured_q, measured_rate = loop.sensing.latest
    setpoint = loop.passive.update(loop.step_index * loop.params.dt, measured_q, measured_rate)
    thrust, torque = loop.attitude.update_stacked(measured_q[9:].reshape(3, 3), measured_rate[9:].reshape(3, 3),
                                                  setpoint.buffer)
    row = loop.step_index
    record.time[row] = row * loop.params.dt
    record.coordinates[row] = q
    record.reference[row] = setpoint.reference[0]
    record.attitude_setpoint[row] = setpoint.eta.ravel()
    record.thrust[row], record.torque[row], record.saturated[row] = thrust, torque, setpoint.saturated
    applied = loop.actuators.apply(loop.step_index, (thrust, torque))
    wind = loop.wind.velocity(loop.step_index) if loop.wind.active else None
    loop.plant.step(loop.state, *applied, drag=loop.drag, out=loop.state, wind=wind)
    loop.step_index += 1


@pytest.mark.faults
def test_closed_loop_stays_bounded_when_thrust_saturates(short_mission):
    """Thrust capped at 25 N a drone (hover needs about 24 N): saturation on every fast motion, no divergence."""
    params = RobotParameters(max_thrust=25.0)
    loop = ClosedLoop(params, short_mission, seed=0)
    saturated_steps = 0
    record = report.RunRecord.allocate(int(short_mission.duration / params.dt))
    demand = np.empty((len(record.time), 3))   # |t_i^d| of each step, after the thrust mapping's saturation
    for k in range(len(record.time)):
        loop.step(record)
        saturated_steps += bool(loop.passive.setpoints.saturated.any())
        demand[k] = np.linalg.norm(loop.passive.setpoints.thrust_world, axis=1)
    assert saturated_steps > 100
    assert np.all(np.isfinite(record.coordinates))
    # The demands are cut to the cap, and the drones deliver them: u1 = z_i . t_i^d (eq. 30) never exceeds the
    # demand, and where the demand is at the cap the drone's axis follows it closely enough to give 99 % of it.
    capped = demand >= params.max_thrust - 1e-9
    assert np.all(demand <= params.max_thrust + 1e-9) and capped.any(axis=1).sum() > 100
    assert np.all(record.thrust <= demand + 1e-9) and np.all(record.thrust[capped] > 0.99 * params.max_thrust)
    assert np.any(record.saturated, axis=1).sum() == saturated_steps   # the record carries the controller's flags
    assert np.abs(record.errors()[:, :9]).max() < 0.2  # degraded tracking, still bounded


@pytest.mark.parametrize("noise", [True, False])
def test_compiled_run_is_bit_identical_to_composed_steps(short_mission, noise):
    """run() takes the compiled loop, composed_step the objects' public methods: the same numbers, bit for bit."""
    params = RobotParameters()
    compiled = ClosedLoop(params, short_mission, seed=3, noise=noise)
    record, _ = compiled.run(2.5)   # crosses a noise block (1024 draws) and 20 progress chunks
    composed = ClosedLoop(params, short_mission, seed=3, noise=noise)
    steps = report.RunRecord.allocate(len(record.time))
    for _ in range(len(record.time)):
        composed_step(composed, steps)
    np.testing.assert_array_equal(compiled.state, composed.state)
    for name in ("time", "coordinates", "reference", "attitude_setpoint", "thrust", "torque", "saturated"):
        np.testing.assert_array_equal(getattr(record, name), getattr(steps, name), err_msg=name)
    np.testing.assert_array_equal(compiled.passive.setpoints.buffer, composed.passive.setpoints.buffer)
    assert compiled.passive.setpoints.singularity_margin == composed.passive.setpoints.singularity_margin


# A world with every part of the true world on (fpr_sim.plant: actuators, sensing, wind).
TRUE_WORLD = {"actuator.time_constant": [0.04, 0.03, 0.05], "actuator.thrust_gain": [0.95, 1.0, 1.05],
              "actuator.torque_gain": [1.1, 0.9, 1.0], "actuator.max_thrust": [40.0, 0.0, 40.0],
              "sensing.latency_s": 0.01, "sensing.rate_hz": 120.0, "sensing.drone_latency_s": 0.002,
              "sensing.drone_rate_hz": 500.0, "sensing.drop_probability": 0.05, "sensing.outlier_probability": 0.01,
              "sensing.outlier_size": 0.02, "wind.velocity": [2.0, 0.0, 0.0],
              "wind.turbulence_intensity": [0.4, 0.4, 0.2]}


# Controllers told a delay and a rotor lag (their beliefs, fpr_control.controllers.delay_compensation).
BELIEVING = RobotParameters(believed_latency=0.01, believed_drone_latency=0.002, believed_rotor_time_constant=0.04)


@pytest.mark.parametrize("drag, params", [(True, RobotParameters()), (False, RobotParameters()), (True, BELIEVING)],
                         ids=["drag", "no drag", "believing"])
def test_true_world_compiled_run_is_bit_identical_to_composed_steps(short_mission, drag, params):
    """The compiled loop and the step-level API a simulator calls (Sensing.measure, Actuators.apply,
    Wind.velocity with Plant.step): the same numbers, bit for bit, across blocks of draws."""
    compiled = ClosedLoop(params, short_mission, seed=5, drag=drag, plant_overrides=TRUE_WORLD)
    record, _ = compiled.run(2.5)
    composed = ClosedLoop(params, short_mission, seed=5, drag=drag, plant_overrides=TRUE_WORLD)
    steps = report.RunRecord.allocate(len(record.time))
    for _ in range(len(record.time)):
        composed_step(composed, steps)
    np.testing.assert_array_equal(compiled.state, composed.state)
    for name in ("coordinates", "attitude_setpoint", "thrust", "torque"):
        np.testing.assert_array_equal(getattr(record, name), getattr(steps, name), err_msg=name)
    assert compiled.sensing.counts() == composed.sensing.counts()
    assert compiled.sensing.counts()["platform and legs"]["dropped"] > 0


# One change per true-world key (with the world it needs to act in).
TRUE_WORLD_CHANGES = [
    ({"actuator.time_constant": [0.03, 0.0, 0.0]}, {}), ({"actuator.thrust_gain": [1.0, 1.02, 1.0]}, {}),
    ({"actuator.torque_gain": [1.0, 1.0, 0.9]}, {}), ({"actuator.max_thrust": [24.0, 60.0, 60.0]}, {}),
    ({"sensing.latency_s": 0.005}, {}), ({"sensing.rate_hz": 200.0}, {}), ({"sensing.drone_latency_s": 0.003}, {}),
    ({"sensing.drone_rate_hz": 250.0}, {}), ({"sensing.drop_probability": 0.1}, {}),
    ({"sensing.outlier_probability": 0.05}, {"sensing.outlier_size": 0.05}),
    ({"sensing.outlier_size": 0.05}, {"sensing.outlier_probability": 0.05}),
    ({"wind.velocity": [0.0, 1.0, 0.0]}, {}),
    ({"wind.turbulence_intensity": [0.3, 0.3, 0.3]}, {"wind.velocity": [2.0, 0.0, 0.0]}),
    ({"wind.turbulence_length": [10.0, 10.0, 2.0]},
     {"wind.velocity": [2.0, 0.0, 0.0], "wind.turbulence_intensity": [0.3, 0.3, 0.3]}),
    ({"drone.mass_scale": [1.0, 1.1, 1.0]}, {}), ({"drone.inertia_scale": [1.0] * 6 + [1.3, 1.0, 1.0]}, {}),
    ({"drone.joint_offset_per_drone": [0.0] * 3 + [0.01, 0.0, 0.0] + [0.0] * 3}, {}),
]


def test_every_true_world_key_is_changed_by_one_case():
    from fpr_control.common.parameters import PLANT_OVERRIDE_KEYS
    true_world = {name for name in PLANT_OVERRIDE_KEYS if name.split(".")[0] in ("actuator", "sensing", "wind")}
    true_world |= {"drone.mass_scale", "drone.inertia_scale", "drone.joint_offset_per_drone"}   # per drone
    assert true_world == {name for change, _ in TRUE_WORLD_CHANGES for name in change}


@pytest.mark.parametrize("change, world", TRUE_WORLD_CHANGES, ids=[next(iter(c)) for c, _ in TRUE_WORLD_CHANGES])
def test_a_true_world_key_changes_the_plant_side_only(short_mission, change, world):
    """The controllers are built from the shared parameters (their beliefs among them) whatever the true world;
    the run's truth changes."""
    params = BELIEVING
    base = ClosedLoop(params, short_mission, seed=1, plant_overrides=world or None)
    changed = ClosedLoop(params, short_mission, seed=1, plant_overrides={**world, **change})
    for loop in (base, changed):
        assert loop.passive.params is params and loop.attitude.params is params
        np.testing.assert_array_equal(loop.passive.kernel_record().parameters, params.record())
        np.testing.assert_array_equal(loop.attitude.kernel_record().parameters, params.record())
        assert loop.passive.kernel_record().delivered.shape == (12, 9)   # 10 ms believed: 10 steps + 2
        assert loop.attitude.kernel_record().delivered.shape == (3, 4, 3)
    assert changed.plant_params.differences(base.plant_params) == list(change)
    base_record, _ = base.run(0.3)
    changed_record, _ = changed.run(0.3)
    assert np.any(base_record.coordinates != changed_record.coordinates)


def _tumbling_loop(short_mission, spin):
    """Drones spun up with the attitude loop switched off, so they tumble through their chart changes."""
    loop = ClosedLoop(RobotParameters(), short_mission, seed=1)
    q, q_dot = loop.coordinates()
    q_dot = q_dot.copy()
    q_dot[9], q_dot[13] = spin, -spin
    loop.state = loop.plant.to_internal(q, q_dot)
    loop.attitude.parameters[0]["smc_lambda"], loop.attitude.parameters[0]["smc_ks"] = 1e-9, 0.0   # no torque
    return loop


def test_compiled_run_takes_chart_changes_like_composed_steps(short_mission):
    compiled, composed = _tumbling_loop(short_mission, 8.0), _tumbling_loop(short_mission, 8.0)
    steps = 400
    record, _ = compiled.run(steps * compiled.params.dt)
    by_step, charts = report.RunRecord.allocate(steps), set()
    for _ in range(steps):
        composed_step(composed, by_step)
        charts.add(tuple(composed.state[36:].tolist()))
    assert len(charts) > 1   # the drones did change chart
    np.testing.assert_array_equal(compiled.state, composed.state)
    np.testing.assert_array_equal(record.coordinates, by_step.coordinates)
    assert compiled.noise._next == composed.noise._next


def test_a_failing_compiled_run_raises_cleanly_and_leaves_what_step_leaves(short_mission):
    runs = []
    for use_run in (True, False):
        loop = ClosedLoop(RobotParameters(), short_mission, seed=2)
        loop.state[24] = 1e155   # a rate the controllers cannot answer with finite thrusts
        with pytest.raises((ValueError, PlantError)):
            if use_run:
                loop.run(0.1)
            else:
                record = report.RunRecord.allocate(100)
                for _ in range(100):
                    composed_step(loop, record)
        runs.append(loop)
    compiled, composed = runs
    assert compiled.step_index == composed.step_index
    assert compiled.noise._next == composed.noise._next
    np.testing.assert_array_equal(compiled.state, composed.state)


def test_record_rows_out_of_range_are_refused(short_mission):
    loop = ClosedLoop(RobotParameters(), short_mission, seed=0)
    loop.run(0.01)
    for row in (None, -1, 10**6):   # None: the step index, 10, in a record of 2 rows
        with pytest.raises(ValueError, match="record rows"):
            loop.step(report.RunRecord.allocate(2), row=row)


def test_step_and_run_are_one_path(short_mission):
    """step() is the compiled loop for one period: stepping gives run()'s numbers, bit for bit."""
    stepped, ran = (ClosedLoop(RobotParameters(), short_mission, seed=4) for _ in range(2))
    record = report.RunRecord.allocate(300)
    for _ in range(300):
        stepped.step(record)
    expected, _ = ran.run(300 * ran.params.dt)
    np.testing.assert_array_equal(stepped.state, ran.state)
    np.testing.assert_array_equal(record.coordinates, expected.coordinates)
    np.testing.assert_array_equal(record.thrust, expected.thrust)
