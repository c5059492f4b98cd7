# fpr parameter file (ROS 2 format). The `/**` block is shared by every node and by the
# in-process tools (fpr_control.common.parameters.RobotParameters.from_yaml); every key is required.
# Defaults: the paper's Table I and section V. SI units, angles in radians.
/**:
  ros__parameters:
    geometry:
      platform_radius: 0.1        # l_r, O_p to each revolute joint R_i (m)
      drone_count: 3              # N legs and quadrotors, 3 to 8 (the ROS nodes take 3 only for now)
      # attachment_angles: [0.0, 2.0943951023931953, -2.0943951023931953]  # optional, one per drone (rad);
      #                              absent: evenly spaced, 2 pi (i - 1) / N wrapped into (-pi, pi]
      leg_length: 0.8             # l_leg, R_i to the drone centre O_i (m)
    platform:
      mass: 1.0                   # kg
      inertia: [0.03, 0.03, 0.05] # diag, F_p at the centroid (kg m^2)
    leg:
      mass: 0.6                   # kg, centre of mass at mid-leg
      inertia: [1.0e-5, 0.01, 0.01] # diag, leg frame (x along the leg) (kg m^2)
    drone:
      mass: 1.5                   # kg
      inertia: [0.015, 0.015, 0.03] # diag, drone frame (kg m^2)
      joint_offset: [0.0, 0.0, 0.0] # plant only: centre of mass minus joint centre, drone frame (m)
      mass_scale: [1.0, 1.0, 1.0] # plant only: per drone, true mass / drone.mass
      inertia_scale: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0] # plant only: per drone, true / drone.inertia
      joint_offset_per_drone: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0] # plant only: per drone, + joint_offset (m)
      max_thrust: 60.0            # largest u1 (N)
      min_thrust_z: 1.0           # smallest accepted upward component of t_i^d (N)
    environment:
      gravity: 9.81               # m/s^2, along -z
    control:
      kp: 4.0                     # eq. (33)
      kd: 4.0                     # eq. (33)
      smc_lambda: 15.0            # eq. (36)
      smc_ks: 10.0                # eq. (37)
      smc_eps: 1.0                # eq. (41)
      rate_hz: 1000.0             # control and integration rate (Hz)
      yaw_reference: 0.0          # desired absolute yaw of every drone (rad)
      singularity_threshold: 0.01 # smallest accepted |det A| (eqs. 8-9) along a mission and in flight
      joint_limit: 1.5707963267948966 # largest accepted |q_i| (rad)
      drag_model: [0.0, 0.0, 0.0] # what the controller believes of the drag A (kg/s); 0: unknown, as in the paper
      joint_offset_model: [0.0, 0.0, 0.0] # the estimator's belief of drone.joint_offset (m); 0 as in the paper
      feedback_smoothing_s: 0.08  # delay of the low-pass on the feedback part of t_i^d (s); 0: none
      observer_gain: 10.0         # passive disturbance observer bandwidth (1/s); 0: off (the paper)
      observer_limit: 20.0        # bound on each component of its estimate (m/s^2 or rad/s^2)
      attitude_observer_gain: 80.0  # attitude disturbance observer bandwidth (1/s); 0: off (the paper)
      attitude_observer_limit: 200.0 # bound on each component of its estimate (rad/s^2)
      believed_latency_s: 0.0     # the platform and legs measurement's age the controllers predict over (s)
      believed_drone_latency_s: 0.0 # the drones' measurement's age the attitude controllers predict over (s)
      believed_rotor_time_constant_s: 0.0 # the rotors' lag the controllers believe in (s); 0: none
      drag_identification_memory_s: 0.0 # online drag identification's memory (s); 0: off
      drag_identification_filter_s: 0.02 # its low-pass on the force residual and the velocities (s)
      drag_identification_excitation: 0.05 # velocity std (m/s) below which an axis's coefficient is held
      drag_identification_range: [0.0, 5.0] # every identified coefficient projected onto it (kg/s)
    disturbance:
      drag: [1.0, 1.0, 1.0]       # diag of A in eq. (42), drone frame (kg/s)
      noise_amplitude: 0.01       # uniform white noise half-width on coordinates (m or rad)
      rate_noise_amplitude: 0.01  # uniform white noise half-width on rates (m/s or rad/s)
    tool:                         # a tool on the platform (docs/interaction.md); none by default
      geometry: none              # none, sphere or peg
      tip_position: [0.0, 0.0, 0.0] # tool frame origin in F_p: sphere centre or peg end-face centre (m)
      tip_orientation: [0.0, 0.0, 0.0] # Bryant angles of the tool frame in F_p; z_t points out of the tip (rad)
      radius: 0.0                 # sphere or peg radius (m)
      length: 0.0                 # peg length along -z_t (m)
      mass: 0.0                   # kg, added to the platform's; 0: nothing added
      center_of_mass: [0.0, 0.0, 0.0] # F_p (m)
      inertia: [0.0, 0.0, 0.0]    # diag, F_p at its centre of mass (kg m^2)
    scene:
      offset: [0.0, 0.0, 0.0]     # translation of the scene the tool touches (m); a plant override moves it
    interaction:                  # interaction control, in a mission's contact phases (docs/interaction.md)
      bias_time_constant_s: 2.0   # slow model-error estimate of the tool wrench estimate, frozen in contact (s)
      force_damping: 8.0          # damping of the tool along a force-controlled direction (1/s)
      force_integral_gain: 2.0    # integral of the force error along it, once in contact (1/s)
      estimate_smoothing_s: 0.1   # low-pass of the contact wrench estimate reported and integrated (s); 0: none
      admittance_frequency: 4.0   # admittance of a contact phase's motion axes that give a stiffness (rad/s)
      contact_threshold: 1.5      # estimated contact force that means contact (N)
      max_force: 20.0             # largest accepted estimated contact force (N)
    # The true world of a real robot, the plant's only (docs/robustness.md); every one off by default.
    actuator:
      time_constant: [0.0, 0.0, 0.0] # per drone, lag of thrust and torques (s); 0: none
      thrust_gain: [1.0, 1.0, 1.0] # per drone, delivered / commanded thrust
      torque_gain: [1.0, 1.0, 1.0] # per drone, delivered / commanded torques
      max_thrust: [0.0, 0.0, 0.0]  # per drone, the rotors' own thrust limit (N); 0: none
    sensing:
      latency_s: 0.0              # age of the platform and legs measurement (s)
      rate_hz: 0.0                # its rate (Hz), held between frames; 0: every control step
      drone_latency_s: 0.0        # age of the drones' attitudes and rates (s)
      drone_rate_hz: 0.0          # their rate (Hz); 0: every control step
      drop_probability: 0.0       # a frame lost (the last one held)
      outlier_probability: 0.0    # a frame an outlier
      outlier_size: 0.0           # its offset on each coordinate, random sign (m or rad)
    wind:
      velocity: [0.0, 0.0, 0.0]   # steady wind, world frame (m/s), through the drag
      turbulence_intensity: [0.0, 0.0, 0.0] # Dryden sigma_u, sigma_v, sigma_w (m/s); 0: none
      turbulence_length: [23.05, 23.05, 3.048] # Dryden L_u, L_v, L_w (m): MIL-F-8785C at 10 ft
