# Full state of the flying parallel robot (18 generalised coordinates).
#
# Frames: world = ENU, z up (REP-103), gravity [0, 0, -9.81] m/s^2.
# Angles are Bryant angles with R = Rx(phi) @ Ry(theta) @ Rz(psi), in rad.
#
# Coordinate order of q (and q_dot):
#   index  0..2  : x, y, z             platform centroid position in world [m]
#   index  3..5  : phi_p, theta_p, psi_p  platform orientation [rad]
#   index  6..8  : q1, q2, q3          leg revolute joint angles [rad]
#                                      (q_i = 0: leg in the platform plane, radially
#                                       outward; negative q_i puts the drone above)
#   index  9..11 : phi1, theta1, psi1  drone 1 absolute orientation (w.r.t. world) [rad]
#   index 12..14 : phi2, theta2, psi2  drone 2 absolute orientation [rad]
#   index 15..17 : phi3, theta3, psi3  drone 3 absolute orientation [rad]
# q[:9] are the passive-architecture coordinates q_p.
#
# /fpr/state (measured) goes out every step: it opens the critical path state -> setpoints ->
# commands. /fpr/state_truth (ground truth) is telemetry, every `truth_every_steps` steps of the
# simulator (default 10) and always at its last step; a recorder that wants every step reads
# /fpr/plant_log (fpr_msgs/PlantLog: the truth of every step, a block of steps per message).

# stamp = simulation (or measurement) time; frame_id = world frame name (e.g. "world")
std_msgs/Header header

# lockstep step counter k of the simulator (0 at reset)
uint64 step

# generalised coordinates, order above [m, rad]
float64[18] q

# time derivatives of q, same order [m/s, rad/s]
float64[18] q_dot
