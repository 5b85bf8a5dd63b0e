"""One executor for every embarrassingly parallel loop: in process, or on Dask distributed.

``codesign``'s multistart and ``sweep``'s cases run through :func:`executor`:

* ``jobs=1`` (the default): every task in this process, in order;
* ``jobs=N``: a :class:`dask.distributed.LocalCluster` of ``N`` worker processes
  with one thread each (the solvers are not thread-safe and hold the GIL);
* ``scheduler=ADDRESS`` (or the environment variable ``DASK_SCHEDULER_ADDRESS``):
  connect to an existing cluster (``dask scheduler`` + ``dask worker``).

A task is a module-level function and picklable *numbers* (frozen dataclasses
of floats, tuples, strings): no CasADi object crosses a process boundary. Each
worker process builds its solvers on its first task and keeps them (the
per-structure caches of :mod:`cagegrasp.kinematics.parametric` and
:mod:`cagegrasp.optimize.nlp` are per process), so a worker pays the build once.

:meth:`Executor.run` yields ``(index, result)`` in *task order* whatever the
order of completion, so a caller that reduces or writes in that order gets the
same answer with any number of workers. A worker that dies mid-task (killed,
out of memory) loses nothing: the scheduler resubmits its tasks to the other
workers. A task whose workers died more than :data:`ALLOWED_FAILURES` times in
a row (a task that kills its worker), or that raised, is reported as a
:class:`~cagegrasp.exceptions.ExecutorError` naming the task; so is a cluster
left without any worker for :data:`NO_WORKERS_S` (never a silent hang).
"""

from __future__ import annotations

import os
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from cagegrasp.exceptions import ExecutorError, InvalidParameterError

ENV_ADDRESS = "DASK_SCHEDULER_ADDRESS"
#: Worker deaths a task survives before it is reported: Dask resubmits it after each.
ALLOWED_FAILURES = 2
CONNECT_TIMEOUT_S = 10.0   #: how long to try to reach a scheduler
NO_WORKERS_S = 60.0        #: a cluster without a worker this long is a failure, not a wait
POLL_S = 2.0               #: how often a waiting run looks at the cluster
#: The LocalCluster's workers start without Dask's default ``MALLOC_TRIM_THRESHOLD_=65536``
#: (None unsets it; the one-thread BLAS/OpenMP defaults stay). A fixed trim threshold turns
#: off glibc's dynamic mmap threshold, so every array above 128 KiB is mapped and unmapped
#: on each use: a 5-case sweep in one process took 4.1 s of system time with it, 0.4 s without.
WORKER_ENVIRON = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


@dataclass(frozen=True)
class ExecutorSpec:
    """Where tasks run: ``jobs`` local processes, or the cluster at ``scheduler``."""

    jobs: int = 1
    scheduler: str | None = None

    @property
    def in_process(self) -> bool:
        return self.scheduler is None and self.jobs == 1

    def describe(self) -> str:
        if self.scheduler:
            return f"dask cluster at {self.scheduler}"
        return "in process" if self.jobs == 1 else f"LocalCluster of {self.jobs} worker processes"


def executor_spec(jobs=None, scheduler: str | None = None) -> ExecutorSpec:
    """Validate ``jobs`` / ``scheduler`` (``--jobs``, ``--scheduler``); the environment's
    :data:`ENV_ADDRESS` is used when neither is given."""
    if jobs is not None and scheduler:
        raise InvalidParameterError("--jobs", jobs, "give --jobs or --scheduler, not both")
    if scheduler is None and jobs is None:
        scheduler = os.environ.get(ENV_ADDRESS) or None
    if scheduler is not None:
        return ExecutorSpec(1, _check_address(scheduler))
    j = 1 if jobs is None else jobs
    if isinstance(j, bool) or not isinstance(j, int) or j < 1:
        raise InvalidParameterError("--jobs", jobs, "must be a whole number of at least 1")
    if j > 256:
        raise InvalidParameterError("--jobs", jobs, "at most 256 local worker processes")
    return ExecutorSpec(j, None)


def _check_address(scheduler) -> str:
    """A scheduler address Dask can parse (``tcp://HOST:PORT``, ``HOST:PORT``, ``tls://...``)."""
    allowed = "must be a scheduler address such as tcp://127.0.0.1:8786"
    s = str(scheduler).strip()
    if not s or any(c.isspace() for c in s):
        raise InvalidParameterError("--scheduler", scheduler, allowed)
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(s)
        if scheme in ("tcp", "tls"):
            host, port = parse_host_port(loc, default_port=8786)
            if not host or not 0 < int(port) < 65536:
                raise ValueError(s)
    except (ValueError, TypeError):
        raise InvalidParameterError("--scheduler", scheduler, allowed) from None
    return s


class Executor:
    """Runs tasks per an :class:`ExecutorSpec`; a context manager (the cluster lives inside)."""

    def __init__(self, spec: ExecutorSpec):
        self.spec = spec
        self._client = None
        self._cluster = None

    def __enter__(self) -> "Executor":
        if self.spec.in_process:
            return self
        import dask
        from distributed import Client, LocalCluster

        try:
            if self.spec.scheduler:
                self._client = Client(self.spec.scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            else:
                with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                                      **WORKER_ENVIRON}):
                    self._cluster = LocalCluster(n_workers=self.spec.jobs, threads_per_worker=1,
                                                 processes=True, dashboard_address=":0",
                                                 host="127.0.0.1")
                    self._client = Client(self._cluster)
        except (OSError, TimeoutError, ValueError) as exc:
            self.__exit__(None, None, None)
            raise ExecutorError(f"cannot reach the {self.spec.describe()}: {exc}") from None
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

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
                yield i, fn(a)
            return
        from distributed import wait

        run = uuid.uuid4().hex  # keys unique per run: a key is never a finished task's of another run
        futures = self._client.map(fn, list(args), pure=False, key=[
            f"{getattr(fn, '__name__', 'task')}-{run}-{i}" for i in range(len(args))])
        index = {f.key: i for i, f in enumerate(futures)}
        done: dict[int, Any] = {}
        nxt = 0
        pending = set(futures)
        idle_since = None
        try:
            while pending:
                try:
                    finished, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    finished = set()
                if not finished:  # nothing finished: is anyone left to run it?
                    if self._client.nthreads():
                        idle_since = None
                    elif idle_since is None:
                        idle_since = time.monotonic()
                    elif time.monotonic() - idle_since > NO_WORKERS_S:
                        raise ExecutorError(f"no worker left on the {self.spec.describe()} for "
                                            f"{NO_WORKERS_S:g} s; {len(pending)} tasks not run")
                    continue
                for fut in sorted(finished, key=lambda f: index[f.key]):
                    i = index[fut.key]
                    try:
                        done[i] = fut.result()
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


def executor(jobs=None, scheduler: str | None = None) -> Executor:
    """An :class:`Executor` from ``--jobs`` / ``--scheduler`` values (validated)."""
    return Executor(executor_spec(jobs, scheduler))
