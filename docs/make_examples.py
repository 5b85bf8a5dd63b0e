#!/usr/bin/env python3
"""Every sample output of the README and of docs/*.md, produced by running its command.

An example in a Markdown file is a marker line followed by a fenced block::

    <!-- example: cagegrasp check maeda2012 --q1 0 --q2 30 --radius 42.5 --json -->
    ```json
    ...the command's output...
    ```

``python docs/make_examples.py`` runs each marker's command (``python -m cagegrasp ...`` in a
temporary folder, so ``--out`` files land there; a path of this repository in the command is
taken from it) and writes its output into the block: a ``json`` block gets the JSON with every
number rounded to :data:`DIGITS` decimals, any other block ``$ COMMAND`` and the printed text.
``--check`` writes nothing and exits 1 if a block differs. ``--quick`` takes only the commands
of :data:`QUICK` (about a second each): the test suite runs those
(``tests/test_doc_examples.py``) and compares the numbers to their printed precision, so no
sample goes stale; the others (solves, sweeps, simulations) are made by this script alone.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = ("README.md", "docs/cli.md", "docs/library.md")
MARKER = re.compile(r"^<!-- example: (?P<cmd>.+?) -->\n```(?P<kind>\w*)\n(?P<body>.*?)^```$", re.M | re.S)
DIGITS = 3
#: The commands the suite re-runs (no solver, no simulation: about a second each).
QUICK = ("designs", "check", "check2d", "object", "export-urdf")
#: Keys and words of values that change from run to run (times): never compared.
VOLATILE = re.compile(r"solve_time_s|seconds|\btime\b|wall|\bs\)|\d+(\.\d+)? s\b")


def _round(obj):
    if isinstance(obj, float):
        return round(obj, DIGITS) + 0.0   # -0.0 prints as 0.0
    if isinstance(obj, list):
        return [_round(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    return obj


def dumps(obj, indent: str = "") -> str:
    """JSON with two-space indents, every list of scalars (a vector, a matrix row) on one line."""
    inner = indent + "  "
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(k)}: {dumps(v, inner)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(obj, list) and obj and any(isinstance(v, (dict, list)) for v in obj):
        if all(isinstance(v, list) and not any(isinstance(u, (dict, list)) for u in v) for v in obj):
            rows = [inner + json.dumps(v) for v in obj]   # a matrix: one row a line
        else:
            rows = [inner + dumps(v, inner) for v in obj]
        return "[\n" + ",\n".join(rows) + "\n" + indent + "]"
    return json.dumps(obj)


def _one(argv: list[str], tmp: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if argv[0] == "cagegrasp":
        args = [str(ROOT / a) if "/" in a and (ROOT / a).exists() else a for a in argv[1:]]
        argv = [sys.executable, "-m", "cagegrasp", *args]
    return subprocess.run(argv, cwd=tmp, env=env, capture_output=True, text=True, timeout=900)


def run(cmd: str, kind: str) -> str:
    """The block's text for ``cmd`` (module docstring): ``A ; B`` runs both in one folder (a
    command after a ``cagegrasp`` one, e.g. ``head -3 study.csv``, reads what it wrote)."""
    text = []
    with tempfile.TemporaryDirectory(prefix="cagegrasp-example-") as tmp:
        for part in cmd.split(" ; "):
            out = _one(shlex.split(part), tmp)
            if out.returncode not in (0, 1):
                raise SystemExit(f"{part}: exit {out.returncode}: {out.stderr.strip()}")
            if kind == "json":
                return dumps(_round(json.loads(out.stdout))) + "\n"
            text.append(f"$ {part}\n{out.stdout}")
    return "".join(text)


def examples(text: str):
    """``(match, command, kind)`` of every example in a Markdown text."""
    for m in MARKER.finditer(text):
        yield m, m.group("cmd"), m.group("kind")


def quick(cmd: str) -> bool:
    return all(shlex.split(part)[:2][-1] in QUICK for part in cmd.split(" ; "))


NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def same(shown: str, fresh: str) -> list[str]:
    """The lines where ``fresh`` differs from ``shown`` beyond the printed precision (each number
    within half a unit of its last printed digit; times are not compared)."""
    bad = []
    a, b = shown.splitlines(), fresh.splitlines()
    if len(a) != len(b):
        return [f"{len(a)} lines shown, {len(b)} now"]
    for x, y in zip(a, b):
        if VOLATILE.search(x):
            continue
        if NUMBER.sub("#", x) != NUMBER.sub("#", y):
            bad.append(f"{x!r} != {y!r}")
            continue
        for u, v in zip(NUMBER.findall(x), NUMBER.findall(y)):
            decimals = len(u.split(".")[1].split("e")[0]) if "." in u else 0
            if "e" in u.lower() or abs(float(u) - float(v)) > 0.5 * 10.0 ** -decimals + 1e-12:
                if u != v:
                    bad.append(f"{x!r}: {u} != {v}")
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 on a stale block")
    ap.add_argument("--quick", action="store_true", help="only the commands of QUICK")
    args = ap.parse_args(argv)
    stale = 0
    for name in FILES:
        path = ROOT / name
        text = path.read_text(encoding="utf-8")
        parts, last = [], 0
        for m, cmd, kind in examples(text):
            if args.quick and not quick(cmd):
                continue
            fresh = run(cmd, kind)
            print(f"{name}: {cmd}", flush=True)
            if fresh != m.group("body"):
                stale += 1
            start = m.start("body")
            parts += [text[last:start], fresh]
            last = m.end("body")
        new = "".join(parts) + text[last:]
        if not args.check and new != text:
            path.write_text(new, encoding="utf-8")
    print(f"{stale} example(s) {'differ' if args.check else 'rewritten'}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
