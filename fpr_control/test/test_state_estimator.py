"""The state estimator against the simulator's plant: what the plant says the bodies do (fpr_sim.plant.plant.Plant
ground truth, an independent Pinocchio model) goes in, the plant's own coordinates must come out.

- exact inputs (poses, velocities, body rates) give q and q_dot to ~1e-9, also with a drone joint offset
  that the estimator believes (control.joint_offset_model; the world's drone.joint_offset it never reads);
- poses alone, differentiated over a small step, give the rates to the finite-difference error;
- a yaw crossing +-pi stays continuous;
- drone positions off the rigid geometry (leg too long, out of the leg's plane) and tip velocities a leg
  cannot produce are detected and reported; malformed input is refused;
- the node (marker `ros`) turns PoseStamped + DroneState into RobotState on a topic of its own and stops
  publishing, with a diagnostic, when the measurements are inconsistent.
"""
from __future__ import annotations

import math
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import angular_velocity_matrix, bryant_rotation
from fpr_control.controllers.state_estimator import (DroneMeasurement, EstimatorInputError, PlatformMeasurement,
                                         PoseDifferentiator, StateEstimator, rotation_from_quaternion, rotation_log)
from fpr_sim.plant.plant import Plant

ANGLES = [3, 4, 5] + list(range(6, 18))  # coordinates that are angles (legs too; their branch is unique)
OFFSET = (0.03, -0.02, 0.05)


def random_configuration(rng):
    q = np.empty(18)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    q[3:5] = rng.uniform(-0.4, 0.4, 2)
    q[5] = rng.uniform(-math.pi, math.pi)
    q[6:9] = rng.uniform(-1.45, -0.1, 3)
    for i in range(3):
        q[9 + 3 * i:11 + 3 * i] = rng.uniform(-0.5, 0.5, 2)
        q[11 + 3 * i] = rng.uniform(-math.pi, math.pi)
    return q


def random_rates(rng):
    return np.concatenate([rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.5, rng.normal(size=3),
                           rng.normal(size=9)])


def wrapped(difference):
    difference = np.array(difference, dtype=float)
    difference[ANGLES] = (difference[ANGLES] + math.pi) % (2 * math.pi) - math.pi
    return difference


def measurements(truth):
    platform = PlatformMeasurement(truth.platform_position, truth.platform_rotation, truth.platform_velocity,
                                   truth.platform_angular_velocity)
    drones = [DroneMeasurement(truth.drone_positions[i], truth.drone_rotations[i], truth.drone_velocities[i],
                               truth.drone_angular_velocities[i]) for i in range(3)]
    return platform, drones


@pytest.fixture(params=[(0.0, 0.0, 0.0), OFFSET], ids=["no_offset", "joint_offset"])
def robot(request):
    """The world's offset (the plant's drone.joint_offset) and the estimator's belief of it agree."""
    params = RobotParameters(joint_offset=request.param, joint_offset_model=request.param)
    return params, Plant(params), StateEstimator(params)


# ------------------------------------------------------------------ exact inputs
def test_estimate_equals_the_plant_ground_truth(robot, rng):
    params, plant, estimator = robot
    for _ in range(25):
        q, qdot = random_configuration(rng), random_rates(rng)
        truth = plant.ground_truth(plant.to_internal(q, qdot))
        estimator.reset()
        estimate = estimator.estimate(*measurements(truth))
        assert estimate.rates_known and estimate.consistent, estimate.problems
        np.testing.assert_allclose(wrapped(estimate.q - truth.q), 0.0, atol=1e-9)
        np.testing.assert_allclose(estimate.q_dot, truth.qdot, atol=1e-9)
        np.testing.assert_allclose(truth.q, q, atol=1e-9)  # the plant's coordinates are the ones set
        assert np.max(np.abs(estimate.leg_length_residual)) < 1e-12
        assert np.max(np.abs(estimate.leg_plane_residual)) < 1e-12
        assert np.max(estimate.velocity_residual) < 1e-9


