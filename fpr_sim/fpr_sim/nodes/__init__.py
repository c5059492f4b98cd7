"""The simulator's ROS nodes: `simulator_node`, `px4_sim_node` (PX4 SITL as the plant's actuators) and
`viewer_node`."""
