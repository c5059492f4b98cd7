# The tolerances of a carefully built real robot, for `fpr-robustness --monte-carlo N` (docs/robustness.md,
# "A Monte-Carlo certificate"; the format: docs/batch_runs.md). relative, plus_minus and norm are about the
# values of the --params file the controllers run; uniform, choice and a bare value are absolute.
tolerance:
  # bodies weighed to 10 %, inertias (CAD) to 30 %, per component
  platform.mass: {relative: 0.10}
  leg.mass: {relative: 0.10}
  drone.mass_scale: {relative: 0.10}   # each drone its own (per drone, about the shared drone.mass)
  platform.inertia: {relative: 0.30}
  leg.inertia: {relative: 0.30}
  drone.inertia_scale: {relative: 0.30}   # each drone and component its own
  # geometry measured to 5 mm
  geometry.platform_radius: {plus_minus: 0.005}
  geometry.leg_length: {plus_minus: 0.005}
  # each drone's spherical joint up to 1 cm from its centre of mass, in any direction (one vector per drone)
  drone.joint_offset_per_drone: {norm: [0.0, 0.01], block: 3}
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
