# fpr_sim as the physics of three PX4 SITL instances (PX4's simulator MAVLink API): the one place
# for the rotor, sensor and link parameters of the PX4-in-the-loop mode (fpr_sim.px4.hil_config loads
# it; every key is required, an unknown key is refused naming the closest known one).
# SI units unless a key says otherwise; angles in radians. Read by px4_simulator and fpr-launch --px4.
px4_sitl:
  rotor:
    # PX4 quad-X (CA_AIRFRAME 0, rotors numbered as PX4's 4001_gz_x500 / 10016_none_iris):
    # rotor 0 front-right CCW, 1 rear-left CCW, 2 front-left CW, 3 rear-right CW, at
    # (+-arm_length / sqrt 2, +-arm_length / sqrt 2) in FRD. On the PX4 side set CA_ROTORn_PX/PY to
    # these positions and CA_ROTORn_KM to +-drag_torque_coefficient (README, "Flying PX4").
    arm_length: 0.25              # centre of mass to each rotor axis (m)
    max_rotor_thrust: 15.0        # thrust of one rotor at normalised output 1 (N); 4 x 15 = drone.max_thrust
    thrust_curve: 0.0             # PX4 THR_MDL_FAC: thrust / max = (1 - f) u + f u^2 (0: linear, PX4's default)
    drag_torque_coefficient: 0.05 # reaction torque / thrust of a rotor (m), PX4's CA_ROTORn_KM
    motor_time_constant: 0.02     # first-order lag of each rotor's thrust (s)
  sensors:
    seed: 0                       # noise generator seed (numpy PCG64)
    imu_rate_hz: 250.0            # HIL_SENSOR accel + gyro (PX4 ROMFS px4-rc.simulator: IMU_INTEG_RATE 250)
    mag_rate_hz: 50.0             # HIL_SENSOR mag field (PX4's sensor_mag_sim: 50 Hz)
    baro_rate_hz: 20.0            # HIL_SENSOR pressure fields (PX4's sensor_baro_sim: 20 Hz)
    gps_rate_hz: 10.0             # HIL_GPS (PX4's sensor_gps_sim: 8 Hz; 10 Hz divides the IMU rate)
    state_rate_hz: 50.0           # HIL_STATE_QUATERNION ground truth (0: not sent)
    accel_noise: 0.02             # standard deviation per axis (m/s^2)
    gyro_noise: 0.002             # (rad/s)
    mag_noise: 0.002              # (gauss)
    baro_noise: 1.0               # (Pa; PX4's sensor_baro_sim: 1 Pa RMS)
    gps_position_noise: 0.02      # per axis (m)
    gps_velocity_noise: 0.02      # per axis (m/s)
    # Earth's field at the home point (WMM near Zurich: 0.48 gauss, 63 deg down, 3 deg east).
    mag_strength: 0.48            # (gauss)
    mag_inclination: 1.0996       # positive down (rad)
    mag_declination: 0.0524       # positive east of north (rad)
  home:                           # geodetic origin of the world frame (PX4 SITL's default home)
    latitude_deg: 47.397742
    longitude_deg: 8.545594
    altitude_m: 488.0             # above mean sea level (m)
  link:
    base_port: 4560               # instance i listens on TCP base_port + i (PX4 connects to it)
    connect_timeout_s: 60.0       # wait this long for each PX4 to connect
    answer_timeout_s: 2.0         # a PX4 that has not answered a HIL_SENSOR in this long is reported dead
    late_after_s: 0.05            # an answer slower than this counts as late (reported in the share of late steps)
    bridge_timeout_s: 2.0         # wait this long (wall) for the bridge's setpoints of a step, then go on without it
  # PX4 parameters that fpr-launch --px4 --px4-bin (and fpr-demo --px4) set on the instances it starts
  # (as PX4_PARAM_<NAME>, which PX4's rcS applies before the airframe's defaults); with PX4 instances
  # you start yourself, set them in each pxh> shell. The rotor geometry and thrust curve (CA_ROTOR*,
  # THR_MDL_FAC) come from the rotor block, and COM_RC_IN_MODE is 4 (no RC) unless set here.
  px4_parameters:
    # Roll and pitch attitude gains at PX4's maximum: the robot's tracking error follows the drones'
    # attitude lag (1 / gain); PX4's default 4 (main of August 2025) lags 0.25 s and gave up to 4 times
    # the errors on mission_short (README, Flying PX4, step 8). MC_YAW_P 5 (default 2.8) changed nothing.
    MC_ROLL_P: 12.0
    MC_PITCH_P: 12.0