def test_leg_rates_use_the_jacobian_least_squares(robot, rng):
    """The leg rates solve J[:, 6:9] q_leg_dot = v - J[:, :6] q_plat_dot; check against the closed form
    dO_i/dq_i = R_p l_leg (-sin q_i u_i - cos q_i z_p) written here."""
    params, plant, estimator = robot
    q, qdot = random_configuration(rng), random_rates(rng)
    truth = plant.ground_truth(plant.to_internal(q, qdot))
    estimate = estimator.estimate(*measurements(truth))
    for i in range(3):
        gamma = params.attachment_angles[i]
        u = np.array([math.cos(gamma), math.sin(gamma), 0.0])
        column = truth.platform_rotation @ (params.leg_length * (-math.sin(q[6 + i]) * u
                                                                 - math.cos(q[6 + i]) * np.array([0, 0, 1.0])))
        omega_world = truth.platform_rotation @ truth.platform_angular_velocity
        tip_velocity = truth.drone_velocities[i] - truth.drone_rotations[i] @ np.cross(
            truth.drone_angular_velocities[i], params.joint_offset_model)
        rigid = truth.platform_velocity + np.cross(omega_world, truth.joint_positions[i] - truth.platform_position)
        assert estimate.q_dot[6 + i] == pytest.approx(column @ (tip_velocity - rigid) / params.leg_length ** 2,
                                                      abs=1e-9)


def test_the_joint_offset_comes_from_the_estimators_belief_never_from_the_world(rng):
    """drone.joint_offset is the true world (the plant's): changing it leaves the estimate as it is, while
    the estimator's own control.joint_offset_model moves it (to the truth when it equals the world's)."""
    world = RobotParameters(joint_offset=OFFSET)
    plant = Plant(world)
    truth = plant.ground_truth(plant.to_internal(random_configuration(rng), random_rates(rng)))
    with_world_offset = StateEstimator(world).estimate(*measurements(truth))
    without_world_offset = StateEstimator(world.replace(joint_offset=(0.0, 0.0, 0.0))).estimate(*measurements(truth))
    for field in ("q", "q_dot", "leg_length_residual", "leg_plane_residual", "velocity_residual"):
        np.testing.assert_array_equal(getattr(with_world_offset, field), getattr(without_world_offset, field), field)
    assert np.max(np.abs(wrapped(with_world_offset.q - truth.q))) > 1e-3  # the offset it does not believe in
    believing = StateEstimator(world.replace(joint_offset_model=OFFSET)).estimate(*measurements(truth))
    np.testing.assert_allclose(wrapped(believing.q - truth.q), 0.0, atol=1e-9)
    np.testing.assert_allclose(believing.q_dot, truth.qdot, atol=1e-9)


def test_without_rates_the_angles_are_still_estimated_and_flagged(robot, rng):
    params, plant, estimator = robot
    q = random_configuration(rng)
    truth = plant.ground_truth(plant.to_internal(q, random_rates(rng)))
    platform = PlatformMeasurement(truth.platform_position, truth.platform_rotation)
    drones = [DroneMeasurement(truth.drone_positions[i], truth.drone_rotations[i]) for i in range(3)]
    estimate = estimator.estimate(platform, drones)
    assert not estimate.rates_known
    np.testing.assert_allclose(wrapped(estimate.q - q), 0.0, atol=1e-9)
    np.testing.assert_array_equal(estimate.q_dot, 0.0)


# ------------------------------------------------------------------ finite differences and continuity
def test_rates_from_successive_poses(rng):
    """Along q(t) = q0 + qdot t (rates constant), poses sampled every dt give q_dot to O(dt)."""
    params = RobotParameters()
    plant, estimator = Plant(params), StateEstimator(params)
    q0, qdot = random_configuration(rng), random_rates(rng)
    dt = 1e-4
    platform_rates = PoseDifferentiator()
    drone_rates = [PoseDifferentiator() for _ in range(3)]
    estimate = None
    for k in range(3):
        t = k * dt
        truth = plant.ground_truth(plant.to_internal(q0 + qdot * t, qdot))
        rates = platform_rates.update(t, truth.platform_position, truth.platform_rotation)
        platform = PlatformMeasurement(truth.platform_position, truth.platform_rotation,
                                       *(rates if rates is not None else (None, None)))
        drones = []
        for i in range(3):
            rates = drone_rates[i].update(t, truth.drone_positions[i], truth.drone_rotations[i])
            drones.append(DroneMeasurement(truth.drone_positions[i], truth.drone_rotations[i],
                                           *(rates if rates is not None else (None, None))))
        estimate = estimator.estimate(platform, drones)
        assert estimate.rates_known == (k > 0)
    # backward differences of a motion with constant coordinate rates: error ~ dt |qdot|^2 / 2
    np.testing.assert_allclose(estimate.q_dot, qdot, atol=2 * dt * max(1.0, np.max(np.abs(qdot))) ** 2)
    np.testing.assert_allclose(wrapped(estimate.q - (q0 + 2 * dt * qdot)), 0.0, atol=1e-9)


