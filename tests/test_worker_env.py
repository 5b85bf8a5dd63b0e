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


_PRELOAD_SCRIPT = r"""
import json, os, sys

def probe(module):
    # what the worker had imported before this task, and who forked it
    return [module in sys.modules, os.getppid()]

if __name__ == "__main__":
    from cagegrasp.optimize.executor import executor
    mod = "cagegrasp.studies.sweep_solver"
    assert mod not in sys.modules
    with executor(jobs=2, preload=(mod,)) as ex:
        got = [v for _, v in ex.run(probe, [mod] * 4)]
        workers = ex._client.run(os.getpid)
    print(json.dumps({"got": got, "client": os.getpid(), "client_has": mod in sys.modules,
                      "workers": len(workers)}))
"""


def test_workers_fork_from_a_server_that_imported_the_preload(tmp_path):
    # a fresh interpreter: the forkserver is per process and keeps the preload of its first
    # start, so another cluster of this test process could have started it already
    import json
    import subprocess
    import sys

    script = tmp_path / "preload.py"
    script.write_text(_PRELOAD_SCRIPT)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["workers"] == 2
    # every task found the solver module already imported: the worker did not import it
    assert all(has for has, _ in out["got"])
    # the workers' parent is the forkserver, not the client; the client never imported it
    assert {ppid for _, ppid in out["got"]} != {out["client"]}
    assert out["client_has"] is False
