"""Process pools for the sweeps (report, stress, map), with single-threaded BLAS in every worker.

Each worker of a pool already keeps one core busy; if its BLAS also starts a thread per
core, the workers fight over the cores: on this 2-core machine two map workers with
OpenBLAS's default threading ran 17× slower than with one thread each (208 ms against
12 ms per map point). The workers are therefore spawned with ``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` set to 1 (the variables are set while the
pool lives, so that workers started on demand inherit them, and restored when it shuts
down; the parent's BLAS, already initialised, is unaffected). dask's workers do the same
by default (its ``distributed.nanny.pre-spawn-environ``).
"""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

__all__ = ["process_pool", "SINGLE_THREADED"]

SINGLE_THREADED = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class _Pool(ProcessPoolExecutor):
    def __init__(self, workers):
        self._saved = {k: os.environ.get(k) for k in SINGLE_THREADED}
        os.environ.update(SINGLE_THREADED)
        super().__init__(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    def shutdown(self, wait=True, **kw):
        try:
            super().shutdown(wait=wait, **kw)
        finally:
            for k, v in self._saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


def engine_name(executor) -> str:
    """What a report calls the engine behind an Executor."""
    if isinstance(executor, ProcessPoolExecutor):
        return "a local process pool"
    if type(executor).__module__.startswith("distributed"):
        return "a dask.distributed cluster"
    return type(executor).__name__


def process_pool(workers=None) -> ProcessPoolExecutor:
    """A process pool of ``workers`` (default: the machine's cores) single-threaded-BLAS workers."""
    return _Pool(workers or os.cpu_count() or 1)
