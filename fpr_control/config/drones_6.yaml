# Overlay: the robot with 6 drones, legs evenly spaced (docs/n_drones.md). In process only for now, e.g.
#   fpr-paper-sim --params fpr_control/config/params.yaml --params fpr_control/config/drones_6.yaml
/**:
  ros__parameters:
    geometry:
      drone_count: 6
