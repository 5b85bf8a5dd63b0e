"""One executor for every embarrassingly parallel loop: in process, or on Dask distributed.

``codesign``'s multistart and ``sweep``'s cases run through :func:`executor`:

* ``jobs=1`` (the default): every task in this process, in order;
* ``jobs=N``: a :class:`dask.distributed.LocalCluster` of ``N`` worker processes
  with one thread each (the solvers are not thread-safe and hold the GIL), tuned
  for a short batch job (:data:`CLUSTER_CONFIG`, below);
* ``scheduler=ADDRESS`` (or the environment variable ``DASK_SCHEDULER_ADDRESS``):
  connect to an existing cluster (``dask scheduler`` + ``dask worker``).

A task is a module-level function and picklable *numbers* (frozen dataclasses
of floats, tuples, strings): no CasADi object crosses a process boundary. Each
worker process builds its solvers on its first task and keeps them (the
per-structure caches of :mod:`cagegrasp.kinematics.parametric` and
:mod:`cagegrasp.optimize.nlp` are per process), so a worker pays the build once.

What a LocalCluster costs beyond its tasks, and what :data:`CLUSTER_CONFIG` does
about it (each setting is a documented key of Dask's ``distributed.yaml``):

* *Imports.* A spawned worker is a fresh interpreter that imports Dask and then,
  on its first task, the solvers (CasADi, Pinocchio, SciPy): about 1.3 s of CPU
  per worker. The workers are instead forked from Python's *forkserver*
  (``distributed.worker.multiprocessing-method: forkserver``; spawned where
  the platform has none, :data:`FORKSERVER`), a clean,
  single-threaded process started once per client process that imports the
  modules named by ``preload`` (:class:`Executor`) before it forks: N workers
  cost one import. It is started first, so its imports run while the client
  imports Dask and starts the scheduler, with one BLAS/OpenMP thread
  (:data:`WORKER_THREADS`) set as a nanny would. It keeps the list of its first
  start: a later cluster of the same process with other ``preload`` modules
  imports them in each worker, as before.
* *Periodic callbacks.* An idle 2-worker LocalCluster took 3.3 s of CPU per 20 s
  (client 1.6 s, each worker 1.1 s), measured with Dask's defaults: the
  event-loop health tick every 20 ms in every server, the workers' statistical
  profiler every 10 ms (it feeds the dashboard's profile page only), the memory
  monitor every 100 ms and the system monitor every 500 ms (dashboard plots),
  and work stealing every 100 ms. With the tick at 500 ms, no profiler, the
  monitors at 1 s and 2 s and no stealing it took 0.55 s per 20 s. Stealing is
  not needed: the tasks of one :meth:`Executor.run` have no dependencies, so
  the scheduler queues them and gives each worker a task when it has a free
  thread (``distributed.scheduler.worker-saturation``).

:meth:`Executor.run` yields ``(index, result)`` in *task order* whatever the
order of completion, so a caller that reduces or writes in that order gets the
same answer with any number of workers. A worker that dies mid-task (killed,
out of memory) loses nothing: the scheduler resubmits its tasks to the other
workers. A task whose workers died more than :data:`ALLOWED_FAILURES` times in
a row (a task that kills its worker) is reported as a
:class:`~cagegrasp.exceptions.ExecutorError` naming the task; so is a cluster
without any worker for ``timeout`` seconds (``--scheduler-timeout``, default
:data:`SCHEDULER_TIMEOUT_S`; never a silent hang). A task that raised a project
error re-raises it with its class wherever it ran: an
:class:`~cagegrasp.exceptions.InputError` on a worker is bad input (exit 2) as
it is in process.

A scheduler address is validated before any connection: ``tcp://HOST:PORT`` or
``HOST:PORT`` (port 1-65535, default 8786; HOST an IPv4 address, a bracketed
IPv6 address or a host name). Other schemes (``tls://`` needs security
settings these commands do not take, ``ucx://`` needs ucx-py) are bad input.
Reaching it has two deadlines of :data:`CONNECT_TIMEOUT_S` each: the TCP
connection, then the scheduler's handshake (a port that accepts and never
answers is not a Dask scheduler), and the client's registration is bounded
too. Timeouts are caught as both ``TimeoutError`` and ``asyncio.TimeoutError``
(distinct classes before Python 3.11, which ``requires-python >= 3.10`` allows).
"""

