"""The control laws and what they estimate, without ROS: `passive_controller` (eqs. 24-33), `thrust_mapping`
(eqs. 27-31), `attitude_controller` (eqs. 34-41), `disturbance_observer`, `measurement_clock`, `state_estimator`,
`mission_supervisor`."""
