"""What an idle 2-worker LocalCluster costs in CPU: Dask's defaults against the executor's (``python tests/benchmarks/bench_cluster_idle.py``).

For each setting, a fresh ``LocalCluster(n_workers=2, threads_per_worker=1)`` on
127.0.0.1 is started, left idle for ``--seconds`` (default 20), and the CPU
seconds spent meanwhile by the client process (scheduler and nannies included)
and by each worker are printed, with the worker's start-up CPU. The settings:

* ``dask defaults``: spawned workers, Dask's periodic callbacks;
* ``executor``: :data:`cagegrasp.optimize.executor.CLUSTER_CONFIG` (forked
  workers, the tick at 500 ms, no profiler, slower monitors, no stealing).

Each setting runs in its own interpreter (the forkserver is per process). Not
collected by pytest.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_CHILD = r"""
import json, os, resource, sys, time

def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

def main():
    import dask
    from distributed import Client, LocalCluster
    from cagegrasp.optimize.executor import CLUSTER_CONFIG
    config = CLUSTER_CONFIG if sys.argv[1] == "executor" else {}
    with dask.config.set(config):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=":0", host="127.0.0.1")
        client = Client(cluster)
        client.wait_for_workers(2)
        start = client.run(cpu)
        c0 = cpu()
        time.sleep(float(sys.argv[2]))
        end = client.run(cpu)
        c1 = cpu()
        client.close()
        cluster.close()
    print(json.dumps({"client": c1 - c0, "workers": [end[k] - start[k] for k in sorted(end)],
                      "worker_start": [start[k] for k in sorted(start)]}))

if __name__ == "__main__":
    main()
"""


def measure(setting: str, seconds: float) -> dict:
    """``{client, workers, worker_start}`` CPU seconds of one idle cluster."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", _CHILD, setting, str(seconds)], capture_output=True,
                          text=True, env=env, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f"{setting}: failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args(argv)
    print(f"an idle 2-worker LocalCluster for {args.seconds:g} s, {os.cpu_count()} CPUs")
    print("| setting | client CPU s | worker CPU s | all CPU s | worker start CPU s |")
    print("|---|---|---|---|---|")
    out = []
    for setting in ("dask defaults", "executor"):
        m = measure("executor" if setting == "executor" else "defaults", args.seconds)
        total = m["client"] + sum(m["workers"])
        print(f"| {setting} | {m['client']:.2f} | {', '.join(f'{w:.2f}' for w in m['workers'])} | "
              f"{total:.2f} | {', '.join(f'{w:.2f}' for w in m['worker_start'])} |")
        out.append(dict(m, setting=setting, total=total))
    return out


if __name__ == "__main__":
    main()