def test_pose_differentiator_ignores_duplicates_and_long_gaps():
    differentiator = PoseDifferentiator(max_gap_s=0.5)
    rotation = bryant_rotation(np.array([0.1, 0.2, 0.3]))
    assert differentiator.update(1.0, np.zeros(3), rotation) is None
    assert differentiator.update(1.0, np.ones(3), rotation) is None  # same stamp
    velocity, omega = differentiator.update(1.1, np.full(3, 0.1), rotation)
    np.testing.assert_allclose(velocity, 1.0)
    np.testing.assert_allclose(omega, 0.0, atol=1e-12)
    assert differentiator.update(2.0, np.zeros(3), rotation) is None  # 0.9 s gap
    assert differentiator.update(1.5, np.zeros(3), rotation) is None  # time went back


def test_rotation_log_and_quaternions():
    rng = np.random.default_rng(7)
    for angle in (0.0, 1e-8, 0.3, 2.0, math.pi - 1e-6, math.pi):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        vector = angle * axis
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rotation = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        log = rotation_log(rotation)
        if angle > math.pi - 1e-5:  # +-axis are the same half turn
            assert min(np.linalg.norm(log - vector), np.linalg.norm(log + vector)) < 1e-5
        else:
            np.testing.assert_allclose(log, vector, atol=1e-9)
    eta = np.array([0.3, -0.4, 2.9])
    rotation = bryant_rotation(eta)
    w = 0.5 * math.sqrt(1 + np.trace(rotation))
    x, y, z = (rotation[2, 1] - rotation[1, 2]) / (4 * w), (rotation[0, 2] - rotation[2, 0]) / (4 * w), \
        (rotation[1, 0] - rotation[0, 1]) / (4 * w)
    np.testing.assert_allclose(rotation_from_quaternion(1.1 * x, 1.1 * y, 1.1 * z, 1.1 * w), rotation, atol=1e-12)
    with pytest.raises(EstimatorInputError, match="unit quaternion"):
        rotation_from_quaternion(0.0, 0.0, 0.0, 0.0)


def test_yaw_crossing_pi_stays_continuous():
    params = RobotParameters()
    plant, estimator = Plant(params), StateEstimator(params)
    q = np.array([0, 0, 1, 0.05, -0.05, 0, -0.7, -0.7, -0.7, 0, 0, 0, 0, 0, 0, 0, 0, 0], dtype=float)
    previous = None
    for psi in np.linspace(3.0, 3.4, 9):
        q[5] = q[11] = q[14] = q[17] = psi
        state = plant.to_internal(q)
        truth = plant.ground_truth(state)
        estimate = estimator.estimate(*measurements(truth))
        for k in (5, 11, 14, 17):
            assert estimate.q[k] == pytest.approx(psi, abs=1e-9)
        if previous is not None:
            assert np.max(np.abs(estimate.q - previous)) < 0.1
        previous = estimate.q


