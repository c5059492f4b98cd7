"""The paper's maths, without ROS: `rotations`, `kinematics` (leg tips, det A), `reduced_model` (eq. 22),
`drone_attitude` (eq. 21), `pinocchio_bridge` (the compiled model calls), `trajectory` (missions),
`singularity_map` (fpr-singularity-map, Fig. 4), `tool_jacobian` (the tool frame's Jacobian and wrench map)."""
