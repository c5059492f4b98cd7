"""fpr_sim: the true world of the flying parallel robot and the tools that run it.

Its subpackages, each importing only from those above it in this list (and from fpr_control):
- `plant`: the full 18-DoF Pinocchio model built apart from the controllers' (`plant`), its compiled step
  (`plant_step`) and the measurement noise (`noise`);
- `view`: the browser view (`viewer`, MeshCat);
- `loop`: the in-process closed loop and its reports (`closed_loop`, `report`, `paper_sim` = fpr-paper-sim), the
  simulator node's ROS-free core (`simulator_core`) and its free-running timing (`step_timing`);
- `batch`: batch runs on Ray (`sweep` cases and `run_case`, `sweep_table`, `sweep_runner` = fpr-sweep,
  `tune` = fpr-tune, `robustness` = fpr-robustness, a preset over the sweep);
- `px4`: PX4 in the loop (`hil_config`, `hil_link`, `hil_loop`, `rotor_model`, `sensor_models`);
- `nodes`: the ROS nodes (`simulator_node`, `px4_sim_node`, `viewer_node`).
Its `config/` folder ships the PX4-in-the-loop file and the sample sweep and gain search.
"""
