"""The plant's compiled step (src/plant_step.cpp): its model handle, and the C functions its kernels call.

A `PlantHandle` owns a C++ copy of the plant's Pinocchio model (built in fpr_sim/fpr_sim/plant/plant.py, passed
serialised) with its own Data. Compiled kernels call its C functions through numba's
`ExternalFunction`, passing `handle.address`; the functions are registered with LLVM by name at
import (`fpr_control.common.compiled.link_extension`), so kernels cached on disk link to them in every
process. They read and write C-contiguous float64 arrays of the model's sizes, which callers check.
"""
from __future__ import annotations

import pinocchio as pin
from numba import types

from fpr_control.common.compiled import link_extension

from fpr_sim.plant import _plant_step
from fpr_sim.plant._plant_step import PlantHandle

link_extension(_plant_step, {"fpr_plant_accelerations", "fpr_plant_rk4_step", "fpr_plant_frames",
                             "fpr_plant_contact_wrench"}, "fpr_sim/src/plant_step.cpp")

_HANDLE, _ARRAY = types.intp, types.voidptr
# void fpr_plant_accelerations(handle, q, v, constant_wrenches (drones x 6), drag_map_t (drones x 6 x 6), drag, a_out)
accelerations_c = types.ExternalFunction("fpr_plant_accelerations", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY,
                                                                               _ARRAY, types.int64, _ARRAY))
# double fpr_plant_rk4_step(handle, q, v, constant_wrenches, drag_map_t, drag, h, q_out, v_out)
rk4_step_c = types.ExternalFunction("fpr_plant_rk4_step", types.float64(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY,
                                                                        types.int64, types.float64, _ARRAY, _ARRAY))
# void fpr_plant_frames(handle, q, v, rotations (4 x 3 x 3), velocities (4 x 6)): the drone joints', then the platform's
frames_c = types.ExternalFunction("fpr_plant_frames", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY))
# void fpr_plant_contact_wrench(handle, out (6,)): the last step's contact wrench at the tool frame, world frame
contact_wrench_c = types.ExternalFunction("fpr_plant_contact_wrench", types.void(_HANDLE, _ARRAY))


def plant_handle(model: pin.Model, drone_joints, platform_joint: int) -> PlantHandle:
    """A C++ copy of the plant's `model` for the step's functions (the drone joints take the drone wrenches)."""
    return PlantHandle(model.saveToString(), [int(j) for j in drone_joints], int(platform_joint))