# ------------------------------------------------------------------ consistency and bad input
@pytest.mark.faults
def test_leg_length_and_plane_inconsistencies_are_detected_and_reported(rng):
    params = RobotParameters()
    plant, estimator = Plant(params), StateEstimator(params, leg_length_tolerance_m=0.02)
    q, qdot = random_configuration(rng), random_rates(rng)
    truth = plant.ground_truth(plant.to_internal(q, qdot))
    platform, drones = measurements(truth)
    attachment = truth.platform_position + truth.platform_rotation @ (
        params.platform_radius * np.array([math.cos(params.attachment_angles[1]),
                                           math.sin(params.attachment_angles[1]), 0.0]))
    along = (truth.joint_positions[1] - attachment) / params.leg_length  # unit vector along leg 2
    longer = list(drones)
    longer[1] = DroneMeasurement(drones[1].position + 0.1 * along, drones[1].rotation, drones[1].velocity,
                                 drones[1].body_rates)
    estimate = estimator.estimate(platform, longer)
    assert not estimate.consistent
    assert estimate.leg_length_residual[1] == pytest.approx(0.1, abs=1e-9)
    assert abs(estimate.leg_length_residual[0]) < 1e-12 and abs(estimate.leg_length_residual[2]) < 1e-12
    assert any(problem.startswith("leg 2: drone +100.0 mm from the leg length") for problem in estimate.problems), \
        estimate.problems

    r_world = truth.platform_rotation @ np.array([-math.sin(params.attachment_angles[2]),
                                                  math.cos(params.attachment_angles[2]), 0.0])
    sideways = list(drones)
    sideways[2] = DroneMeasurement(drones[2].position + 0.05 * r_world, drones[2].rotation, drones[2].velocity,
                                   drones[2].body_rates)
    estimate = estimator.estimate(platform, sideways)
    assert not estimate.consistent
    assert estimate.leg_plane_residual[2] == pytest.approx(0.05, abs=1e-9)
    assert any("leg 3" in problem and "out of the leg's plane" in problem for problem in estimate.problems)

    r_world = truth.platform_rotation @ np.array([-math.sin(params.attachment_angles[0]),
                                                  math.cos(params.attachment_angles[0]), 0.0])
    drifting = list(drones)
    drifting[0] = DroneMeasurement(drones[0].position, drones[0].rotation, drones[0].velocity + 1.0 * r_world,
                                   drones[0].body_rates)
    estimate = estimator.estimate(platform, drifting)
    assert not estimate.consistent and estimate.velocity_residual[0] == pytest.approx(1.0, abs=1e-9)
    assert any("leg 1: tip velocity" in problem for problem in estimate.problems)
    assert estimator.estimate(platform, drones).consistent  # and good data is good again


@pytest.mark.faults
def test_malformed_measurements_are_refused(rng):
    params = RobotParameters()
    plant, estimator = Plant(params), StateEstimator(params)
    truth = plant.ground_truth(plant.to_internal(random_configuration(rng), random_rates(rng)))
    platform, drones = measurements(truth)
    bad = list(drones)
    bad[0] = DroneMeasurement(np.array([math.nan, 0, 0]), drones[0].rotation, drones[0].velocity,
                              drones[0].body_rates)
    with pytest.raises(EstimatorInputError, match="drone 1 position"):
        estimator.estimate(platform, bad)
    with pytest.raises(EstimatorInputError, match="platform rotation is not a rotation"):
        estimator.estimate(PlatformMeasurement(platform.position, 2 * platform.rotation, platform.velocity,
                                               platform.angular_velocity), drones)
    locked = list(drones)
    locked[2] = DroneMeasurement(drones[2].position, bryant_rotation(np.array([0.1, math.pi / 2, 0.2])),
                                 drones[2].velocity, drones[2].body_rates)
    with pytest.raises(EstimatorInputError, match="gimbal lock"):
        estimator.estimate(platform, locked)
    with pytest.raises(EstimatorInputError, match="need 3 drone measurements"):
        estimator.estimate(platform, drones[:2])


# ------------------------------------------------------------------ the node
try:
    import rclpy
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray
    from fpr_msgs.msg import DroneState, RobotState
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
except ImportError:  # pragma: no cover - the `ros` test is skipped by the root conftest then
    if os.environ.get("FPR_REQUIRE_ROS") == "1":
        raise


