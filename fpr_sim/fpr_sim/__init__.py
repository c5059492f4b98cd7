"""fpr_sim: the true world of the flying parallel robot and the tools that run it.

- the plant: `plant` (the full 18-DoF Pinocchio model, built apart from the controllers' model) and its
  compiled step `plant_step`, `noise` (the measurement noise);
- the in-process loop and its reports: `closed_loop`, `paper_sim` (fpr-paper-sim), `report`;
- batch runs: `sweep`, `sweep_table`, `ray_runner` (fpr-sweep), `tune` (fpr-tune), `robustness`
  (fpr-robustness, a preset over the sweep);
- PX4 in the loop: `hil_config`, `hil_link`, `hil_loop`, `rotor_model`, `sensor_models`;
- ROS nodes: `simulator_node`, `px4_sim_node`, `viewer_node`, with `step_timing`;
- the browser view: `viewer` (MeshCat).
"""
