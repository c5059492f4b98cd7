"""fpr_control: the controllers' side of the flying parallel robot, and the pieces every fpr package shares.

- the paper's maths: `rotations`, `kinematics` (leg tips, det A), `reduced_model` (eq. 22),
  `drone_attitude` (eq. 21), `trajectory` (missions), `singularity_map` (fpr-singularity-map);
- the controllers: `passive_controller` (eqs. 24-33), `thrust_mapping` (eqs. 27-31),
  `attitude_controller` (eqs. 34-41), `disturbance_observer`, `measurement_clock`, `state_estimator`,
  `mission_supervisor`;
- the loop's bookkeeping: `lockstep`, `state_limits`, `step_log`;
- shared pieces: `parameters` and `parameter_spec` (the one schema and its checks), `compiled` (numba),
  `pinocchio_bridge`, `frames`, `scene_messages`, `cli_types`, `config_files`, `ros_interface`;
- ROS nodes: `passive_controller_node`, `attitude_controller_node`, `composed_controllers`,
  `state_estimator_node`.
Conventions: docs/conventions.md.
"""
