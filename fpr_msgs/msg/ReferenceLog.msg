# The passive reference of every step over a block of consecutive steps (PassiveReference, batched).
#
# Published by the passive controller on /fpr/reference_log once per `reference_log_steps` steps
# (0, the default: not at all; fpr-launch --record asks for 10), and with the rows it holds when
# a new sequence of states starts (a reset). Row i is step first_step + i; arrays are row-major,
# `count` rows of the 9 passive coordinates [x, y, z, phi_p, theta_p, psi_p, q1, q2, q3]
# (world = ENU z up; angles R = Rx Ry Rz).

# stamp = time of the last row's step; frame_id = world frame name
std_msgs/Header header

# the step of row 0, and the number of rows
uint64 first_step
uint32 count

# desired position, velocity, acceleration: count x 9 each [m, rad; m/s, rad/s; m/s^2, rad/s^2]
float64[] q_p
float64[] q_p_dot
float64[] q_p_ddot
