"""The browser view of the robot (`viewer`, MeshCat through Pinocchio's visualizer)."""
