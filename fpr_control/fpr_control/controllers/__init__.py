"""The control laws and what they estimate, without ROS: `passive_controller` (eqs. 24-33), `thrust_mapping`
(eqs. 27-31), `attitude_controller` (eqs. 34-41), `disturbance_observer`, `drag_identification` (each drone's drag
learnt in flight), `measurement_clock`, `state_estimator`, `mission_supervisor`; interaction (docs/interaction.md):
`contact_wrench_estimate` (the tool wrench felt without a sensor), `interaction_control` (force and admittance at the
tool), `contact_mission` (a mission's contact phases and their check), `contact_monitor` (lost, unexpected and
excessive contact)."""
