# Reference trajectory sample of the passive architecture (9 coordinates).
#
# Coordinate order of q_p: [x, y, z, phi_p, theta_p, psi_p, q1, q2, q3]
#   x, y, z: platform centroid in the world (ENU, z up) [m]
#   phi_p, theta_p, psi_p: platform Bryant angles, R = Rx Ry Rz [rad]
#   q1, q2, q3: leg joint angles [rad]
#
# Published by the passive controller every `reference_every_steps` steps (default 10); a recorder
# that evaluates tracking errors reads every step from /fpr/reference_log (fpr_msgs/ReferenceLog).

# stamp = time at which this reference applies; frame_id = world frame name
std_msgs/Header header

# the state step k this reference belongs to
uint64 step

# desired position [m, rad]
float64[9] q_p

# desired velocity [m/s, rad/s]
float64[9] q_p_dot

# desired acceleration [m/s^2, rad/s^2]
float64[9] q_p_ddot
