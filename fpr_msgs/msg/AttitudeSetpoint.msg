# Output of the passive-architecture controller for one drone: the desired thrust
# vector and the attitude reference that realises it, with the drone's measured
# angles and rates of the same state (the one input of the attitude controller:
# it needs nothing else, so on the 1 kHz critical path state -> setpoint -> command
# each attitude controller wakes once per step).
#
# Frames: world = ENU, z up. Angles: absolute Bryant angles,
# R = Rx(phi) @ Ry(theta) @ Rz(psi) [rad].

# stamp = time of the state this setpoint answers; frame_id = world frame name
std_msgs/Header header

# the state step k this setpoint answers (lockstep)
uint64 step

# which drone: 1, 2 or 3
uint8 drone_index

# desired thrust vector t_i^d in the world frame [N]
geometry_msgs/Vector3 thrust_world

# desired absolute angles [phi, theta, psi] [rad]
float64[3] eta

# first time derivative of the desired angles [rad/s]
float64[3] eta_dot

# second time derivative of the desired angles [rad/s^2]
float64[3] eta_ddot

# the drone's measured absolute angles [phi, theta, psi] in the state of `step`
# (RobotState q[9 + 3 (i - 1) : 12 + 3 (i - 1)]) [rad]
float64[3] measured_eta

# their time derivatives in that state [rad/s]
float64[3] measured_eta_dot

# true when the thrust demand was clipped (limits of u1 or tilt)
bool saturated

# singularity measure of the current configuration (larger = farther from a
# singularity; <= 0 means singular) [dimensionless]
float64 singularity_margin
