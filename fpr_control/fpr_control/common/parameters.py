"""Robot, control and disturbance parameters of the flying parallel robot, loaded from one YAML file.

`RobotParameters()` gives the paper's values (Table I and section V). The same
values ship in `fpr_control/config/params.yaml`, a ROS 2 parameter file whose
`/**: ros__parameters:` block holds every key of `PARAMETER_SCHEMA` below (each one a
`parameter_spec.ParameterSpec`, the spec class of every parameter file of the suite); the
nodes and the in-process tools read that block through `RobotParameters.from_yaml`
or, inside a node, from their declared ROS parameters via `from_flat`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from fpr_control.common.parameter_spec import (ParameterError, ParameterSpec, check_parameters, flatten,
                                               refuse_unknown_keys)

# Dotted ROS parameter name -> spec. The order is the order of the YAML file.
PARAMETER_SCHEMA: dict[str, ParameterSpec] = {
    "geometry.platform_radius": ParameterSpec(
        "platform_radius", "distance l_r from the platform centroid O_p to each revolute joint R_i (m)",
        low=0.0, low_inclusive=False, high=10.0),
    "geometry.drone_count": ParameterSpec(
        "drone_count", "number N of legs and quadrotors (docs/n_drones.md); the ROS nodes, the launcher and the "
        "MAVLink bridge take 3 only for now", low=3, high=8, kind="integer"),
    "geometry.attachment_angles": ParameterSpec(
        "attachment_angles", "angles g_i of the legs' revolute joints R_i on the platform, counter-clockwise from x_p, "
        "one per drone (rad); optional: absent or [] gives them evenly spaced, 2 pi (i - 1) / N wrapped into "
        "(-pi, pi]", length=8, low=-math.pi, high=math.pi, kind="numbers", default=()),
    "geometry.leg_length": ParameterSpec(
        "leg_length", "leg length l_leg from R_i to the drone centre O_i (m); must exceed platform_radius",
        low=0.0, low_inclusive=False, high=10.0),
    "platform.mass": ParameterSpec("platform_mass", "platform mass (kg)", low=0.0, low_inclusive=False, high=1e3),
    "platform.inertia": ParameterSpec(
        "platform_inertia", "platform principal inertia diag(Ixx, Iyy, Izz) in F_p at the centroid (kg m^2)",
        length=3, low=0.0, low_inclusive=False, high=1e3),
    "leg.mass": ParameterSpec("leg_mass", "mass of one leg (kg), centre of mass at mid-leg",
                              low=0.0, low_inclusive=False, high=1e3),
    "leg.inertia": ParameterSpec(
        "leg_inertia", "leg inertia diag in the leg frame (x along the leg) at its centre of mass (kg m^2)",
        length=3, low=0.0, low_inclusive=False, high=1e3),
    "drone.mass": ParameterSpec("drone_mass", "mass of one quadrotor (kg)", low=0.0, low_inclusive=False, high=1e3),
    "drone.inertia": ParameterSpec(
        "drone_inertia", "quadrotor inertia diag in its own frame at its centre of mass (kg m^2)",
        length=3, low=0.0, low_inclusive=False, high=1e3),
    "drone.joint_offset": ParameterSpec(
        "joint_offset", "plant only: drone centre of mass minus spherical-joint centre, in the drone frame (m); "
        "the paper's decoupling needs zero; the controllers' belief is control.joint_offset_model",
        length=3, low=-1.0, high=1.0),
    # Per-drone differences of the true world (issue 26): the plant's only, so the controllers keep the shared values.
    "drone.mass_scale": ParameterSpec(
        "drone_mass_scale", "plant only: per drone, its true mass over drone.mass (1: the shared value)",
        length=3, low=0.0, low_inclusive=False, high=10.0),
    "drone.inertia_scale": ParameterSpec(
        "drone_inertia_scale", "plant only: per drone (three components each, drone 1 first), its true inertia "
        "diagonal over drone.inertia's (1: the shared value)", length=9, low=0.0, low_inclusive=False, high=10.0),
    "drone.joint_offset_per_drone": ParameterSpec(
        "joint_offset_per_drone", "plant only: per drone (three components each, drone 1 first), its own joint "
        "offset added to drone.joint_offset, in its drone frame (m); 0: the shared offset", length=9, low=-1.0,
        high=1.0),
    "drone.max_thrust": ParameterSpec(
        "max_thrust", "largest thrust u1 one quadrotor can produce (N); demands above are saturated",
        low=0.0, low_inclusive=False, high=1e4),
    "drone.min_thrust_z": ParameterSpec(
        "min_thrust_z", "smallest upward component t_z of a desired thrust vector (N); "
        "demands with t_z below it are saturated up to it (eq. 28 assumes t_z > 0)",
        low=0.0, low_inclusive=False, high=1e4),
    "environment.gravity": ParameterSpec("gravity", "gravity magnitude, acting along -z of the world (m/s^2)",
                                         low=0.0, high=100.0),
    "control.kp": ParameterSpec("kp", "proportional gain Kp of the passive-architecture PD, eq. (33) (1/s^2)",
                                low=0.0, low_inclusive=False, high=1e4, tunable=True),
    "control.kd": ParameterSpec("kd", "derivative gain Kd of the passive-architecture PD, eq. (33) (1/s)",
                                low=0.0, low_inclusive=False, high=1e4, tunable=True),
    "control.smc_lambda": ParameterSpec("smc_lambda", "sliding-surface slope lambda, eq. (36) (1/s)",
                                        low=0.0, low_inclusive=False, high=1e4, tunable=True),
    "control.smc_ks": ParameterSpec("smc_ks", "sliding-mode gain Ks, eq. (37) (rad/s^2)",
                                    low=0.0, low_inclusive=False, high=1e5, tunable=True),
    "control.smc_eps": ParameterSpec("smc_eps", "boundary-layer width epsilon of sat(), eq. (41) (rad/s)",
                                     low=0.0, low_inclusive=False, high=1e3, tunable=True),
    "control.rate_hz": ParameterSpec("control_rate_hz", "control and integration rate (Hz)",
                                     low=1.0, high=1e5),
    "control.yaw_reference": ParameterSpec("yaw_reference", "desired absolute yaw psi_i^d of every drone (rad)",
                                           low=-math.pi, high=math.pi),
    "control.singularity_threshold": ParameterSpec(
        "singularity_threshold", "smallest accepted |det A| (eqs. 8-9) along a mission and in flight",
        low=0.0, low_inclusive=False, high=1.0),
    "control.joint_limit": ParameterSpec("joint_limit", "largest accepted |q_i| of a leg angle (rad)",
                                         low=0.0, low_inclusive=False, high=math.pi / 2),
    "control.drag_model": ParameterSpec(
        "drag_model", "what the controller believes of the drag of eq. (42): diagonal of A (kg/s) whose drag it "
        "adds to the desired thrusts; 0 (the paper's controller, which does not know the drag) by default, never "
        "read from disturbance.drag (the world's)", length=3, low=0.0, high=1e3),
    "control.joint_offset_model": ParameterSpec(
        "joint_offset_model", "what the state estimator believes of the joint offset: drone centre of mass minus "
        "spherical-joint centre, in the drone frame (m), taken off each measured drone position to find its "
        "joint; 0 (the paper's robot) by default, never read from drone.joint_offset (the world's)",
        length=3, low=-1.0, high=1.0),
    "control.feedback_smoothing_s": ParameterSpec(
        "feedback_smoothing", "delay of the critically damped second-order low-pass (both poles at -2/T) on "
        "the feedback part of the desired thrusts, t_i^d minus their value along the reference (s); keeps "
        "measurement noise out of the attitude setpoints and gives their rate; 0 disables it", low=0.0, high=10.0,
        tunable=True),
    "control.observer_gain": ParameterSpec(
        "observer_gain", "bandwidth of the passive architecture's disturbance observer (1/s): the estimate of "
        "the generalised force the model of eq. (22) misses follows it with time constant 1/gain; 0 turns the "
        "observer off (the paper's controller)", low=0.0, high=1e3, tunable=True),
    "control.observer_limit": ParameterSpec(
        "observer_limit", "bound on each component of that estimate, as an acceleration of the passive "
        "coordinates (m/s^2 or rad/s^2); an estimate beyond it is clamped and reported", low=0.0,
        low_inclusive=False, high=1e3, tunable=True),
    "control.attitude_observer_gain": ParameterSpec(
        "attitude_observer_gain", "bandwidth of each drone's attitude disturbance observer on eq. (21) (1/s), "
        "which estimates the angular acceleration the model misses (e.g. the torque of an offset joint); 0 "
        "turns it off (the paper's controller)", low=0.0, high=1e4, tunable=True),
    "control.attitude_observer_limit": ParameterSpec(
        "attitude_observer_limit", "bound on each component of a drone's attitude disturbance estimate "
        "(rad/s^2); an estimate beyond it is clamped and reported", low=0.0, low_inclusive=False, high=1e5,
        tunable=True),
    # The controllers' beliefs of the true world (fpr_control.controllers.delay_compensation); 0: the paper's.
    "control.believed_latency_s": ParameterSpec(
        "believed_latency", "the age the controllers believe the platform and legs measurement has (s), rounded "
        "to whole control periods; the passive controller predicts its state over it from the accelerations its "
        "own commands gave since; 0: used as measured", low=0.0, high=0.5),
    "control.believed_drone_latency_s": ParameterSpec(
        "believed_drone_latency", "the age the controllers believe the drones' attitudes and rates have (s), "
        "rounded to whole control periods; the attitude controllers predict them over it from their own "
        "commands; 0: used as measured", low=0.0, high=0.5),
    "control.believed_rotor_time_constant_s": ParameterSpec(
        "believed_rotor_time_constant", "the time constant the controllers believe the rotors' first-order lag of "
        "thrust and torques has (s): the predictions and the observers take the lagged command as the one "
        "delivered; never read from actuator.time_constant (the world's); 0: none", low=0.0, high=1.0),
    # Online identification of each drone's drag (fpr_control.controllers.drag_identification); memory 0: off.
    "control.drag_identification_memory_s": ParameterSpec(
        "drag_identification_memory", "memory of the online drag identification: its least squares forget with "
        "this time constant (s); it learns each drone's drag A from the measured rates and the thrusts sent, starting "
        "from control.drag_model, and feeds it forward along the reference; 0 turns it off", low=0.0, high=1e3),
    "control.drag_identification_filter_s": ParameterSpec(
        "drag_identification_filter", "time constant of the first-order low-pass applied alike to the drag force "
        "residual and to the drone velocities it is regressed on (s)", low=0.0, low_inclusive=False, high=10.0),
    "control.drag_identification_excitation": ParameterSpec(
        "drag_identification_excitation", "the identification learns a drone axis's coefficient only while the "
        "standard deviation of its velocity over the memory exceeds this (m/s); below, it holds it",
        low=0.0, low_inclusive=False, high=100.0),
    "control.drag_identification_range": ParameterSpec(
        "drag_identification_range", "[low, high]: every identified drag coefficient is projected onto this range "
        "(kg/s); an estimate at a bound is reported", length=2, low=0.0, high=1e3),
    "disturbance.drag": ParameterSpec(
        "drag", "diagonal of the drag matrix A of eq. (42), force -A v in the drone frame (kg/s)",
        length=3, low=0.0, high=1e3),
    "disturbance.noise_amplitude": ParameterSpec(
        "noise_amplitude", "half-width of the uniform white noise on each measured coordinate (m or rad)",
        low=0.0, high=10.0),
    "disturbance.rate_noise_amplitude": ParameterSpec(
        "rate_noise_amplitude", "half-width of the uniform white noise on each measured rate (m/s or rad/s)",
        low=0.0, high=100.0),
    # The tool on the platform (issue 23): a known part of the robot, so its mass and inertia belong to the
    # platform's body in the plant and in the controllers' model alike (`platform_body_inertia`).
    "tool.geometry": ParameterSpec(
        "tool_geometry", "what of the tool touches the scene: none (no contact), sphere (a ball centred on the tool "
        "frame's origin) or peg (a cylinder whose end face is centred on that origin, extending along -z_t)",
        kind="choice", choices=("none", "sphere", "peg")),
    "tool.tip_position": ParameterSpec(
        "tool_tip_position", "origin O_t of the tool frame in F_p: the sphere's centre or the centre of the peg's "
        "end face (m)", length=3, low=-10.0, high=10.0),
    "tool.tip_orientation": ParameterSpec(
        "tool_tip_orientation", "Bryant angles (phi, theta, psi) of the tool frame in F_p; its z axis z_t points "
        "out of the tip, along a peg's axis (rad)", length=3, low=-math.pi, high=math.pi),
    "tool.radius": ParameterSpec("tool_radius", "radius of the sphere or of the peg (m)", low=0.0, high=1.0),
    "tool.length": ParameterSpec("tool_length", "length of the peg along -z_t from its end face (m); a sphere has "
                                 "none", low=0.0, high=10.0),
    "tool.mass": ParameterSpec("tool_mass", "tool mass (kg), added to the platform's; 0: nothing added",
                               low=0.0, high=1e3),
    "tool.center_of_mass": ParameterSpec("tool_center_of_mass", "tool centre of mass in F_p (m)", length=3,
                                         low=-10.0, high=10.0),
    "tool.inertia": ParameterSpec("tool_inertia", "tool inertia diag(Ixx, Iyy, Izz) in F_p at its centre of mass "
                                  "(kg m^2)", length=3, low=0.0, high=1e3),
    "scene.offset": ParameterSpec(
        "scene_offset", "translation of every element of the scene the tool touches, in the world (m); a plant "
        "override moves the true world's scene with it, the controllers keep the shared file's",
        length=3, low=-100.0, high=100.0),
    # Interaction control (issue 23, docs/interaction.md): the controller's own; used only in a mission's contact
    # phases and by the contact wrench estimate, so a mission without them flies the paper's controller.
    "interaction.bias_time_constant_s": ParameterSpec(
        "bias_time_constant", "time constant of the slow estimate of the model error in the tool wrench estimate "
        "(s), learnt out of contact and frozen in a mission's contact phases", low=0.0,
        low_inclusive=False, high=1e3, tunable=True),
    "interaction.force_damping": ParameterSpec(
        "force_damping", "damping of the tool's velocity along a force-controlled direction, as an acceleration "
        "per velocity (1/s): it replaces the PD of eq. (33) along that direction", low=0.0, high=1e3,
        tunable=True),
    "interaction.force_integral_gain": ParameterSpec(
        "force_integral_gain", "gain of the integral of the force error along a force-controlled direction, the "
        "setpoint less the push felt (1/s), integrated once the push felt exceeds contact_threshold; 0: none",
        low=0.0, high=1e3, tunable=True),
    "interaction.estimate_smoothing_s": ParameterSpec(
        "estimate_smoothing", "time constant of a first-order low-pass on the contact wrench estimate that is "
        "reported and integrated (s); 0: none", low=0.0, high=10.0, tunable=True),
    "interaction.admittance_frequency": ParameterSpec(
        "admittance_frequency", "natural frequency of the critically damped admittance of the motion axes of a "
        "contact phase that gives a stiffness (rad/s): the reference yields to the felt force by force / stiffness",
        low=0.0, low_inclusive=False, high=1e3, tunable=True),
    "interaction.contact_threshold": ParameterSpec(
        "contact_threshold", "estimated contact force above which the tool is in contact (N): out of a contact "
        "phase it is an unexpected contact; in a force phase a push below it is a lost contact", low=0.0,
        low_inclusive=False, high=1e4, tunable=True),
    "interaction.max_force": ParameterSpec(
        "max_force", "largest accepted estimated contact force (N); above it the run reports an excessive force",
        low=0.0, low_inclusive=False, high=1e4, tunable=True),
    # The true world of a real robot (fpr_sim.plant.actuators, .sensing, .wind): the plant's only, all off by default.
    "actuator.time_constant": ParameterSpec(
        "actuator_time_constant", "per drone, time constant of the first-order lag of the thrust and torques the "
        "rotors deliver behind the command (s); 0: none", length=3, low=0.0, high=1.0),
    "actuator.thrust_gain": ParameterSpec(
        "actuator_thrust_gain", "per drone, delivered thrust per commanded thrust (a thrust coefficient error)",
        length=3, low=0.0, low_inclusive=False, high=10.0),
    "actuator.torque_gain": ParameterSpec(
        "actuator_torque_gain", "per drone, delivered torque per commanded torque (a torque coefficient error)",
        length=3, low=0.0, low_inclusive=False, high=10.0),
    "actuator.max_thrust": ParameterSpec(
        "actuator_max_thrust", "per drone, the largest thrust the rotors truly deliver (N), whatever the "
        "controller's drone.max_thrust; 0: no limit of their own", length=3, low=0.0, high=1e4),
    "sensing.latency_s": ParameterSpec(
        "sensing_latency", "age of the platform and legs measurement when the controllers get it (s), rounded to "
        "whole control steps", low=0.0, high=1.0),
    "sensing.rate_hz": ParameterSpec(
        "sensing_rate", "rate of the platform and legs measurement (Hz, e.g. motion capture), held between frames; "
        "0: every control step", low=0.0, high=1e5),
    "sensing.drone_latency_s": ParameterSpec(
        "sensing_drone_latency", "age of the drones' attitudes and rates when the controllers get them (s), "
        "rounded to whole control steps", low=0.0, high=1.0),
    "sensing.drone_rate_hz": ParameterSpec(
        "sensing_drone_rate", "rate of the drones' attitude and rate measurement (Hz), held between frames; 0: "
        "every control step", low=0.0, high=1e5),
    "sensing.drop_probability": ParameterSpec(
        "sensing_drop_probability", "probability that a frame of either measurement is lost (the last one is held)",
        low=0.0, high=1.0),
    "sensing.outlier_probability": ParameterSpec(
        "sensing_outlier_probability", "probability that a frame of either measurement is an outlier",
        low=0.0, high=1.0),
    "sensing.outlier_size": ParameterSpec(
        "sensing_outlier_size", "offset of each coordinate of an outlier frame, of random sign (m or rad)",
        low=0.0, high=10.0),
    "wind.velocity": ParameterSpec(
        "wind_velocity", "steady wind in the world frame (m/s); it acts through the drag of eq. (42), "
        "disturbance.drag", length=3, low=-50.0, high=50.0),
    "wind.turbulence_intensity": ParameterSpec(
        "turbulence_intensity", "standard deviations sigma_u, sigma_v, sigma_w of the Dryden turbulence (m/s) "
        "along the steady wind, across it and up; 0: none; needs a steady wind, which carries it past the robot",
        length=3, low=0.0, high=20.0),
    "wind.turbulence_length": ParameterSpec(
        "turbulence_length", "Dryden scale lengths L_u, L_v, L_w (m), MIL-F-8785C's (MIL-HDBK-1797 writes 2 L_v, "
        "2 L_w); default: its low-altitude values at 10 ft", length=3, low=0.0, low_inclusive=False, high=1e4),
}


# What may change while the controllers run (live tuning): gains and filters.
TUNABLE_KEYS: tuple[str, ...] = tuple(name for name, spec in PARAMETER_SCHEMA.items() if spec.tunable)

# What a plant override may replace: the true world's bodies, geometry, gravity, drag, noise, actuators, sensing
# and wind. Gains,
# rates, limits and the controller's beliefs (control.*, drone.max_thrust, drone.min_thrust_z) are the
# controller's own and stay those of the shared file.
PLANT_OVERRIDE_KEYS: tuple[str, ...] = tuple(
    name for name in PARAMETER_SCHEMA
    if (name.split(".")[0] in ("geometry", "platform", "leg", "environment", "disturbance", "tool", "scene",
                                 "actuator", "sensing", "wind")
        or name in ("drone.mass", "drone.inertia", "drone.joint_offset", "drone.mass_scale", "drone.inertia_scale",
                    "drone.joint_offset_per_drone"))
    and name != "geometry.drone_count")   # the true world has the drones the controllers command


# The parameters as compiled kernels read them (`RobotParameters.record`): one record whose fields are the
# attributes of the schema (a vector: a float array of its length), so that a parameter keeps its name from
# the YAML file into the kernel (`parameters[0].kp`) and a new one needs no layout of its own.
# Words (tool.geometry) stay out of it: no kernel reads them.
_KERNEL_SPECS = tuple(spec for spec in PARAMETER_SCHEMA.values() if spec.kind == "number")
KERNEL_RECORD = np.dtype([(spec.attribute, np.float64, (spec.length,)) if spec.length else (spec.attribute, np.float64)
                          for spec in _KERNEL_SPECS])


def evenly_spaced_angles(count: int) -> tuple[float, ...]:
    """g_i = 2 pi (i - 1) / N wrapped into (-pi, pi]: for N = 3 exactly 0, 2pi/3, -2pi/3, the paper's angles."""
    return tuple(2.0 * math.pi * k / count if 2 * k <= count else -(2.0 * math.pi * (count - k) / count)
                 for k in range(count))


