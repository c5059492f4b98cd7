"""Argparse types shared by the suite's command-line tools: each refuses a bad value before any work, in one line.

Used as `type=` of an option, each raises argparse.ArgumentTypeError, so argparse prints
`<prog>: error: argument --X: <why>` and exits 2. ROS-free on purpose (fpr-paper-sim runs
without ROS).
"""
from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

MAX_MISSION_DURATION_S = 600.0  # the longest run a tool or a mission may ask for: what a run allocates is bounded
MAX_SEED = 2**32 - 1  # numpy's SeedSequence takes any non-negative integer; the nodes' seed parameter is 32 bits


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def duration_s(text: str) -> float:
    """Simulated seconds: finite, > 0 and at most MAX_MISSION_DURATION_S (what a run may allocate is bounded)."""
    value = positive_float(text)
    if value > MAX_MISSION_DURATION_S:
        raise argparse.ArgumentTypeError(f"{text} s exceeds the longest run, {MAX_MISSION_DURATION_S:g} s")
    return value


def seed(text: str) -> int:
    """An integer in [0, MAX_SEED]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text} must be in [0, {MAX_SEED}]")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be >= 0")
    return value


def existing_file(text: str) -> Path:
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {path}")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{path} is not readable")
    return path


def writable_folder(text: str) -> Path:
    """A folder that is writable, created if missing: a file is written there and removed to make sure."""
    path = Path(text)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise argparse.ArgumentTypeError(f"cannot write to {path}: {error.strerror or error}") from None
    return path


def new_folder(text: str) -> Path:
    """A folder that does not exist yet (e.g. a recording) and can be made: its nearest existing ancestor is a
    writable folder (probed with a file written there and removed; the folder itself is not made)."""
    path = Path(text)
    if path.exists():
        raise argparse.ArgumentTypeError(f"{path} exists already")
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    try:
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as error:
        raise argparse.ArgumentTypeError(f"cannot write to {ancestor}: {error.strerror or error}") from None
    return path


def writable_file(text: str) -> Path:
    """A file name, not a folder, in a writable folder (created if missing)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a folder, expected a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path} is not writable")
    writable_folder(str(path.parent))
    return path
