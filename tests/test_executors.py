"""The local-pool and Dask executors give the serial results, in order."""

import math
import warnings

import pytest

import gfimu
from gfimu._executors import parallel_map


def square_root(x: float) -> float:
    return math.sqrt(x)


def test_serial_and_process_pool_agree() -> None:
    items = [float(i) for i in range(20)]
    want = [math.sqrt(x) for x in items]
    assert parallel_map(square_root, items, executor="serial", progress=False) == want
    assert parallel_map(square_root, items, executor="process", workers=2, progress=False) == want


def test_dask_local_cluster() -> None:
    pytest.importorskip("dask.distributed")
    items = [float(i) for i in range(8)]
    with warnings.catch_warnings():
        # A LocalCluster may warn about ports/resources on a busy CI machine; that is not ours.
        warnings.filterwarnings("ignore", category=UserWarning, module=r"distributed(\..*)?")
        warnings.filterwarnings("ignore", category=ResourceWarning)
        got = parallel_map(square_root, items, executor="dask", workers=2, progress=False)
    assert got == [math.sqrt(x) for x in items]


def test_bad_executor_arguments() -> None:
    with pytest.raises(gfimu.GfimuError, match="executor must be one of serial, process, dask"):
        parallel_map(square_root, [1.0], executor="threads")
    with pytest.raises(gfimu.GfimuError, match="workers"):
        parallel_map(square_root, [1.0, 2.0], workers=0)
