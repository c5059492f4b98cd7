"""How the per-step maths is compiled: the one numba decorator of every kernel, and the row adapter of their public
forms.

The control laws and conversions work on 3-vectors and 3x3 matrices, where a numpy call costs
1-3 us whatever its size; compiled, a whole control step costs about as much as one such call.
Kernels are cached on disk (numba's `cache=True`), so only the first process after a change
compiles them (`make setup` does it once). Numba checks only a kernel's own file for changes,
not the files of the kernels it calls, so the cache lives in a folder named after a digest of
every fpr module (and of the compiled extensions and library versions): any edit starts a fresh cache. The folder is
under $NUMBA_CACHE_DIR if set,
else $XDG_CACHE_HOME/fpr (default ~/.cache/fpr); `make setup` prunes the folders of older sources
(`prune_stale_caches`), which would otherwise pile up, a few MB per edit.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import time
from pathlib import Path

import llvmlite
import llvmlite.binding as llvm
import numba
import numpy as np
import pinocchio as pin


def _sources_digest() -> str:
    """Digest of what the kernels are compiled from: the Python sources of fpr_control and fpr_sim (those that
    define or call kernels), the bridge they link to (its size and time) and the numpy and llvmlite versions."""
    digest = hashlib.sha256(f"numpy {np.__version__} llvmlite {llvmlite.__version__}".encode())
    for package in ("fpr_control", "fpr_sim"):
        spec = importlib.util.find_spec(package)
        for location in (spec.submodule_search_locations or []) if spec else []:
            for source in sorted(Path(location).rglob("*.py")):   # every subpackage
                digest.update(str(source.relative_to(location)).encode() + source.read_bytes())
            for binary in sorted(Path(location).rglob("_*.so")):   # the compiled extensions kernels link to
                status = binary.stat()
                digest.update(f"{binary.relative_to(location)} {status.st_size} {status.st_mtime_ns}".encode())
    return digest.hexdigest()[:16]


_CACHE_ROOT = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
    os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "fpr")
numba.config.CACHE_DIR = os.path.join(_CACHE_ROOT, f"numba-{_sources_digest()}")
LAST_USE_STAMP = ".last_use"  # touched by every process that imports this module: loading a cache writes nothing


def _stamp_use(folder: str) -> None:
    try:
        os.makedirs(folder, exist_ok=True)
        Path(folder, LAST_USE_STAMP).touch()
    except OSError:
        pass  # a read-only cache still works; only prune_stale_caches' idea of "recent" suffers


_stamp_use(numba.config.CACHE_DIR)


def prune_stale_caches(keep: int = 4, min_idle_s: float = 3600.0, root: str = _CACHE_ROOT,
                       current: str | None = None) -> list[Path]:
    """Remove the cache folders of other sources, but the `keep` most recently used ones and any used within
    `min_idle_s` (another checkout may be running from it); the current folder always stays. Returns the removed.

    Last use: the folder's LAST_USE_STAMP, else its newest file. A folder whose files vanish while
    it is read (another process pruning or writing) counts as in use."""
    current_folder = Path(current or numba.config.CACHE_DIR)
    now = time.time()

    def last_use(folder: Path) -> float:
        try:
            return (folder / LAST_USE_STAMP).stat().st_mtime
        except OSError:
            pass
        try:
            return max((entry.stat().st_mtime for entry in folder.rglob("*")), default=folder.stat().st_mtime)
        except OSError:
            return now

    uses = {
        folder: last_use(folder)
        for folder in Path(root).glob("numba-*")
        if folder.is_dir() and folder != current_folder
    }
    by_recency = sorted(uses, key=lambda folder: uses[folder], reverse=True)
    removed = [folder for folder in by_recency[keep:] if now - uses[folder] > min_idle_s]
    for folder in removed:
        shutil.rmtree(folder, ignore_errors=True)
    return removed


# error_model="numpy": a division by zero gives inf/nan as in numpy instead of raising, so the
# kernels keep the numpy semantics that the callers' finiteness checks rely on. The GIL is kept:
# a kernel call is atomic for other Python threads, as a Pinocchio call is, so a model handle's
# Data (fpr_control.maths.pinocchio_bridge) is never used by two threads at once.
kernel = numba.njit(cache=True, error_model="numpy")


def link_extension(extension, expected: set, source: str) -> None:
    """Register a compiled extension's C functions (`extension.symbols()`) with LLVM by name, so kernels cached on
    disk link to them in every process; ImportError if it was built against another Pinocchio than Python imports
    (the models it is handed are serialised by the latter) or lacks one of `expected` (a kernel calling a missing
    one would abort the process in LLVM). source: its C++ file, for the messages."""
    if extension.pinocchio_version != pin.__version__:
        raise ImportError(f"{extension.__name__} was built against Pinocchio {extension.pinocchio_version}, but Python "
                          f"imports pinocchio {pin.__version__} (from {pin.__file__}); rebuild it with the same "
                          "Pinocchio (make build)")
    symbols = extension.symbols()
    if not expected <= set(symbols):
        raise ImportError(f"{extension.__name__} lacks {sorted(expected - set(symbols))}: it is older than {source}; "
                          "rebuild it (make build)")
    for name, address in symbols.items():
        llvm.add_symbol(name, address)


def plain(record: tuple) -> tuple:
    """A named-tuple record (nested ones too) as plain tuples, for the per-step entry points the nodes call: numba
    types a plain tuple argument in C but a named one in Python at every call (~0.15 us a field, 3 us for the
    passive controller's), so those entries take the plain form and name the records again inside."""
    return tuple(plain(field) if isinstance(field, tuple) else field for field in record)


def as_rows(array, width: int = 3) -> tuple[np.ndarray, tuple[int, ...]]:
    """(C-contiguous float (n, width) rows of `array` (..., width), its leading shape): the form row kernels take."""
    array = np.asarray(array, dtype=float)
    if array.shape[-1:] != (width,):
        raise ValueError(f"expected an array whose last axis has {width} entries, got shape {array.shape}")
    return np.ascontiguousarray(array.reshape(-1, width)), array.shape[:-1]


def map_rows(batch_kernel, out_tail: tuple[int, ...], *arrays, constants: tuple = (), width: int = 3) -> np.ndarray:
    """Broadcast `arrays` (..., width) against each other, run batch_kernel(*rows, *constants, out) on their
    (n, width) rows, and return out (n, *out_tail) shaped (..., *out_tail): the public form of a row kernel."""
    broadcast = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in arrays))
    rows = [as_rows(a, width)[0] for a in broadcast]
    out = np.empty((len(rows[0]),) + out_tail)
    batch_kernel(*rows, *constants, out)
    return out.reshape(broadcast[0].shape[:-1] + out_tail)


@kernel
def matvec_into(matrix, vector, out):
    """out = matrix @ vector by plain loops: numba's @ calls BLAS, whose per-call cost dwarfs a 3x3 product."""
    for i in range(matrix.shape[0]):
        total = 0.0
        for j in range(matrix.shape[1]):
            total += matrix[i, j] * vector[j]
        out[i] = total


@kernel
def interpolate_into(table, period, t, out):
    """Row-linear interpolation of a table sampled every `period` s from t = 0, at t (held at both ends; NaN: start)."""
    position = t / period
    position = min(position, table.shape[0] - 1.0) if position > 0.0 else 0.0
    index = min(int(position), table.shape[0] - 2)
    fraction = position - index
    out[:] = (1.0 - fraction) * table[index] + fraction * table[index + 1]
