"""The executor on a real Dask cluster: a `dask scheduler` and two `dask worker` processes
started here on 127.0.0.1 (free ports) and stopped here.

* codesign's multistart and a sweep give the same answers on the cluster as in process;
* a worker SIGKILLed while it runs a sweep task loses no row: the scheduler runs the
  task again on the other worker, and the file equals the in-process one;
* a task that kills every worker it runs on is reported (ExecutorError) after the
  allowed worker deaths, not retried for ever.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cagegrasp.design.bounds import parse_bounds
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import ExecutorError
from cagegrasp.optimize.codesign import codesign
from cagegrasp.optimize.executor import ALLOWED_FAILURES, Executor, ExecutorSpec, executor_spec
from cagegrasp.sweep import make_cases, run_sweep

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_workers(address: str, n: int, timeout: float = 60.0):
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(n, timeout=timeout)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``(address, worker processes)``: a scheduler and two single-threaded workers (no nanny:
    a killed worker stays dead)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=str(ALLOWED_FAILURES),
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    log = tmp_path_factory.mktemp("dask")
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=env,
                              stdout=open(log / "scheduler.log", "w"), stderr=subprocess.STDOUT)]
    try:
        workers = [subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads",
                                     "1", "--no-nanny", "--host", "127.0.0.1", "--no-dashboard",
                                     "--name", f"w{i}"], env=env,
                                    stdout=open(log / f"worker{i}.log", "w"),
                                    stderr=subprocess.STDOUT) for i in range(2)]
        procs += workers
        _wait_for_workers(address, 2)
        yield address, workers
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


BOUNDS = {"finger_base_radius": [66.0, 78.0], "foam": [10.0, 35.0]}


def _strip(res) -> dict:
    out = res.to_json()
    for k in ("seconds", "executor"):
        out.pop(k)
    return out


def test_codesign_on_the_cluster_equals_in_process(cluster):
    address, _ = cluster
    base = load_design("maeda2012")
    b = parse_bounds(BOUNDS, base)
    local = codesign(base, b, objects="40-45,50", starts=4, exact=False)
    remote = codesign(base, b, objects="40-45,50", starts=4, exact=False, scheduler=address)
    assert remote.executor == f"dask cluster at {address}"
    assert _strip(remote) == _strip(local)


def _cases():
    # 10 object ranges, each its own class: one certified optimiser call per case
    return make_cases(None, [38.0 + 0.5 * i for i in range(10)], [50.0], [(0.0, 40.0)], [0.8])


def test_sweep_on_the_cluster_equals_in_process_and_a_killed_worker_loses_no_row(cluster, tmp_path):
    address, workers = cluster
    design = load_design("maeda2012")
    cases = _cases()
    ref = tmp_path / "local.csv"
    run_sweep(design, cases, ref)
    out = tmp_path / "cluster.csv"
    box: dict = {}

    def run():
        try:
            box["summary"] = run_sweep(design, cases, out, scheduler=address)
        except BaseException as exc:  # pragma: no cover - reported below
            box["error"] = exc

    th = threading.Thread(target=run)
    th.start()
    from distributed import Client

    killed_rows = None
    with Client(address, timeout="30s") as c:
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end and th.is_alive():
            rows = out.read_text().count("\n") - 1 if out.exists() else 0
            info, proc = c.scheduler_info()["workers"], c.processing()
            busy = [int(str(w["name"])[1:]) for a, w in info.items() if proc.get(a)]
            if rows >= 1 and busy and rows < len(cases) - 2:
                victim = workers[busy[0]]   # a worker in the middle of a task
                victim.send_signal(signal.SIGKILL)
                victim.wait(timeout=20)
                killed_rows = rows
                break
            time.sleep(0.05)
    th.join(timeout=300)
    assert not th.is_alive()
    assert "error" not in box, box.get("error")
    assert killed_rows is not None and killed_rows < len(cases), "the worker was not killed mid-sweep"
    assert box["summary"].written == len(cases)
    assert out.read_text() == ref.read_text()


def test_a_task_that_kills_its_workers_is_reported(monkeypatch):
    # a LocalCluster of two workers (their nannies restart a killed worker); os._exit is
    # a picklable builtin: the task kills whichever worker runs it
    from cagegrasp.optimize import executor as ex_mod

    monkeypatch.setattr(ex_mod, "NO_WORKERS_S", 20.0)  # should the nannies not restart them
    with Executor(ExecutorSpec(2)) as ex:
        with pytest.raises(ExecutorError, match="task the crash"):
            list(ex.run(os._exit, [3], label=lambda i: "the crash"))


def test_a_cluster_without_workers_is_reported_not_waited_for(monkeypatch):
    from distributed import LocalCluster

    from cagegrasp.optimize import executor as ex_mod

    monkeypatch.setattr(ex_mod, "NO_WORKERS_S", 1.0)
    monkeypatch.setattr(ex_mod, "POLL_S", 0.5)
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as lc:
        with Executor(ExecutorSpec(1, lc.scheduler_address)) as ex:
            with pytest.raises(ExecutorError, match="no worker left"):
                list(ex.run(abs, [1, 2]))


def test_executor_spec_validation(monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:1")
    assert executor_spec().scheduler == "tcp://127.0.0.1:1"
    assert executor_spec(jobs=1).in_process
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
    assert executor_spec().in_process
    for bad in (0, -1, 1.5, True):
        with pytest.raises(Exception, match="--jobs"):
            executor_spec(jobs=bad)
    with pytest.raises(Exception, match="--jobs"):
        executor_spec(jobs=2, scheduler="tcp://127.0.0.1:1")
    for bad in ("foo:bar", "tcp://127.0.0.1:99999", "tcp://", "a b"):
        with pytest.raises(Exception, match="--scheduler"):
            executor_spec(scheduler=bad)


def test_unreachable_scheduler_is_a_resource_failure(monkeypatch):
    from cagegrasp.optimize import executor as ex_mod

    monkeypatch.setattr(ex_mod, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ExecutorError, match="cannot reach"):
        with Executor(executor_spec(scheduler=f"tcp://127.0.0.1:{_free_port()}")):
            pass
