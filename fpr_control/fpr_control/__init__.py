"""fpr_control: the controllers' side of the flying parallel robot, and the pieces every fpr package shares.

Its subpackages, each importing only from those above it in this list:
- `common`: the one parameter schema (`parameters`, `parameter_spec`), the shipped files (`config_files`),
  the numba decorator of every kernel (`compiled`), the command lines' argument checks (`cli_types`);
- `maths`: the paper's maths (`rotations`, `kinematics`, `reduced_model` eq. 22, `drone_attitude` eq. 21,
  `pinocchio_bridge`, `trajectory`, `singularity_map`);
- `controllers`: the control laws and their estimators (`passive_controller` eqs. 24-33, `thrust_mapping`
  eqs. 27-31, `attitude_controller` eqs. 34-41, `disturbance_observer`, `measurement_clock`,
  `state_estimator`, `mission_supervisor`);
- `interface`: what every node of the suite shares (`ros_interface`, `lockstep`, `step_log`, `state_limits`,
  `frames`, `scene_messages`);
- `nodes`: the controllers' ROS nodes (`passive_controller_node`, `attitude_controller_node`,
  `composed_controllers`, `state_estimator_node`).
Its `config/` folder ships the robot's parameters and missions. Conventions: docs/conventions.md.
"""
