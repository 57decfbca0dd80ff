"""Ordered process-pool map for simulator work (one worker per core, results in job order)."""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterator, Sequence, TypeVar

J = TypeVar("J")
R = TypeVar("R")


def _init_worker(threads: int) -> None:
    # Each worker renders on its own share of the cores; llvmpipe and BLAS would otherwise
    # each start a thread per core and fight over them.
    for var in ("LP_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    os.environ.setdefault("MUJOCO_GL", "egl")


def ordered_map(fn: Callable[[J], R], jobs: Sequence[J], workers: int,
                on_exit: Callable[[], None] | None = None) -> Iterator[R]:
    """``map(fn, jobs)`` over ``workers`` spawned processes, yielding results in job order.

    With one worker (or one job) everything runs in this process, and ``on_exit`` (e.g.
    closing cached simulators) runs when the iteration ends.
    """
    if workers <= 1 or len(jobs) <= 1:
        try:
            for job in jobs:
                yield fn(job)
        finally:
            if on_exit:
                on_exit()
        return
    threads = max(1, (os.cpu_count() or 2) // workers)
    ctx = mp.get_context("spawn")  # simulators hold GL/Vulkan contexts that must not be forked
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(threads,))
    try:
        # Contiguous blocks per worker keep each worker on one task's scene.
        yield from pool.map(fn, jobs, chunksize=max(1, min(8, len(jobs) // (workers * 4))))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