from __future__ import annotations

import asyncio
import ipaddress
import multiprocessing
import os
import queue
import re
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from cagegrasp.design.scalars import bounded, integer
from cagegrasp.exceptions import CagegraspError, ExecutorError, InvalidParameterError

ENV_ADDRESS = "DASK_SCHEDULER_ADDRESS"
#: Worker deaths a task survives before it is reported: Dask resubmits it after each.
ALLOWED_FAILURES = 2
CONNECT_TIMEOUT_S = 10.0   #: each of: the TCP connection, the scheduler's handshake, registration
SCHEDULER_TIMEOUT_S = 30.0  #: default wait for a worker on a cluster (``--scheduler-timeout``)
TIMEOUT_RANGE_S = (1.0, 3600.0)  #: the waits ``--scheduler-timeout`` accepts (s)
NO_WORKERS_S = SCHEDULER_TIMEOUT_S  #: a LocalCluster without a worker this long is a failure
POLL_S = 2.0               #: how often a waiting run looks at the cluster
SETTLE_S = 5.0             #: a LocalCluster's close waits this long at most for a restarting worker
#: The timeout classes of the asyncio world (one class from Python 3.11 on).
TIMEOUTS = (TimeoutError, asyncio.TimeoutError)
DEFAULT_PORT = 8786
#: Set by the command line's Ctrl-C / SIGTERM handler. A solver that catches the
#: interrupt itself (CasADi stops IPOPT and carries on) cannot swallow it here:
#: :meth:`Executor.run` raises ``KeyboardInterrupt`` before its next task.
STOP = threading.Event()
#: The LocalCluster's workers start without Dask's default ``MALLOC_TRIM_THRESHOLD_=65536``
#: (None unsets it; the one-thread BLAS/OpenMP defaults stay). A fixed trim threshold turns
#: off glibc's dynamic mmap threshold, so every array above 128 KiB is mapped and unmapped
#: on each use: a 5-case sweep in one process took 4.1 s of system time with it, 0.4 s without.
WORKER_ENVIRON = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
#: One BLAS/OpenMP thread per worker (Dask's own ``pre-spawn-environ`` defaults), set before
#: the forkserver starts: a worker has one thread, and the solvers' arrays are small.
WORKER_THREADS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
#: Whether this platform has Python's forkserver (POSIX); elsewhere the workers are spawned.
FORKSERVER = "forkserver" in multiprocessing.get_all_start_methods()
#: The LocalCluster's Dask settings for the executor's lifetime (module docstring: what each saves).
CLUSTER_CONFIG = {
    "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
    **WORKER_ENVIRON,
    "distributed.worker.multiprocessing-method": "forkserver" if FORKSERVER else "spawn",
    "distributed.admin.tick.interval": "500ms",
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.scheduler.work-stealing": False,
}


@dataclass(frozen=True)
class ExecutorSpec:
    """Where tasks run: ``jobs`` local processes, or the cluster at ``scheduler``."""

    jobs: int = 1
    scheduler: str | None = None
    timeout: float = SCHEDULER_TIMEOUT_S

    @property
    def in_process(self) -> bool:
        return self.scheduler is None and self.jobs == 1

    def describe(self) -> str:
        if self.scheduler:
            return f"dask cluster at {self.scheduler}"
        return "in process" if self.jobs == 1 else f"LocalCluster of {self.jobs} worker processes"


