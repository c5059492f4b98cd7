"""The controllers' ROS nodes, thin adapters over `controllers`: `passive_controller_node`,
`attitude_controller_node`, `composed_controllers` (several in one process), `state_estimator_node`."""
