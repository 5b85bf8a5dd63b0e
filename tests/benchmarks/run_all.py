"""Run every benchmark script of this folder (``make bench``); not part of the test suite.

Each ``bench_*.py`` prints its own table of medians and ratios against a baseline
measured in the same run.
"""

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    scripts = sorted(HERE.glob("bench_*.py"))
    if not scripts:
        sys.exit("no benchmark scripts found")
    for script in scripts:
        print(f"\n=== {script.name} ===", flush=True)
        runpy.run_path(str(script), run_name="__main__")
