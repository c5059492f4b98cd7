"""The simulator's ROS nodes: `simulator_node`, `px4_sim_node` (PX4 SITL as the plant's actuators),
`viewer_node`, and `step_timing` (their timing statistics)."""
