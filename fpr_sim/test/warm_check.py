"""Shared by the batch-run tests: no worker compiled a kernel, the driver's warm-up having filled the cache they load.
"""
import pytest


def assert_workers_were_warm(rows, driver_code_version):
    """Every row run on the driver's sources reports no compiled kernel. A row with other sources (a tree edited
    between the driver's warm-up and a worker's start) had a new cache to fill: it is left out, and if every row
    is, the check could not be made (xfail)."""
    same_sources = [row for row in rows if row["code_version"] == driver_code_version]
    if not same_sources:
        pytest.xfail("the sources changed between the driver's warm-up and the workers' start")
    assert [row["kernels_compiled"] for row in same_sources] == [0] * len(same_sources)