def executor_spec(jobs: int | None = None, scheduler: str | None = None,
                  timeout: float | None = None) -> ExecutorSpec:
    """Validate ``jobs`` / ``scheduler`` / ``timeout`` (``--jobs``, ``--scheduler``,
    ``--scheduler-timeout``, s); the environment's :data:`ENV_ADDRESS` is used when
    neither ``jobs`` nor ``scheduler`` is given (and named in its errors)."""
    t = SCHEDULER_TIMEOUT_S if timeout is None else bounded("scheduler_timeout", timeout,
                                                            *TIMEOUT_RANGE_S, "s")
    if jobs is not None and scheduler is not None:
        raise InvalidParameterError("jobs", jobs, "give jobs or scheduler, not both")
    field = "scheduler"
    if scheduler is None and jobs is None and os.environ.get(ENV_ADDRESS):
        scheduler, field = os.environ[ENV_ADDRESS], ENV_ADDRESS
    if scheduler is not None:
        return ExecutorSpec(1, check_address(scheduler, field), t)
    j = 1 if jobs is None else integer("jobs", jobs, 1, 256)
    return ExecutorSpec(j, None, t)


_HOST_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")


def _host_ok(host: str) -> bool:
    if host.startswith("[") and host.endswith("]"):
        try:
            return ipaddress.ip_address(host[1:-1]).version == 6
        except ValueError:
            return False
    if re.fullmatch(r"[0-9.]+", host):  # digits and dots: an IPv4 address or nothing
        try:
            ipaddress.IPv4Address(host)
            return True
        except ValueError:
            return False
    labels = host.rstrip(".").split(".")
    return len(host) <= 253 and all(_HOST_LABEL.match(x) for x in labels)


def check_address(scheduler: str, field: str = "scheduler") -> str:
    """``tcp://HOST:PORT`` of a scheduler address (module docstring), else an error naming ``field``."""
    allowed = "must be a scheduler address tcp://HOST:PORT (or HOST:PORT), e.g. tcp://127.0.0.1:8786"
    if not isinstance(scheduler, str):
        raise InvalidParameterError(field, scheduler, f"{allowed}; not {type(scheduler).__name__}")
    s = scheduler.strip()
    if not s or len(s) > 300 or not s.isprintable() or any(c.isspace() for c in s):
        raise InvalidParameterError(field, scheduler, allowed)
    scheme, sep, loc = s.partition("://")
    if not sep:
        scheme, loc = "tcp", s
    if scheme.lower() != "tcp":
        raise InvalidParameterError(field, scheduler, f"scheme {scheme}:// is not supported: only "
                                    "tcp:// (tls:// needs security settings, ucx:// needs ucx-py)")
    host, colon, port = loc.rpartition(":") if not loc.endswith("]") else (loc, "", "")
    if not colon:
        host, port = loc, str(DEFAULT_PORT)
    if not host or not _host_ok(host) or not port.isdigit() or not 0 < int(port) < 65536:
        raise InvalidParameterError(field, scheduler, allowed + " (port 1-65535)")
    return f"tcp://{host}:{int(port)}"


def _probe(address: str, timeout: float) -> None:
    """Connect to ``address`` and wait for the first byte of the scheduler's handshake.

    A Dask scheduler writes its handshake as soon as a connection is accepted;
    a port that accepts and stays silent is not one. Each step has ``timeout`` s.
    """
    loc = address[len("tcp://"):]
    host, _, port = loc.rpartition(":")
    host = host.strip("[]")
    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout)
    except OSError as exc:
        raise ExecutorError(f"cannot reach the dask cluster at {address}: "
                            f"{exc.strerror or exc or 'timed out'}") from None
    try:
        sock.settimeout(timeout)
        first = sock.recv(1)
    except OSError:  # socket.timeout is an OSError
        first = None
    finally:
        sock.close()
    if not first:
        raise ExecutorError(f"cannot reach the dask cluster at {address}: it accepted the "
                            "connection but " + ("sent no handshake within "
                                                 f"{timeout:g} s" if first is None else
                                                 "closed it") + " (not a Dask scheduler?)")


