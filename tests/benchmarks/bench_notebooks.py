"""Benchmark of the notebooks: run time of each, as a ratio against a baseline notebook.

Run with ``python tests/benchmarks/bench_notebooks.py [--runs N]``. Not collected
by pytest. The baseline is a one-cell notebook that imports the project and
loads a design on the same kernel: kernel start-up and imports, measured in the
same run, so the ratio says what each notebook costs beyond them. Medians of
``--runs`` executions, interleaved (the machine is shared). The notebooks are
meant to run in seconds: about 45 s each at most on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

FOLDER = Path(__file__).resolve().parents[2] / "notebooks"
BASELINE = "from cagegrasp.design.hand import load_design\nd = load_design('maeda2012')"


def _kernel(base: Path) -> str:
    """A kernelspec of this interpreter, first on JUPYTER_PATH (as the test suite does)."""
    spec = base / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "cagegrasp bench kernel", "language": "python"}))
    os.environ["JUPYTER_PATH"] = str(base)
    os.environ["MPLBACKEND"] = "Agg"
    return "python3"


def _run(nb, kernel: str) -> float:
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=600, kernel_name=kernel,
                   resources={"metadata": {"path": str(FOLDER)}}).execute()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="executions of each notebook (median)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        kernel = _kernel(Path(tmp))
        base = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(BASELINE)])
        paths = sorted(FOLDER.glob("*.ipynb"))
        times = {"baseline": []} | {p.name: [] for p in paths}
        for _ in range(args.runs):  # interleaved rounds
            times["baseline"].append(_run(base, kernel))
            for p in paths:
                times[p.name].append(_run(nbformat.read(p, as_version=4), kernel))
    b = statistics.median(times["baseline"])
    print(f"{'notebook':<40} {'median s':>9} {'x baseline':>11}")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"{name:<40} {m:>9.2f} {m / b:>11.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