def _diag(values: tuple[float, float, float]) -> np.ndarray:
    return np.diag(np.asarray(values, dtype=float))


@dataclass(frozen=True)
class RobotParameters:
    """Every number the model, plant and controllers share. Defaults: the paper's Table I and section V."""

    platform_radius: float = 0.1
    drone_count: int = 3
    attachment_angles: tuple[float, ...] = ()   # () on input: evenly spaced (`evenly_spaced_angles`)
    leg_length: float = 0.8
    platform_mass: float = 1.0
    platform_inertia: tuple[float, float, float] = (0.03, 0.03, 0.05)
    leg_mass: float = 0.6
    leg_inertia: tuple[float, float, float] = (1e-5, 0.01, 0.01)
    drone_mass: float = 1.5
    drone_inertia: tuple[float, float, float] = (0.015, 0.015, 0.03)
    joint_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drone_mass_scale: tuple[float, ...] = (1.0,) * 3
    drone_inertia_scale: tuple[float, ...] = (1.0,) * 9
    joint_offset_per_drone: tuple[float, ...] = (0.0,) * 9
    max_thrust: float = 60.0
    min_thrust_z: float = 1.0
    gravity: float = 9.81
    kp: float = 4.0
    kd: float = 4.0
    smc_lambda: float = 15.0
    smc_ks: float = 10.0
    smc_eps: float = 1.0
    control_rate_hz: float = 1000.0
    yaw_reference: float = 0.0
    singularity_threshold: float = 1e-2
    joint_limit: float = math.pi / 2
    drag_model: tuple[float, float, float] = (0.0, 0.0, 0.0)
    joint_offset_model: tuple[float, float, float] = (0.0, 0.0, 0.0)
    feedback_smoothing: float = 0.08
    observer_gain: float = 10.0
    observer_limit: float = 20.0
    attitude_observer_gain: float = 80.0
    attitude_observer_limit: float = 200.0
    believed_latency: float = 0.0
    believed_drone_latency: float = 0.0
    believed_rotor_time_constant: float = 0.0
    drag_identification_memory: float = 0.0
    drag_identification_filter: float = 0.02
    drag_identification_excitation: float = 0.05
    drag_identification_range: tuple[float, ...] = (0.0, 5.0)
    drag: tuple[float, float, float] = (1.0, 1.0, 1.0)
    noise_amplitude: float = 1e-2
    rate_noise_amplitude: float = 1e-2
    tool_geometry: str = "none"
    tool_tip_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_tip_orientation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_radius: float = 0.0
    tool_length: float = 0.0
    tool_mass: float = 0.0
    tool_center_of_mass: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scene_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_time_constant: float = 2.0
    force_damping: float = 8.0
    force_integral_gain: float = 2.0
    estimate_smoothing: float = 0.1
    admittance_frequency: float = 4.0
    contact_threshold: float = 1.5
    max_force: float = 20.0
    actuator_time_constant: tuple[float, float, float] = (0.0, 0.0, 0.0)
    actuator_thrust_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    actuator_torque_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    actuator_max_thrust: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sensing_latency: float = 0.0
    sensing_rate: float = 0.0
    sensing_drone_latency: float = 0.0
    sensing_drone_rate: float = 0.0
    sensing_drop_probability: float = 0.0
    sensing_outlier_probability: float = 0.0
    sensing_outlier_size: float = 0.0
    wind_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_intensity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_length: tuple[float, float, float] = (23.05, 23.05, 3.048)

    def __post_init__(self) -> None:
        for name, spec in PARAMETER_SCHEMA.items():
            object.__setattr__(self, spec.attribute, spec.check(name, getattr(self, spec.attribute)))
        if self.drag_identification_range[0] > self.drag_identification_range[1]:
            raise ParameterError(f"control.drag_identification_range = {list(self.drag_identification_range)} must "
                                 "be [low, high] with low <= high")
        if self.leg_length <= self.platform_radius:
            raise ParameterError(
                f"geometry.leg_length = {self.leg_length} must exceed geometry.platform_radius = "
                f"{self.platform_radius} (a leg shorter than the platform radius folds into the platform)")
        object.__setattr__(self, "attachment_angles", self._checked_attachment_angles())
        self.drone_masses(), self.drone_inertias(), self.joint_offsets()   # ParameterError on per-drone rows != N
        if self.drag_identification_memory > 0.0 and self.drone_count != 3:   # J^-T splits forces only at N = 3
            raise ParameterError(f"control.drag_identification_memory_s > 0 needs geometry.drone_count = 3, not "
                                 f"{self.drone_count}: the identification splits the residual force among the drones "
                                 "through J^-T, which only three drones determine")

    def _checked_attachment_angles(self) -> tuple[float, ...]:
        """The given angles, or evenly spaced ones when none are given; ParameterError unless one per drone, apart."""
        angles = self.attachment_angles or evenly_spaced_angles(self.drone_count)
        if len(angles) != self.drone_count:
            raise ParameterError(
                f"geometry.attachment_angles has {len(angles)} angles {list(angles)} but geometry.drone_count = "
                f"{self.drone_count}: give one angle per drone, or none (evenly spaced); with "
                "RobotParameters.replace, pass attachment_angles=() with a new drone_count")
        ordered = sorted(angles)
        gaps = [b - a for a, b in zip(ordered, ordered[1:])] + [ordered[0] + 2.0 * math.pi - ordered[-1]]
        if min(gaps) < 1e-3:
            raise ParameterError(f"geometry.attachment_angles {list(angles)}: two legs share an attachment "
                                 "(angles less than 1e-3 rad apart), which makes the robot singular")
        return tuple(angles)

    # --- derived quantities, named after the paper -------------------------------------------
    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.gravity])

    @property
    def drone_inertia_matrix(self) -> np.ndarray:
        return _diag(self.drone_inertia)

    @property
    def platform_inertia_matrix(self) -> np.ndarray:
        return _diag(self.platform_inertia)

    @property
    def tool_inertia_matrix(self) -> np.ndarray:
        return _diag(self.tool_inertia)

    @property
    def leg_inertia_matrix(self) -> np.ndarray:
        return _diag(self.leg_inertia)

    def drone_masses(self) -> np.ndarray:
        """Each drone's mass (N,): drone.mass times its drone.mass_scale (the plant's; a controller's file has 1)."""
        return self.drone_mass * self._per_drone(self.drone_mass_scale, 1)[:, 0]

    def drone_inertias(self) -> np.ndarray:
        """Each drone's inertia diagonal (N, 3): drone.inertia times its row of drone.inertia_scale."""
        return np.asarray(self.drone_inertia) * self._per_drone(self.drone_inertia_scale, 3)

    def joint_offsets(self) -> np.ndarray:
        """Each drone's joint offset (N, 3), drone frame: drone.joint_offset plus its drone.joint_offset_per_drone."""
        return np.asarray(self.joint_offset) + self._per_drone(self.joint_offset_per_drone, 3)

    def _per_drone(self, values: tuple[float, ...], width: int) -> np.ndarray:
        """A per-drone key's rows (N, width): the three drones' rows at N = 3; at other N its rows must all be equal
        (the keys hold three drones), and that row is every drone's."""
        rows = np.asarray(values, dtype=float).reshape(-1, width)
        if rows.shape[0] == self.drone_count:
            return rows
        if np.all(rows == rows[0]):
            return np.repeat(rows[:1], self.drone_count, axis=0)
        raise ParameterError(f"per-drone values {list(values)} hold three drones but geometry.drone_count = "
                             f"{self.drone_count}: at N != 3 drone.mass_scale, drone.inertia_scale and "
                             "drone.joint_offset_per_drone must be the same for every drone")

    @property
    def drag_matrix(self) -> np.ndarray:
        return _diag(self.drag)

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def total_mass(self) -> float:
        return self.platform_mass + self.tool_mass + float(self.drone_count) * (self.leg_mass + self.drone_mass)

    def record(self) -> np.ndarray:
        """The parameters as a (1,) array of KERNEL_RECORD, what compiled kernels read."""
        out = np.zeros(1, dtype=KERNEL_RECORD)
        for spec in _KERNEL_SPECS:
            out[0][spec.attribute] = getattr(self, spec.attribute)
        return out

    def replace(self, **changes: Any) -> "RobotParameters":
        """A copy with `changes`; a new drone_count alone also respaces evenly spaced attachment angles."""
        if "drone_count" in changes and "attachment_angles" not in changes \
                and self.attachment_angles == evenly_spaced_angles(self.drone_count):
            changes["attachment_angles"] = ()
        return dataclasses.replace(self, **changes)

    def differences(self, other: "RobotParameters") -> list[str]:
        """The dotted names whose values differ in `other`, in the schema's order."""
        mine, theirs = self.to_flat(), other.to_flat()
        return [name for name in PARAMETER_SCHEMA if mine[name] != theirs[name]]

    def tunable_differences(self, other: "RobotParameters", who: str) -> list[str]:
        """`differences`, or ValueError naming those that may not change while `who` runs (not TUNABLE_KEYS)."""
        changed = self.differences(other)
        fixed = [name for name in changed if not PARAMETER_SCHEMA[name].tunable]
        if fixed:
            raise ValueError(f"{', '.join(fixed)} cannot change while {who} runs; "
                             f"tunable: {', '.join(TUNABLE_KEYS)}")
        return changed

    # --- loading -----------------------------------------------------------------------------
    def to_flat(self) -> dict[str, Any]:
        """Dotted ROS parameter names -> values (lists for vectors), as the YAML holds them."""
        return {name: (list(getattr(self, spec.attribute)) if spec.length else getattr(self, spec.attribute))
                for name, spec in PARAMETER_SCHEMA.items()}

    @classmethod
    def from_flat(cls, values: Mapping[str, Any]) -> "RobotParameters":
        """Build from dotted names; every key of PARAMETER_SCHEMA is required, an unknown key (a typo) is refused."""
        checked = check_parameters(values, PARAMETER_SCHEMA, "shared parameters")
        return cls(**{PARAMETER_SCHEMA[name].attribute: value for name, value in checked.items()})

    @classmethod
    def from_yaml(cls, path: str | Path, *overlays: str | Path) -> "RobotParameters":
        """Read the `/**: ros__parameters:` block of a ROS 2 parameter file, then of each overlay in turn (a partial
        file of the same form whose keys replace those before it, as repeated --params-file do in ROS 2)."""
        flat = load_shared_parameters(path)
        for overlay in overlays:
            flat.update(load_parameter_overlay(overlay))
        return cls.from_flat(flat)


