# Health and progress of the passive-architecture controller / mission.
#
# Passive coordinate order: [x, y, z, phi_p, theta_p, psi_p, q1, q2, q3]
# (world = ENU z up; angles R = Rx Ry Rz) [m, rad].

# stamp = time of the state this status refers to
std_msgs/Header header

# the state step k this status refers to
uint64 step

# mission state machine state, e.g. "idle", "running", "done", "aborted"
string mission_state

# time since the mission started [s]
float64 mission_time

# singularity measure of the current configuration [dimensionless]
float64 singularity_margin

# per drone (1..3): thrust demand clipped
bool[3] thrust_saturated

# tracking error, measured minus desired, passive coordinates [m, rad]
float64[9] tracking_error

# the passive disturbance observer's estimate d of the accelerations the model of eq. (22) misses,
# passive coordinates (control.observer_gain; zeros when off) [m/s^2, rad/s^2]
float64[9] disturbance_estimate

# some component of that estimate at its bound (control.observer_limit): the world is far from the model
bool disturbance_clamped
