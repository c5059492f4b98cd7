# The tolerances of a carefully built real robot, for `fpr-robustness --monte-carlo N` (docs/robustness.md,
# "A Monte-Carlo certificate"; the format: docs/batch_runs.md). relative, plus_minus and norm are about the
# values of the --params file the controllers run; uniform, choice and a bare value are absolute.
tolerance:
  # bodies weighed to 10 %, inertias (CAD) to 30 %, per component
  platform.mass: {relative: 0.10}
  leg.mass: {relative: 0.10}
  drone.mass: {relative: 0.10}
  platform.inertia: {relative: 0.30}
  leg.inertia: {relative: 0.30}
  drone.inertia: {relative: 0.30}
  # geometry measured to 5 mm
  geometry.platform_radius: {plus_minus: 0.005}
  geometry.leg_length: {plus_minus: 0.005}
  # the spherical joint up to 1 cm from the drone's centre of mass, in any direction; the plant has one offset
  # for the three drones (drone.joint_offset), so the draw moves all three alike
  drone.joint_offset: {norm: [0.0, 0.01]}
  # rotors: time constant 20-40 ms and thrust coefficient to 5 %, per drone
  actuator.time_constant: {uniform: [0.02, 0.04]}
  actuator.thrust_gain: {relative: 0.05}
  # motion capture of the platform and legs at 120 Hz; up to 10 ms of latency on both measurements
  sensing.rate_hz: 120.0
  sensing.latency_s: {uniform: [0.0, 0.01]}
  sensing.drone_latency_s: {uniform: [0.0, 0.01]}
  # a 2 m/s horizontal wind from any direction with MIL-HDBK-1797's low-altitude Dryden turbulence at 10 ft
  # (sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4; fpr_sim/config/sweep_true_world.yaml)
  wind.velocity: {norm: 2.0, axes: [0, 1]}
  wind.turbulence_intensity: [0.39, 0.39, 0.2]
