# How far the MAVLink bridge's setpoint stream has come, in a lockstep PX4 SITL stack (docs/px4.md,
# "One clock"): published by the bridge when it changes, read by the HIL physics (px4_simulator),
# which integrates past a state only once that state's setpoint has reached every PX4.

# stamp = the bridge's clock (the simulator's) when the report was made
std_msgs/Header header

# false: no vehicle forwards commands (no command yet, failsafe, emergency stop): nothing to wait for
bool forwarding

# the state step answered by the last command sent to every forwarding vehicle
uint64 step

# every state stamped before this has had its setpoint sent to every forwarding vehicle (the next
# setpoint tick); 0 while a forwarding vehicle has been sent nothing
builtin_interfaces/Time clear_until
