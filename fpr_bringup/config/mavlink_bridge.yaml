# Parameters of the MAVLink bridge node (fpr_bringup mavlink_bridge / fpr-mavlink-bridge), ROS 2 format.
# Every key is one entry of the schema in fpr_bringup/fpr_bringup/mavlink/parameters.py (same name; `fpr-mavlink-bridge
# --help` lists them with their ranges). PX4 set-up, SITL and real vehicles: docs/px4.md.
#
#   install/fpr_bringup/lib/fpr_bringup/mavlink_bridge --ros-args \
#       --params-file install/fpr_bringup/share/fpr_bringup/config/mavlink_bridge.yaml
#
# Defaults fit three PX4 SITL instances on this machine (PX4 ROMFS init.d-posix/px4-rc.mavlink):
# instance i (px4 -i i) has MAV_SYS_ID = i + 1 and an "onboard" MAVLink link on local UDP port
# 14580 + i that sends to remote port 14540 + i, so the bridge listens on 14540 + i ("udpin").
# Every key is read-only at run time; a missing or implausible value makes the node refuse to start
# (exit 2, one line naming the key and its accepted range). SI units, angles in radians.
/**:
  ros__parameters:
    vehicle_count: 3                  # drones 1..vehicle_count (topics /droneN/...)

    # --- setpoint stream ---------------------------------------------------------------------
    setpoint_rate_hz: 50.0            # SET_ATTITUDE_TARGET per vehicle (5..250 Hz; PX4 needs > 2 Hz)
    setpoint_mode: attitude           # attitude (type_mask 7: attitude + thrust) or attitude_rates
                                      # (type_mask 3: + the world-z yaw rate of T(eta_d) @ eta_dot_d; PX4
                                      # takes no roll/pitch rate beside an attitude, see mavlink/setpoints.py)
    max_tilt_rad: 1.0                 # reject commands whose thrust axis tilts more than this
    max_body_rate_rad_s: 8.0          # attitude_rates: reject larger feedforward rates
    implausible_thrust_normalised: 2.0  # reject thrusts above this fraction of full throttle

    # --- link ----------------------------------------------------------------------------------
    heartbeat_rate_hz: 1.0            # the bridge's own HEARTBEAT (MAVLink: at least 1 Hz)
    link_timeout_s: 3.0               # no HEARTBEAT for this long = link lost
    arm_max_heartbeat_age_s: 1.5      # arm only on a fresh link (PX4 beats at 1 Hz)
    sim_clock_backstop_s: 3.0         # use_sim_time: heartbeats this many wall s after /clock stopped = a vehicle
                                      # on a clock of its own: time everything on the wall clock (docs/px4.md)
    source_system: 245                # the bridge's own MAVLink ids (not a vehicle's)
    source_component: 191             # MAV_COMP_ID_ONBOARD_COMPUTER
    configure_streams: true           # ask PX4 (SET_MESSAGE_INTERVAL) for the used streams only, stop the rest
    telemetry_stream_rate_hz: 50.0    # ATTITUDE_QUATERNION and LOCAL_POSITION_NED rate asked for

    # --- commands ------------------------------------------------------------------------------
    ack_timeout_s: 1.0                # per COMMAND_LONG attempt (vehicle commands and stream requests)
    command_attempts: 3               # attempts before a command times out (a stream request is given up)
    stream_before_offboard_s: 1.2     # PX4 enables offboard after > 1 s of setpoints

    # --- failsafe (commands from ROS stale) ----------------------------------------------------
    command_stale_ms: 200.0           # stop forwarding after this, stream a level hover setpoint ...
    failsafe_hover_s: 2.0             # ... for this long, then ask the vehicle to ...
    failsafe_action: land             # ... land (NAV_LAND) or hold (AUTO_LOITER)

    # --- node ----------------------------------------------------------------------------------
    telemetry_rate_hz: 50.0           # highest rate of /droneN/telemetry/* (new samples only)
    status_rate_hz: 5.0               # /droneN/link_status (changes also go out at once)
    diagnostics_period_s: 1.0
    frame_id: world

    # MAVLink 2 signing: a file with the 32-byte key (64 hex digits or 32 raw bytes), used for every
    # vehicle without a signing_key_file of its own. '' = signing off. With a key, unsigned and
    # wrongly signed packets from the vehicle are dropped (and counted on /diagnostics). Keys are
    # read from files only (parameters are readable by every node on the graph).
    signing_key_file: ''

    # --- vehicles --------------------------------------------------------------------------------
    # thrust_model converts the attitude controller's collective thrust u1 [N] to PX4's normalised
    # SET_ATTITUDE_TARGET.thrust (0..1). It is REQUIRED (no default in the code):
    #   model: max_thrust   max_thrust_N   = collective thrust at full throttle (thrust = u1 / max_thrust_N)
    #   model: hover        hover_throttle = PX4 MPC_THR_HOVER, mass_kg = mass lifted at that throttle
    #                       (thrust = hover_throttle * u1 / (mass_kg * 9.81))
    # SITL values below: PX4's gz_x500 airframe (4001_gz_x500) sets MPC_THR_HOVER 0.60; PX4's SIH
    # quadrotor (10040_sihsim_quadx) was measured to hover at 0.49: set hover_throttle 0.49 there. mass_kg is
    # the mass one FPR drone carries in the suite's model (drone 1.5 kg + leg 0.6 kg + a third of the
    # 1 kg platform = 2.433 kg), so the robot's hover thrust (~23.9 N per drone) maps to the x500's
    # hover throttle. ON A REAL VEHICLE, IDENTIFY AND SET THESE FOR THE ASSEMBLED ROBOT.
    vehicle1:
      connection: udpin:127.0.0.1:14540   # PX4 SITL instance 0 (px4 -i 0)
      system_id: 1
      component_id: 1
      signing_key_file: ''                # '' = the global signing_key_file
      thrust_model:
        model: hover
        hover_throttle: 0.60
        mass_kg: 2.433
    vehicle2:
      connection: udpin:127.0.0.1:14541   # PX4 SITL instance 1 (px4 -i 1)
      system_id: 2
      component_id: 1
      signing_key_file: ''
      thrust_model:
        model: hover
        hover_throttle: 0.60
        mass_kg: 2.433
    vehicle3:
      connection: udpin:127.0.0.1:14542   # PX4 SITL instance 2 (px4 -i 2)
      system_id: 3
      component_id: 1
      signing_key_file: ''
      thrust_model:
        model: hover
        hover_throttle: 0.60
        mass_kg: 2.433
    # Optional per vehicle: failsafe_hover_force_N (thrust of the failsafe's hover setpoint; unset =
    # the vertical part of the last valid command's thrust).
