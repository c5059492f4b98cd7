# Input of one drone: collective thrust and body torques (output of the
# sliding-mode attitude controller, input of the plant / MAVLink bridge).
#
# Frames: drone body frame = FLU (x forward, y left, z up). Angles: absolute
# Bryant angles, R = Rx(phi) @ Ry(theta) @ Rz(psi) [rad], world = ENU z up.

# stamp = time of the state this command answers; frame_id = drone body frame name
std_msgs/Header header

# the state step k this command answers (lockstep)
uint64 step

# which drone: 1, 2 or 3
uint8 drone_index

# collective thrust u1 >= 0 along the drone's own +z axis [N]
float64 thrust

# body torques [u2, u3, u4] in the drone frame [N m]
geometry_msgs/Vector3 torque

# the setpoint's desired absolute angles [phi, theta, psi], forwarded for the
# MAVLink bridge (SET_ATTITUDE_TARGET) [rad]
float64[3] eta_desired

# the setpoint's desired angle rates [rad/s]
float64[3] eta_dot_desired

# true when thrust or torques were clipped to the actuator limits
bool saturated