def _client_within(address: str, timeout: float):
    """A ``distributed.Client`` of ``address``, or ExecutorError if it is not made within ``timeout``."""
    from distributed import Client

    box: dict = {}

    def make():
        try:
            box["client"] = Client(address, timeout=f"{timeout}s")
        except BaseException as exc:  # noqa: BLE001 - reported below
            box["error"] = exc

    th = threading.Thread(target=make, name="cagegrasp-connect", daemon=True)
    th.start()
    th.join(2.0 * timeout + 1.0)
    if th.is_alive():
        raise ExecutorError(f"cannot reach the dask cluster at {address}: the scheduler did not "
                            f"register this client within {2 * timeout:g} s")
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, (OSError, ValueError) + TIMEOUTS):
            raise ExecutorError(f"cannot reach the dask cluster at {address}: "
                                f"{type(exc).__name__}: {exc}") from None
        raise exc
    return box["client"]


def _start_forkserver(modules: Sequence[str]) -> None:
    """Start Python's forkserver now, with ``modules`` (and Dask) to import, and return at once.

    Called before this process imports Dask's ``distributed`` and starts the scheduler,
    which then run while the forkserver imports (on 2 cores, side by side). The
    forkserver reads its environment when it starts (it imports numpy), so
    :data:`WORKER_THREADS` is set first, as a nanny sets Dask's ``pre-spawn-environ``
    before it starts a worker (a variable already set wins, as in Dask). The workers,
    all forked from it, share its hash seed. No effect if the forkserver of this process
    already runs.
    """
    from multiprocessing import forkserver

    for k, v in WORKER_THREADS.items():
        os.environ.setdefault(k, v)
    multiprocessing.get_context("forkserver").set_forkserver_preload(["distributed", *modules])
    forkserver.ensure_running()


