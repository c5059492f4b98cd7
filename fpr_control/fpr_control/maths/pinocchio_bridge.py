"""The compiled bridge to Pinocchio's C++ (src/pinocchio_bridge.cpp): model handles, and its C functions for kernels.

A `Handle` owns a C++ copy of a Pinocchio model built in Python (passed serialised) with its own
Data. Compiled kernels call the bridge's C functions through numba's `ExternalFunction`, passing
`handle.address`; the functions are registered with LLVM by name here, at import, so kernels
cached on disk link to them in every process. They read and write C-contiguous float64 arrays of
the model's sizes: callers check shapes first (`contiguous`), since C does not.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import types

from fpr_control.maths import _pinocchio_bridge
from fpr_control.maths._pinocchio_bridge import Handle
from fpr_control.common.compiled import link_extension

link_extension(_pinocchio_bridge, {"fpr_rnea", "fpr_tip_jacobian", "fpr_aba"}, "fpr_control/src/pinocchio_bridge.cpp")

_HANDLE, _ARRAY = types.intp, types.voidptr
# void fpr_rnea(handle, q, v, a, out): M(q) a + c(q, v)
rnea_c = types.ExternalFunction("fpr_rnea", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY))
# void fpr_tip_jacobian(handle, q, out (3 tips x nv)): linear rows of the tip frames' Jacobians, stacked
tip_jacobian_c = types.ExternalFunction("fpr_tip_jacobian", types.void(_HANDLE, _ARRAY, _ARRAY))
# void fpr_aba(handle, q, v, tau, out): M(q)^-1 (tau - c(q, v))
aba_c = types.ExternalFunction("fpr_aba", types.void(_HANDLE, _ARRAY, _ARRAY, _ARRAY, _ARRAY))


def model_handle(model: pin.Model, tip_frames=()) -> Handle:
    """A C++ copy of `model` for the bridge's functions (the tip frames of J)."""
    return Handle(model.saveToString(), [int(f) for f in tip_frames])


def contiguous(array, size: int, name: str) -> np.ndarray:
    """`array` as a C-contiguous float64 array of `size` numbers, or ValueError: what the C functions may read."""
    array = np.ascontiguousarray(array, dtype=float)
    if array.size != size:
        raise ValueError(f"{name} must hold {size} numbers, got shape {array.shape}")
    return array
