"""The in-process closed loop (`closed_loop`), its error tables (`report`), fpr-paper-sim (`paper_sim`), and the
simulator node's ROS-free core (`simulator_core`, with `step_timing`)."""
