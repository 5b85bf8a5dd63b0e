"""The LocalCluster's workers: one BLAS/OpenMP thread each, and glibc's own malloc tuning.

A real 2-worker LocalCluster on 127.0.0.1 (started and stopped by the executor)
reports its environment: ``OMP_NUM_THREADS=1`` (Dask's default, kept), and no
``MALLOC_TRIM_THRESHOLD_`` (Dask's default 65536 turns off glibc's dynamic mmap
threshold: a 5-case sweep then spent 4.1 s in the kernel instead of 0.4 s;
:data:`cagegrasp.optimize.executor.WORKER_ENVIRON`).
"""

from __future__ import annotations

import os

from cagegrasp.optimize.executor import executor


def test_workers_have_one_thread_and_no_fixed_trim_threshold():
    names = ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_"]
    with executor(jobs=2) as ex:
        assert not ex.spec.in_process
        got = dict(zip(names, (v for _, v in ex.run(os.getenv, names))))
    assert got == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                   "MALLOC_TRIM_THRESHOLD_": None}
