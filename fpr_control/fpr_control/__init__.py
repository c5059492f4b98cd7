"""Control side of the fpr flying parallel robot: model, trajectories, controllers, nodes."""
