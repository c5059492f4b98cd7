# Link state of one PX4 vehicle as seen by the MAVLink bridge.

# stamp = time of this report (bridge clock)
std_msgs/Header header

# which drone: 1, 2 or 3
uint8 drone_index

# MAVLink system id of the vehicle
uint8 system_id

# a heartbeat arrived recently enough
bool connected

# vehicle reports armed
bool armed

# vehicle is in offboard mode
bool offboard

# PX4 flight mode name as decoded from the heartbeat (e.g. "OFFBOARD", "POSCTL")
string flight_mode

# time since the last heartbeat [s]
float64 heartbeat_age

# bridge / vehicle failsafe state, e.g. "none", "link_lost", "rc_lost"
string failsafe_state

# measured rate of setpoints sent to the vehicle [Hz]
float64 setpoint_rate
