# State of one quadrotor of the flying parallel robot.
#
# From the simulator: telemetry, published every `telemetry_every_steps` steps (default 10, i.e.
# 100 Hz), not on the critical path (the attitude controller reads the measured angles from its
# AttitudeSetpoint). From the MAVLink bridge: the vehicle's own estimate, at its stream rate.
#
# Frames: world = ENU, z up; drone body frame = FLU (x forward, y left, z up).
# Angles: absolute Bryant angles (w.r.t. the world, not the leg),
# R = Rx(phi) @ Ry(theta) @ Rz(psi); a body vector v maps to the world as R @ v.

# stamp = simulation (or measurement) time; frame_id = world frame name
std_msgs/Header header

# lockstep step counter k this state belongs to
uint64 step

# which drone: 1, 2 or 3
uint8 drone_index

# drone centre of mass = leg tip O_i, in the world frame [m]
geometry_msgs/Point position

# linear velocity of the drone centre, in the world frame [m/s]
geometry_msgs/Vector3 velocity

# absolute orientation angles [phi, theta, psi] [rad]
float64[3] eta

# time derivative of eta [rad/s] (body rate omega = T(eta) @ eta_dot)
float64[3] eta_dot
