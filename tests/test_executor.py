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

import numpy as np
import pytest

from cagegrasp.design.bounds import parse_bounds
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import ExecutorError, InvalidParameterError
from cagegrasp.optimize.codesign import codesign
from cagegrasp.optimize.executor import ALLOWED_FAILURES, Executor, ExecutorSpec, executor_spec
from cagegrasp.studies.sweep import make_cases, run_sweep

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
        for p in procs:  # a worker still inside a cancelled task may not stop on SIGTERM:
            try:             # nothing is asserted about the shutdown, so 5 s then SIGKILL
                p.wait(timeout=5)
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

    killed = None  # (task index, rows in the file when it was killed)
    with Client(address, timeout="30s") as c:
        names = {a: int(str(w["name"])[1:]) for a, w in c.scheduler_info()["workers"].items()}
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end and th.is_alive():
            rows = out.read_text().count("\n") - 2 if out.exists() else 0
            # the worker's own state: the task it is executing right now (it has started)
            running = {a: k for a, k in c.run(_executing).items() if k}
            if rows >= 1 and running and rows < len(cases) - 2:
                addr, key = sorted(running.items())[0]
                victim = workers[names[addr]]
                victim.send_signal(signal.SIGKILL)
                victim.wait(timeout=20)
                killed = (int(key.rsplit("-", 1)[1]), out.read_text().count("\n") - 2)
                break
            time.sleep(0.02)
    th.join(timeout=300)
    assert not th.is_alive()
    assert "error" not in box, box.get("error")
    assert killed is not None, "no worker was seen executing a task"
    task, rows_then = killed
    # rows are written in task order (one case per task here): the killed task's row was not
    # in the file when its worker died, so it was run again elsewhere
    assert rows_then <= task < len(cases), killed
    assert box["summary"].written == len(cases)
    assert out.read_text() == ref.read_text()


def _executing(dask_worker=None) -> str | None:
    """On a worker: the key of the task it is executing, if any (Client.run)."""
    keys = [str(ts.key) for ts in dask_worker.state.tasks.values() if ts.state == "executing"]
    return keys[0] if keys else None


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

    monkeypatch.setattr(ex_mod, "POLL_S", 0.5)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=":0") as lc:
        t0 = time.monotonic()
        with pytest.raises(ExecutorError, match="no worker joined .* within 1.5 s"):
            with Executor(executor_spec(scheduler=lc.scheduler_address, timeout=1.5)) as ex:
                list(ex.run(abs, [1, 2]))
        assert 1.5 <= time.monotonic() - t0 < 20.0  # the documented wait, not 60-71 s


def test_executor_spec_validation(monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:1")
    assert executor_spec().scheduler == "tcp://127.0.0.1:1"
    assert executor_spec(jobs=1).in_process
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
    assert executor_spec().in_process
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(InvalidParameterError, match="^jobs = "):
            executor_spec(jobs=bad)
    assert executor_spec(jobs=np.int64(2)).jobs == 2  # numpy integers are integers
    with pytest.raises(InvalidParameterError, match="^jobs = "):
        executor_spec(jobs=2, scheduler="tcp://127.0.0.1:1")
    for bad in ("foo:bar", "tcp://127.0.0.1:99999", "tcp://", "a b", "123", 123,
                "ucx://127.0.0.1:8786", "tls://127.0.0.1:8786", "tcp://1.2.3:8786",
                "tcp://-bad-.example:1", "tcp://127.0.0.1:0"):
        with pytest.raises(InvalidParameterError, match="^scheduler = "):
            executor_spec(scheduler=bad)
    for good, norm in (("127.0.0.1:8786", "tcp://127.0.0.1:8786"), ("tcp://localhost", "tcp://localhost:8786"),
                       ("tcp://[::1]:9000", "tcp://[::1]:9000"), ("TCP://node-3.cluster:1", "tcp://node-3.cluster:1")):
        assert executor_spec(scheduler=good).scheduler == norm
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "ucx://127.0.0.1:1")  # named as itself
    with pytest.raises(InvalidParameterError, match="^DASK_SCHEDULER_ADDRESS = 'ucx://"):
        executor_spec()
    for bad in (0.5, 1e9, float("nan"), "30"):
        with pytest.raises(InvalidParameterError, match="^scheduler_timeout = "):
            executor_spec(timeout=bad)


def test_a_port_that_never_answers_fails_within_the_handshake_timeout(monkeypatch):
    """A socket that accepts and stays silent (not a scheduler): one error, not a hang."""
    from cagegrasp.optimize import executor as ex_mod

    monkeypatch.setattr(ex_mod, "CONNECT_TIMEOUT_S", 1.0)
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.monotonic()
        with pytest.raises(ExecutorError, match="sent no handshake within 1 s"):
            with Executor(executor_spec(scheduler=address)):
                pass
        assert time.monotonic() - t0 < 10.0


def test_an_input_error_on_a_worker_keeps_its_class(cluster):
    """An InputError raised by a task on a worker process is the same InputError here (exit 2)."""
    from cagegrasp.exceptions import UnknownDesignError

    address, _ = cluster
    with Executor(executor_spec(scheduler=address)) as ex:
        with pytest.raises(UnknownDesignError) as err:
            list(ex.run(load_design, ["maeda2O12"]))
    assert err.value.name == "maeda2O12" and "maeda2012" in err.value.bundled
    assert "did you mean 'maeda2012'" in str(err.value)


def test_unreachable_scheduler_is_a_resource_failure(monkeypatch):
    from cagegrasp.optimize import executor as ex_mod

    monkeypatch.setattr(ex_mod, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ExecutorError, match="cannot reach"):
        with Executor(executor_spec(scheduler=f"tcp://127.0.0.1:{_free_port()}")):
            pass


def test_a_close_caught_mid_restart_is_repeated(monkeypatch):
    """Dask asserts when it stops a nanny whose restarted worker has no pid yet (seen once
    in a clean-clone run of this file): the executor closes the cluster a second time."""
    from cagegrasp.optimize import executor as ex_mod

    monkeypatch.setattr(ex_mod, "SETTLE_S", 0.05)

    class Cluster:
        calls = 0

        def close(self):
            Cluster.calls += 1
            if Cluster.calls == 1:
                raise AssertionError("can only join a started process")

    ex_mod._close_cluster(Cluster())
    assert Cluster.calls == 2
