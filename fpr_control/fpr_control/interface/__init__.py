"""What every node of the suite shares: `ros_interface` (messages, QoS, parameters as ROS declares them),
`lockstep` (which messages are in sequence), `step_log` (blocks of per-step rows), `state_limits` (a plausible
state), `frames` (ENU/NED, FLU/FRD), `scene_messages` (TF, paths), `wrench_messages` (a WrenchStamped at the
tool frame)."""