class Executor:
    """Runs tasks per an :class:`ExecutorSpec`; a context manager (the cluster lives inside).

    ``preload``: the modules a task needs (``"cagegrasp.studies.sweep_solver"``), which
    the forkserver of a LocalCluster imports once for all its workers (module docstring).
    """

    def __init__(self, spec: ExecutorSpec, preload: Sequence[str] = ()):
        self.spec = spec
        self.preload = tuple(preload)
        self._client = None
        self._cluster = None
        self._config = None

    def __enter__(self) -> "Executor":
        if self.spec.in_process:
            return self
        if not self.spec.scheduler:
            if FORKSERVER:
                _start_forkserver(self.preload)  # first: it imports while this process does
        import dask
        from distributed import Client, LocalCluster

        try:
            if self.spec.scheduler:
                _probe(self.spec.scheduler, CONNECT_TIMEOUT_S)
                self._client = _client_within(self.spec.scheduler, CONNECT_TIMEOUT_S)
                try:
                    self._client.wait_for_workers(1, timeout=self.spec.timeout)
                except TIMEOUTS:
                    raise ExecutorError(f"no worker joined the {self.spec.describe()} within "
                                        f"{self.spec.timeout:g} s (scheduler_timeout, "
                                        "--scheduler-timeout)") from None
            else:
                # in force while the cluster lives: a nanny that restarts a worker forks it too
                # (set once distributed is imported: leaving the set removes what it added)
                self._config = dask.config.set(CLUSTER_CONFIG)
                self._cluster = LocalCluster(n_workers=self.spec.jobs, threads_per_worker=1,
                                             processes=True, dashboard_address=":0",
                                             host="127.0.0.1")
                self._client = Client(self._cluster)
        except ExecutorError:
            self.__exit__(None, None, None)
            raise
        except (OSError, ValueError) + TIMEOUTS as exc:
            self.__exit__(None, None, None)
            raise ExecutorError(f"cannot reach the {self.spec.describe()}: {exc}") from None
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            if self._cluster is not None:
                self._settle()
            self._client.close()
            self._client = None
        if self._cluster is not None:
            _close_cluster(self._cluster)
            self._cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None

    def _settle(self) -> None:
        """Before a LocalCluster closes: let a worker that its nanny is restarting (after a
        crash) finish starting, for at most :data:`SETTLE_S`. Closing a nanny whose new
        worker process has no pid yet makes Dask fail ("can only join a started process")."""
        try:
            self._client.wait_for_workers(self.spec.jobs, timeout=SETTLE_S)
        except TIMEOUTS + (OSError,):
            pass  # a worker that does not come back: the close below stops what is left

    @property
    def _no_workers_s(self) -> float:
        """How long a run waits without any worker: the spec's timeout (module docstring)."""
        return self.spec.timeout if self.spec.scheduler else min(self.spec.timeout, NO_WORKERS_S)

    @property
    def workers(self) -> int:
        """The number of worker processes (1 in process)."""
        if self._client is None:
            return 1
        return max(1, len(self._client.nthreads()))

    def run(self, fn: Callable, args: Sequence[Any], label: Callable[[int], str] = str
            ) -> Iterator[tuple[int, Any]]:
        """``(i, fn(args[i]))`` for every task, in task order (see the module docstring).

        ``label(i)`` names task ``i`` in an error. In process the results come one
        by one as computed; on a cluster every task is submitted at once, and the
        results are released in order as soon as the tasks before them are done.
        """
        if self._client is None:
            for i, a in enumerate(args):
                if STOP.is_set():
                    raise KeyboardInterrupt
                yield i, fn(a)
            return
        run = uuid.uuid4().hex  # keys unique per run: a key is never a finished task's of another run
        futures = self._client.map(fn, list(args), pure=False, key=[
            f"{getattr(fn, '__name__', 'task')}-{run}-{i}" for i in range(len(args))])
        index = {f.key: i for i, f in enumerate(futures)}
        # each future puts itself here when it finishes (Dask calls back from its own thread):
        # one wake-up per task, where waiting on the whole pending set again after every
        # completion costs the client O(tasks) per task
        finished: queue.SimpleQueue = queue.SimpleQueue()
        for f in futures:
            f.add_done_callback(finished.put)
        done: dict[int, Any] = {}
        nxt = 0
        idle_since = None
        try:
            while nxt < len(futures):
                if STOP.is_set():
                    raise KeyboardInterrupt
                try:
                    fut = finished.get(timeout=POLL_S)
                except queue.Empty:  # nothing finished: is anyone left to run it?
                    if self._client.nthreads():
                        idle_since = None
                    elif idle_since is None:
                        idle_since = time.monotonic()
                    elif time.monotonic() - idle_since > self._no_workers_s:
                        raise ExecutorError(f"no worker left on the {self.spec.describe()} for "
                                            f"{self._no_workers_s:g} s; {len(futures) - nxt - len(done)} "
                                            "tasks not run (scheduler_timeout, --scheduler-timeout)") from None
                    continue
                i = index[fut.key]
                try:
                    done[i] = fut.result()
                except CagegraspError:  # the task's own error, with its class (exit 2 or 3)
                    raise
                except Exception as exc:  # KilledWorker, or the task raised
                    raise ExecutorError(f"task {label(i)} failed on the {self.spec.describe()}: "
                                        f"{type(exc).__name__}: {exc}") from None
                while nxt in done:
                    yield nxt, done.pop(nxt)
                    nxt += 1
        finally:  # on an error or an abandoned generator, stop what is left
            self._client.cancel([f for f in futures if not f.done()])
            for f in futures:
                f.release()


def _close_cluster(cluster) -> None:
    """Close a LocalCluster, once more if a nanny was caught restarting its worker.

    Dask asserts when it stops a nanny whose new worker process has not started
    yet; the process starts within moments, so the close is repeated after
    :data:`SETTLE_S` / 5 (a second close finishes the cluster's own shutdown).
    """
    try:
        cluster.close()
    except AssertionError:
        time.sleep(SETTLE_S / 5)
        cluster.close()


def executor(jobs: int | None = None, scheduler: str | None = None,
             timeout: float | None = None, preload: Sequence[str] = ()) -> Executor:
    """An :class:`Executor` from ``--jobs`` / ``--scheduler`` / ``--scheduler-timeout`` values
    (validated); ``preload``: the modules the tasks need (:class:`Executor`)."""
    return Executor(executor_spec(jobs, scheduler, timeout), preload)