def _wait_until(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return bool(predicate())


def _quaternion_xyzw(rotation):
    w = 0.5 * math.sqrt(max(1.0 + np.trace(rotation), 1e-12))
    if w > 0.1:
        return ((rotation[2, 1] - rotation[1, 2]) / (4 * w), (rotation[0, 2] - rotation[2, 0]) / (4 * w),
                (rotation[1, 0] - rotation[0, 1]) / (4 * w), w)
    import pinocchio as pin  # near a half turn: a robust conversion
    return tuple(pin.Quaternion(rotation).coeffs())


@pytest.mark.ros
def test_node_publishes_the_estimate_and_stops_on_inconsistent_data(tmp_path, rng):
    params = RobotParameters()
    plant = Plant(params)
    q0, qdot = random_configuration(rng), random_rates(rng)
    q0[5] = 0.4  # keep the platform's yaw away from a half turn over the run
    from fpr_control.interface.ros_interface import CONTROL_QOS

    output = "/test/estimated_state"
    executable = Path(get_package_prefix("fpr_control")) / "lib" / "fpr_control" / "state_estimator"
    params_file = Path(get_package_share_directory("fpr_control")) / "config" / "params.yaml"
    log_path = tmp_path / "estimator.log"
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("estimator_test", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received, diagnostics = [], []
    node.create_subscription(RobotState, output, received.append, CONTROL_QOS)  # as the controllers read it
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    pose_publisher = node.create_publisher(PoseStamped, "/test/platform_pose", 10)
    drone_publishers = [node.create_publisher(DroneState, f"/drone{i}/telemetry/state", 10) for i in (1, 2, 3)]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    with open(log_path, "wb") as log:
        process = subprocess.Popen([str(executable), "--ros-args", "--params-file", str(params_file),
                                    "-p", f"output_topic:={output}", "-p", "platform_topic:=/test/platform_pose",
                                    # below the step: only same-step pairs of drone and platform samples
                                    "-p", "max_drone_age_s:=0.004"], stdout=log, stderr=subprocess.STDOUT)
    dt = 0.01
    shift = np.zeros(3)

    def publish(k):
        t = k * dt
        truth = plant.ground_truth(plant.to_internal(q0 + qdot * t, qdot))
        stamp = rclpy.time.Time(seconds=1000.0 + t).to_msg()
        for i, publisher in enumerate(drone_publishers):
            eta = truth.q[9 + 3 * i:12 + 3 * i]
            message = DroneState(drone_index=i + 1, step=k)
            message.header.stamp = stamp
            position = truth.drone_positions[i] + (shift if i == 1 else 0.0)
            message.position.x, message.position.y, message.position.z = position.tolist()
            message.velocity.x, message.velocity.y, message.velocity.z = truth.drone_velocities[i].tolist()
            message.eta = eta.tolist()
            message.eta_dot = np.linalg.solve(angular_velocity_matrix(eta), truth.drone_angular_velocities[i]).tolist()
            publisher.publish(message)
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, "world"
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = truth.platform_position.tolist()
        (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
         pose.pose.orientation.w) = _quaternion_xyzw(truth.platform_rotation)
        pose_publisher.publish(pose)
        return truth

    try:
        assert _wait_until(lambda: node.count_subscribers("/test/platform_pose") > 0
                           and node.count_subscribers("/drone3/telemetry/state") > 0, 30.0), log_path.read_text()
        truths, k = {}, 0
        deadline = time.monotonic() + 20.0
        while len(received) < 5 and time.monotonic() < deadline:
            truths[k] = publish(k)
            k += 1
            time.sleep(0.03)  # drones, then the platform: each platform sample finds this step's drone data
        assert len(received) >= 5, log_path.read_text()
        message = received[-1]
        step = round((message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec - 1000.0) / dt)
        truth = truths[step]
        assert message.header.stamp == rclpy.time.Time(seconds=1000.0 + step * dt).to_msg()
        np.testing.assert_allclose(wrapped(np.array(message.q) - truth.q), 0.0, atol=1e-9)
        # platform rates come from finite differences of the poses over dt: O(dt) error
        np.testing.assert_allclose(message.q_dot, qdot, atol=2 * dt * max(1.0, float(np.max(np.abs(qdot)))) ** 2)
        assert message.step >= 4

        # drone 2 measured 10 cm off its leg: no state, an error on /diagnostics naming the leg
        shift[:] = (0.1, 0.0, 0.0)
        count = len(received)
        for _ in range(10):
            publish(k)
            k += 1
            time.sleep(0.03)
        assert len(received) <= count + 1  # at most one sample already in flight

        def reported():
            return any(status.name == "fpr state estimator" and "inconsistent measurements: leg 2" in status.message
                       for array in diagnostics for status in array.status)
        assert _wait_until(reported, 5.0), [s.message for a in diagnostics for s in a.status]
        assert process.poll() is None, log_path.read_text()
    finally:
        if process.poll() is None:
            process.send_signal(2)
            try:
                process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=5.0)
        stop.set()
        spinner.join(timeout=5.0)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
