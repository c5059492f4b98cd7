"""Compile and cache the numba kernels once (`make setup` runs this), so no node or test pays the compile time at start."""
import time

import numpy as np

from fpr_control.config_files import config_path
from fpr_control.drone_attitude import attitude_acceleration
from fpr_control.kinematics import singularity_measure
from fpr_control.parameters import RobotParameters
from fpr_control.trajectory import Mission
from fpr_sim.closed_loop import ClosedLoop

start = time.perf_counter()
params = RobotParameters()
ClosedLoop(params, Mission.from_yaml(config_path("mission_short.yaml")), seed=0).run(0.01)
singularity_measure(np.full((2, 3), -0.5), params)
attitude_acceleration(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), params.drone_inertia_matrix)
print(f"[fpr setup] compiled kernels ready in {time.perf_counter() - start:.1f} s")
