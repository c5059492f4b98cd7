"""Compile and cache the numba kernels once (`make setup` runs this), so no node or test pays the compile time at start.

Numba compiles a kernel per argument-type signature on first call: this calls each public entry
point the nodes and tools use, with the array types they pass. Then it removes the caches of
older sources (fpr_control.common.compiled.prune_stale_caches).
"""
import time

import numpy as np

from fpr_control.controllers.attitude_controller import AttitudeController
from fpr_control.common.compiled import prune_stale_caches
from fpr_control.common.config_files import config_path
from fpr_control.maths.kinematics import leg_tip_positions, singularity_matrix, singularity_measure
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import angle_rates, angular_velocity_matrix, bryant_angles, bryant_rotation, cross
from fpr_control.interface.state_limits import state_violation, within_magnitude
from fpr_control.maths.trajectory import Mission, blend
from fpr_sim.loop.closed_loop import ClosedLoop

start = time.perf_counter()
params = RobotParameters()
loop = ClosedLoop(params, Mission.from_yaml(config_path("mission_short.yaml")), seed=0)
loop.run(0.01)          # the compiled loop
loop.step()
plant, state = loop.plant, loop.state
q, q_dot = plant.to_paper(state)   # the objects one by one, as the nodes call them
setpoint = loop.passive.update(0.0, q, q_dot)
thrust, torque = loop.attitude.update_stacked(q[9:].reshape(3, 3), q_dot[9:].reshape(3, 3), setpoint.buffer)
plant.step(state, thrust, torque)
plant.ground_truth(state)
plant.to_paper(state, near=np.zeros(18))
plant.forward_dynamics(*plant.to_paper(state), np.full(3, 20.0), np.zeros((3, 3)), drag=True)
model = ReducedModel(params)
q = loop.mission.start
model.dynamics(q, np.zeros(9))
model.jacobian(q)
one, three, grid = np.zeros(3), np.zeros((3, 3)), np.full((2, 2, 3), -0.5)
AttitudeController(params, drones=1).update(one, one, np.array([0.0, 0.0, 20.0]), one, one, one)
AttitudeController(params).update(three, three, np.full((3, 3), 20.0), three, three, three)
for angles in (one, three, grid):
    bryant_angles(bryant_rotation(angles))
    angular_velocity_matrix(angles)
    angle_rates(angles, angles)
    cross(angles, angles)
    singularity_matrix(angles, params)
    singularity_measure(angles, params)
leg_tip_positions(np.zeros((2, 9)), params)
state_violation(*plant.to_paper(state))  # the simulator's limit check, and the nodes' message checks
for values in (np.zeros(3), np.zeros(18), np.zeros((6, 3))):
    within_magnitude(values, 1e6)
blend(np.linspace(0.0, 1.0, 3), 4)
loop.mission.evaluate(np.linspace(0.0, 1.0, 3), order=2)
try:
    pruned = f"; removed {len(removed)} cache folder(s) of older sources" if (removed := prune_stale_caches()) else ""
except OSError as error:  # housekeeping: never fails the set-up
    pruned = f"; old caches not pruned ({error})"
print(f"[fpr setup] compiled kernels ready in {time.perf_counter() - start:.1f} s{pruned}")
