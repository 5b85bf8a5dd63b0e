"""A reader that goes away (``cagegrasp designs | head -1``): the command exits quietly with
141 (128 + SIGPIPE, as a shell reports a process killed by SIGPIPE), no message, no traceback.

A real pipe: the child's standard output is a pipe whose read end this process closes
before the child (a fresh interpreter, a second or so of imports) writes anything, so
its first write fails with EPIPE every time."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from cagegrasp.cli.app import EXIT_BROKEN_PIPE


def _run_into_closed_pipe(*argv: str, unbuffered: bool = False) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    env.update(OMP_NUM_THREADS="1", **({"PYTHONUNBUFFERED": "1"} if unbuffered else {}))
    proc = subprocess.Popen([sys.executable, "-m", "cagegrasp", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)
    proc.stdout.close()  # the reader is gone before the first line is written
    try:
        err = proc.stderr.read()
        code = proc.wait(timeout=120)
    finally:
        proc.kill()
        proc.stderr.close()
    return subprocess.CompletedProcess(proc.args, code, None, err.decode())


def test_exit_code_is_128_plus_sigpipe():
    import signal
    assert EXIT_BROKEN_PIPE == 128 + signal.SIGPIPE == 141


@pytest.mark.parametrize("unbuffered", [False, True], ids=["buffered", "unbuffered"])
@pytest.mark.parametrize("argv", [("designs",), ("designs", "--json")])
def test_closed_stdout_exits_quietly(argv, unbuffered):
    """Buffered, the failure comes at the command's final flush; unbuffered
    (``PYTHONUNBUFFERED``), at its first print: 141 and silence either way."""
    run = _run_into_closed_pipe(*argv, unbuffered=unbuffered)
    assert (run.returncode, run.stderr) == (141, "")


@pytest.mark.parametrize("unbuffered", [False, True], ids=["buffered", "unbuffered"])
def test_help_into_a_closed_pipe_is_quiet(unbuffered):
    """``--help``: argparse itself drops a failed write (exit 0 when the write is
    unbuffered); buffered, the flush fails in :func:`main` (141). Never a message, never
    the interpreter's "Exception ignored" at exit (its exit 120)."""
    run = _run_into_closed_pipe("--help", unbuffered=unbuffered)
    assert run.stderr == ""
    assert run.returncode == (0 if unbuffered else 141)


def test_an_open_pipe_is_read_whole():
    """The control: the same command read to its end exits 0 with every design listed."""
    run = subprocess.run([sys.executable, "-m", "cagegrasp", "designs"], capture_output=True,
                         text=True, timeout=120, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert run.returncode == 0 and run.stderr == ""
    assert "maeda2012:" in run.stdout
