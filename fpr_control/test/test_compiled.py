"""The compiled-kernel helpers: stale cache folders of older sources are pruned, recent ones kept; records made plain.
"""
from __future__ import annotations

import os
import time

import numpy as np

from fpr_control.common.compiled import LAST_USE_STAMP, plain, prune_stale_caches


def make_cache(root, name: str, age_s: float, used_s: float | None = None) -> None:
    """A cache folder written age_s ago, and last used (stamp file) used_s ago when given."""
    folder = root / name
    (folder / "sub").mkdir(parents=True)
    index = folder / "sub" / "kernel.nbi"
    index.write_bytes(b"x")
    paths = [index, folder / "sub", folder]
    if used_s is not None:
        stamp = folder / LAST_USE_STAMP
        stamp.touch()
        os.utime(stamp, (time.time() - used_s,) * 2)
    for path in paths:
        os.utime(path, (time.time() - age_s,) * 2)


def test_prune_keeps_the_current_the_most_recent_and_the_recently_used(tmp_path):
    days = 86400.0
    ages = {"numba-current": 30 * days, "numba-a": 1 * days, "numba-b": 2 * days, "numba-c": 3 * days,
            "numba-d": 4 * days, "numba-e": 5 * days, "numba-busy": 600.0}
    for name, age in ages.items():
        make_cache(tmp_path, name, age)
    make_cache(tmp_path, "numba-loaded", 9 * days, used_s=1200.0)  # compiled long ago, loaded 20 min ago
    (tmp_path / "unrelated").mkdir()
    current = str(tmp_path / "numba-current")

    def prune(keep: int, min_idle_s: float) -> list[str]:
        removed = prune_stale_caches(keep=keep, min_idle_s=min_idle_s, root=str(tmp_path), current=current)
        assert all(not path.exists() for path in removed)
        return sorted(path.name for path in removed)

    # by last use: busy (10 min ago), loaded (20 min), a, b, c, d, e; the current one (30 days) never counts
    assert prune(keep=3, min_idle_s=3600.0) == ["numba-b", "numba-c", "numba-d", "numba-e"]
    assert prune(keep=0, min_idle_s=3600.0) == ["numba-a"]  # busy and loaded: used within the hour
    assert prune(keep=0, min_idle_s=0.0) == ["numba-busy", "numba-loaded"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["numba-current", "unrelated"]


def test_plain_turns_nested_named_records_into_plain_tuples_of_the_same_arrays():
    from collections import namedtuple

    inner_type, outer_type = namedtuple("Inner", "a b"), namedtuple("Outer", "address inner c")
    a, b, c = np.zeros(2), np.ones(3), np.arange(4.0)
    flat = plain(outer_type(7, inner_type(a, b), c))
    assert type(flat) is tuple and type(flat[1]) is tuple
    assert flat[0] == 7 and flat[1][0] is a and flat[1][1] is b and flat[2] is c
