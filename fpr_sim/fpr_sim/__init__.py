"""fpr_sim: the flying parallel robot's plant (full 18-DoF Pinocchio model), integrator, measurement noise and simulator."""
