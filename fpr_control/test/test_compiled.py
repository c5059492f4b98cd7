"""The kernel cache housekeeping: stale cache folders of older sources are pruned, recent ones kept."""
from __future__ import annotations

import os
import time

from fpr_control.compiled import prune_stale_caches


def make_cache(root, name: str, age_s: float) -> None:
    folder = root / name
    (folder / "sub").mkdir(parents=True)
    index = folder / "sub" / "kernel.nbi"
    index.write_bytes(b"x")
    stamp = time.time() - age_s
    for path in (index, folder / "sub", folder):
        os.utime(path, (stamp, stamp))


def test_prune_keeps_the_current_the_most_recent_and_the_recently_used(tmp_path):
    days = 86400.0
    ages = {"numba-current": 30 * days, "numba-a": 1 * days, "numba-b": 2 * days, "numba-c": 3 * days,
            "numba-d": 4 * days, "numba-e": 5 * days, "numba-busy": 600.0}
    for name, age in ages.items():
        make_cache(tmp_path, name, age)
    (tmp_path / "unrelated").mkdir()
    current = str(tmp_path / "numba-current")

    def prune(keep: int, min_idle_s: float) -> list[str]:
        removed = prune_stale_caches(keep=keep, min_idle_s=min_idle_s, root=str(tmp_path), current=current)
        assert all(not path.exists() for path in removed)
        return sorted(path.name for path in removed)

    # by last use: busy (10 min ago), a, b, c, d, e; the current one, 30 days old, never counts
    assert prune(keep=2, min_idle_s=3600.0) == ["numba-b", "numba-c", "numba-d", "numba-e"]
    assert prune(keep=0, min_idle_s=3600.0) == ["numba-a"]  # busy: used within the hour
    assert prune(keep=0, min_idle_s=0.0) == ["numba-busy"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["numba-current", "unrelated"]
