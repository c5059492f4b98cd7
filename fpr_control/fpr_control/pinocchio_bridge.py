"""The compiled bridge to Pinocchio's C++ (src/pinocchio_bridge.cpp): model handles, and its C functions for kernels.

A `Handle` owns a C++ copy of a Pinocchio model built in Python (passed serialised) with its own
Data. Compiled kernels call the bridge's C functions through numba's `ExternalFunction`, passing
`handle.address`; the functions are registered with LLVM by name here, at import, so kernels
cached on disk link to them in every process. They read and write C-contiguous float64 arrays of
the model's sizes: callers check shapes first (`contiguous`), since C does not.
"""
from __future__ import annotations

import llvmlite.binding as llvm
import numpy as np
import pinocchio as pin
from numba import types

from ._pinocchio_bridge import Handle, pinocchio_version, symbols

if pinocchio_version != pin.__version__:
    raise ImportError(f"fpr_control's Pinocchio bridge was built against Pinocchio {pinocchio_version}, but Python "
                      f"imports pinocchio {pin.__version__} (from {pin.__file__}); the models it is handed are "
                      "serialised by the latter. Rebuild with the same Pinocchio (make build).")

_EXPECTED = {"fpr_rk4_step", "fpr_drone_frames", "fpr_rnea", "fpr_tip_jacobian", "fpr_aba"}
if not _EXPECTED <= set(symbols()):   # a kernel calling a missing one would abort the process in LLVM
    raise ImportError(f"fpr_control's Pinocchio bridge lacks {sorted(_EXPECTED - set(symbols()))}: it is older than "
                      "src/pinocchio_bridge.cpp; rebuild it (make build)")
for _name, _address in symbols().items():
    llvm.add_symbol(_name, _address)

_HANDLE, _ARRAY = types.intp, types.voidptr
# double fpr_rk4_step(handle, q, v, constant_wrenches (drones x 6), drag_map_t (6 x 6), drag, h, q_out, v_out)
rk4_step_c = types.ExternalFunction("fpr_rk4_step", types.float64(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY, types.int64,
                                                                    types.float64, _ARRAY, _ARRAY))
# void fpr_drone_frames(handle, q, v, rotations (drones x 3 x 3), velocities (drones x 6))
drone_frames_c = types.ExternalFunction("fpr_drone_frames", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY))
# void fpr_rnea(handle, q, v, a, out): M(q) a + c(q, v)
rnea_c = types.ExternalFunction("fpr_rnea", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY))
# void fpr_tip_jacobian(handle, q, out (3 tips x nv)): linear rows of the tip frames' Jacobians, stacked
tip_jacobian_c = types.ExternalFunction("fpr_tip_jacobian", types.void(_HANDLE, _ARRAY, _ARRAY))
# void fpr_aba(handle, q, v, tau, out): M(q)^-1 (tau - c(q, v))
aba_c = types.ExternalFunction("fpr_aba", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY))


def model_handle(model: pin.Model, drone_joints=(), tip_frames=()) -> Handle:
    """A C++ copy of `model` for the bridge's functions (drone joints for the plant, tip frames for J)."""
    return Handle(model.saveToString(), [int(j) for j in drone_joints], [int(f) for f in tip_frames])


def contiguous(array, size: int, name: str) -> np.ndarray:
    """`array` as a C-contiguous float64 array of `size` numbers, or ValueError: what the C functions may read."""
    array = np.ascontiguousarray(array, dtype=float)
    if array.size != size:
        raise ValueError(f"{name} must hold {size} numbers, got shape {array.shape}")
    return array