def load_plant_overrides(path: str | Path) -> dict[str, Any]:
    """A plant override file: a partial parameter file (the `/**: ros__parameters:` block, or the same tree at
    its top level) whose keys, all of PLANT_OVERRIDE_KEYS, replace the shared ones for the plant only."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"cannot read plant override file {path}: {error}") from error
    if isinstance(document, Mapping) and isinstance(document.get("/**"), Mapping):
        document = document["/**"].get("ros__parameters")
    if not isinstance(document, Mapping) or not document:
        raise ParameterError(f"{path}: a plant override file holds a mapping of parameters, "
                             "e.g. 'drone: {mass: 1.65}'")
    overrides = flatten(document)
    check_plant_overrides(overrides, str(path))
    return overrides


def check_plant_overrides(overrides: Mapping[str, Any], source: str = "plant override") -> None:
    """ParameterError unless every key is a shared parameter (an unknown one is named with the closest known
    one) that may be overridden for the plant (PLANT_OVERRIDE_KEYS)."""
    refuse_unknown_keys(overrides, PARAMETER_SCHEMA, f"shared parameters of {source}")
    refused = sorted(set(overrides) - set(PLANT_OVERRIDE_KEYS))
    if refused:
        named = ", ".join(f"{name} (controller parameters (the plant keeps the shared ones))" for name in refused)
        raise ParameterError(f"{source}: {named} cannot be overridden for the plant; accepted keys: "
                             f"{', '.join(PLANT_OVERRIDE_KEYS)}")


def plant_parameters(shared: RobotParameters, overrides: Mapping[str, Any] | None) -> RobotParameters:
    """The plant's parameters: `shared` with the override's keys replaced (`shared` itself without an override)."""
    if not overrides:
        return shared
    check_plant_overrides(overrides)
    flat = shared.to_flat()
    flat.update(overrides)
    return RobotParameters.from_flat(flat)


def load_shared_parameters(path: str | Path) -> dict[str, Any]:
    """The `/**` block of a ROS 2 parameter file, flattened to dotted names."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"cannot read parameter file {path}: {error}") from error
    try:
        block = document["/**"]["ros__parameters"]
    except (TypeError, KeyError) as error:
        raise ParameterError(f"{path}: no '/**: ros__parameters:' block") from error
    return flatten(block)


def load_parameter_overlay(path: str | Path) -> dict[str, Any]:
    """The keys of a partial parameter file (e.g. config/paper_controller.yaml), unknown ones refused; their values
    are checked once laid over a whole file (`RobotParameters.from_yaml`)."""
    overlay = load_shared_parameters(path)
    refuse_unknown_keys(overlay, PARAMETER_SCHEMA, f"parameter file {path}")
    return overlay
