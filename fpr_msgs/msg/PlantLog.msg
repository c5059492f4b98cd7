# Every step of the plant over a block of consecutive steps: the ground truth and the inputs integrated from it.
#
# Published by the simulator on /fpr/plant_log once per `plant_log_steps` steps (0, the default:
# not at all; fpr-launch --record asks for 10), and with the rows it holds at a reset and when it
# holds at max_steps. One message per block instead of one per step: a recorder that evaluates a
# run gets every step at a tenth of the message rate (the per-step /fpr/state_truth stays at its
# telemetry rate). Row i is step first_step + i; arrays are row-major, `count` rows.
#
# Coordinate order of q and q_dot: that of RobotState (x, y, z, phi_p, theta_p, psi_p, q1..q3,
# then the three drones' Bryant angles, R = Rx Ry Rz; world = ENU z up) [m, rad, m/s, rad/s].

# stamp = simulation time of the last row's step; frame_id = world frame name
std_msgs/Header header

# the step of row 0, and the number of rows
uint64 first_step
uint32 count

# ground truth at each step: count x 18 each
float64[] q
float64[] q_dot

# the commands the plant integrated from that step (those answering it), drones 1..3:
# thrust count x 3 [N]; torque count x 9, [u2, u3, u4] per drone in its body frame (FLU) [N m];
# eta_desired count x 9, the desired Bryant angles the attitude controllers answered [rad]
float64[] thrust
float64[] torque
float64[] eta_desired

# ground truth: the tool-scene contact wrench of the step integrated from that step, count x 6: force [N], then
# torque about the tool frame's origin [N m], world axes (fpr_sim Plant.contact_wrench; the in-process
# RunRecord.contact_wrench). Empty when the plant cannot touch anything (no tool, or an empty scene).
float64[] contact_wrench
