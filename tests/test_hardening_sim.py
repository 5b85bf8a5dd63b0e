"""Hardening of the newest surfaces: the certification's record, simulate, codesign, the
library's entry points, bounded inputs, signals (mm, deg).

Each case states the independent figure it checks: a hand-built sequence of the exact
check's answers (a stub), MuJoCo's own limit on a body's inertia, a design scaled by a
known factor, the exit-code contract of the command line.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import ResourceLimitError
from cagegrasp.optimize import certify
from cagegrasp.optimize.problem import make_request

BASE = load_design("maeda2012")


# ----------------------------------------------------------------- the certification's record
@dataclasses.dataclass(frozen=True)
class _Answer:  # the fields certified_optimum reads and replaces
    q1: float
    q2: float
    foam: float
    margins: dict
    feasible: bool = True
    advice: str | None = None
    certified: dict | None = None
    solve_time_s: float = 0.0
    exact: object = None


class _Check:  # an exact check's answer at one pose and tolerance
    lo = hi = 40.0
    bound = lo_bound = fit_bound = escape_bound = 0.1
    pocket = True
    soft_bound = 0.0

    def __init__(self, pose, tol, verdict, soft_sup=None):
        self.pose, self.tol, self._verdict, self.soft_sup = pose, tol, verdict, soft_sup
        self.info = {"soft_witness": None if soft_sup is None else (1.0, 0.0, 5.0)}

    def verdict(self, r_min, r_max):
        return self._verdict

    def to_json(self, r_min, r_max):
        return {"pose": self.pose, "tolerance_of_check": self.tol, "verdict": self._verdict}


def test_the_certificate_belongs_to_the_answer_after_a_cut(monkeypatch):
    """undecided -> tighten -> fails -> cut -> new pose -> (finer check over the budget):
    the certificate reported is the new pose's, never the previous pose's."""
    A, B = (10.0, 20.0), (15.0, 25.0)
    script = {  # (pose, tolerance) -> the check's answer; None: over the budget
        (A, 0.25): _Check(A, 0.25, "undecided"),
        (A, 0.1): _Check(A, 0.1, "fails", soft_sup=45.0),
        (B, 0.25): _Check(B, 0.25, "undecided"),
        (B, 0.1): None,
    }
    calls = []

    def exact(design, q1, q2, foam, max_strain, tolerance, **budget):
        calls.append(((q1, q2), tolerance))
        ex = script[((q1, q2), tolerance)]
        if ex is None:
            raise ResourceLimitError("tolerance", tolerance, 3e9, 90.0, 2e9, 60.0, 0.2)
        return ex

    monkeypatch.setattr(certify, "exact_grasp_range", exact)
    monkeypatch.setattr(certify, "_witness_cut", lambda req, res, w: ("cut", 1e3))
    req = make_request(BASE, r_min=40.0, r_max=45.0, condition="sound")
    answers = iter([_Answer(*A, 20.0, {"soft_sound": 1.0}), _Answer(*B, 20.0, {"soft_sound": 1.0})])
    res = certify.certified_optimum(req, 0.25, lambda r: next(answers))
    # the sequence the loop must take, written out by hand
    assert calls == [(A, 0.25), (A, 0.1), (B, 0.25), (B, 0.1)]
    assert (res.q1, res.q2) == B
    assert res.certified["pose"] == B and res.certified["tolerance_of_check"] == 0.25
    assert res.certified["tolerance"] == 0.25 and res.exact.pose == B
    assert res.certified["verdict"] == "undecided" and res.feasible is False


# ----------------------------------------------------------------- helpers
import json  # noqa: E402
import os  # noqa: E402
import resource  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from cagegrasp.cli import main  # noqa: E402
from cagegrasp.exceptions import InputError, InvalidParameterError  # noqa: E402

mujoco = pytest.importorskip("mujoco")

POSE = ("--q1", "0", "--q2", "30")
MEMORY_LIMIT = 4_000_000 * 1024  #: ulimit -v 4000000 (KiB)


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str, start: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(start), err
    return err


def _limited(argv, timeout=60.0, **kw):
    """The command line in a fresh process under ``ulimit -v 4000000``: (rc, stderr, seconds)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "cagegrasp.cli", *argv], capture_output=True,
                       text=True, timeout=timeout, preexec_fn=limit, **kw)
    return p.returncode, p.stderr, time.monotonic() - t0


def scaled(design, k: float, name: str):
    """``design`` with every length times ``k`` (angles, max_strain and the stiffness kept)."""
    return design.replace(
        name=name, finger_base_radius=design.finger_base_radius * k,
        palm_plate_radius=design.palm_plate_radius * k, palm_thickness=design.palm_thickness * k,
        link_lengths=tuple(x * k for x in design.link_lengths), link_thickness=design.link_thickness * k,
        link_width=design.link_width * k, foam_bounds=tuple(x * k for x in design.foam_bounds),
        foam=design.foam * k)


# ----------------------------------------------------------------- simulate: hangs
def test_bisect_below_the_float_floor_is_refused_at_once(capsys):
    t0 = time.monotonic()
    code, _, err = _cli(capsys, "simulate", "maeda2012", *POSE, "--bisect", "--r-min", "39",
                        "--r-max", "40", "--tolerance", "1e-15")
    assert code == 2 and time.monotonic() - t0 < 10.0  # before the exact check and any test
    _one_line(err, "cagegrasp simulate: error: --tolerance = 1e-15 is invalid: must be at least 4e-08 mm")


def test_bisect_stops_at_the_floor(monkeypatch):
    """A stand-in caging test whose answer flips at an irrational radius: the bracket stops at
    BISECT_FLOOR x the radius, in about log2(1 / 1e-9) = 30 steps (not forever)."""
    from cagegrasp.sim import simulation

    edge = 39.0 + math.pi / 10.0
    monkeypatch.setattr(simulation, "caging_test", lambda *a, **k: type(
        "T", (), {"caged": a[3] >= edge})())
    b = simulation.bisect_escape(BASE, 0.0, 30.0, 39.0, 40.0, tolerance=40.0 * 1e-9)
    assert b.lo < edge <= b.hi and b.hi - b.lo <= 40e-9
    assert 2 + 20 <= b.tests <= 2 + 32


def test_start_search_is_independent_of_the_hand_size():
    """Geometric similarity: the hand and the ball times 10^4 put the start and its clearance
    at 10^4 times the original's, with the same number of distance queries."""
    from cagegrasp.sim import mjcf
    from cagegrasp.sim.simulation import caging_test

    big = scaled(BASE, 1e4, "maeda_x1e4")
    calls = []
    real = mjcf.MjHand.clearance

    def counted(self, data, geoms=None):
        calls.append(1)
        return real(self, data, geoms)

    mjcf.MjHand.clearance = counted
    try:
        small = caging_test(BASE, 0.0, 30.0, 42.5, trials=8, seconds=0.05)
        n_small = len(calls)
        calls.clear()
        t0 = time.monotonic()
        large = caging_test(big, 0.0, 30.0, 42.5e4, trials=8, seconds=0.05)
        wall = time.monotonic() - t0
    finally:
        mjcf.MjHand.clearance = real
    assert len(calls) <= 260 and len(calls) <= 2 * n_small + 60
    h_open_step = 1e4 * 1.0 / 20.0  # the fine step at 10^4 x is at most 1/20 of h_open/200
    assert large.start[2] == pytest.approx(1e4 * small.start[2], abs=1e4 * 0.05 + h_open_step)
    assert large.clearance == pytest.approx(1e4 * small.clearance, rel=1e-3)
    assert wall < 30.0


# ----------------------------------------------------------------- simulate: exit codes
def test_small_radius_is_simulated_and_below_the_floor_is_refused(capsys):
    code, out, err = _cli(capsys, "simulate", "maeda2012", *POSE, "--radius", "0.1", "--json")
    assert code == 1 and err == ""  # simulated: a 0.1 mm ball escapes the cage
    res = json.loads(out)
    assert res["caged"] is False and res["cage"][0]["escape_count"] == 8
    code, out, err = _cli(capsys, "simulate", "maeda2012", *POSE, "--radius", "0.01", "--test", "cage")
    assert code == 1 and "escapes 8/8" in out  # the smallest radius named below works
    code, _, err = _cli(capsys, "simulate", "maeda2012", *POSE, "--radius", "0.005")
    assert code == 2
    _one_line(err, "cagegrasp simulate: error: --radius = 0.005 is invalid: must be at least 0.01 mm")


def test_radius_above_the_bound_check_enforces_is_refused(capsys):
    from cagegrasp.design.validate import max_object_radius

    limit = max_object_radius(BASE)
    code, _, err_sim = _cli(capsys, "simulate", "maeda2012", *POSE, "--radius", f"{limit * 1.01}")
    code2, _, err_chk = _cli(capsys, "check", "maeda2012", *POSE, "--radius", f"{limit * 1.01}")
    assert code == code2 == 2
    assert err_sim.split("invalid:")[1] == err_chk.split("invalid:")[1]  # the same bound


def test_thin_links_are_simulated(tmp_path, capsys):
    thin = BASE.replace(name="thin", link_thickness=0.002, link_width=0.002, foam=0.0,
                        foam_bounds=(0.0, 1.0))
    path = tmp_path / "thin.toml"
    thin.save(path)
    code, out, err = _cli(capsys, "simulate", str(path), *POSE, "--radius", "40", "--test", "both")
    assert code in (0, 1) and err == "", err
    assert "caging test" in out and "grasp test" in out


def test_nul_in_a_design_name_is_bad_input(tmp_path, capsys):
    path = tmp_path / "nul.toml"
    path.write_text(BASE.to_dict() and (tomli_dump(dict(BASE.to_dict(), name="ma\x00eda"))))
    code, _, err = _cli(capsys, "simulate", str(path), *POSE, "--radius", "42.5")
    assert code == 2
    _one_line(err, "cagegrasp simulate: error: name = 'ma\\x00eda' is invalid: must be printable")
    with pytest.raises(InvalidParameterError, match="^name = "):
        BASE.replace(name="a\nb")


def tomli_dump(d):
    import tomli_w

    return tomli_w.dumps(d)


#: Runs the command line once its heavy imports are done, saying so on stdout first.
READY = ("import sys, mujoco, pinocchio, casadi, cagegrasp.sim.simulation, cagegrasp.optimize.codesign\n"
         "from cagegrasp.cli import main\n"
         "print('ready', flush=True)\n"
         "sys.exit(main(sys.argv[1:]))")


def _signalled(argv, sig, after: float):
    """(rc, stderr) of the command line sent ``sig`` ``after`` s into its command."""
    p = subprocess.Popen([sys.executable, "-c", READY, *argv], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(after)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    return p.returncode, err


def test_simulate_ctrl_c_and_sigterm_are_one_line():
    argv = ["simulate", "maeda2012", *POSE, "--radius", "42.5", "--trials", "256"]
    for sig, rc, word in ((signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")):
        code, err = _signalled(argv, sig, 1.5)  # 256 trials x 4 s simulated: still running
        assert code == rc, (sig, code, err)
        _one_line(err, f"cagegrasp simulate: {word}")


# ----------------------------------------------------------------- --out folders
def test_out_folders_hold_only_this_runs_files(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    base = ("simulate", "maeda2012", *POSE, "--radius", "42.5", "--out", str(out))
    monkeypatch.setattr("cagegrasp.sim.simulation.CAGE_SECONDS", 0.05)
    monkeypatch.setattr("cagegrasp.sim.simulation.HOLD_SECONDS", 0.05)
    monkeypatch.setattr("cagegrasp.sim.simulation.SHAKE_SECONDS", 0.05)
    assert _cli(capsys, *base, "--test", "both")[0] in (0, 1)
    assert (out / "model_cage.xml").exists()
    assert _cli(capsys, *base, "--test", "cage")[0] in (0, 1)
    assert sorted(p.name for p in out.iterdir()) == ["displacement.png", "model.xml", "trajectory.csv", "view.html"]
    # a diverged simulation leaves no folder behind
    from cagegrasp.exceptions import SolverError

    def diverge(*a, **k):
        raise SolverError("MuJoCo's simulation diverged at t = 0.01 s (a stand-in)")

    monkeypatch.setattr("cagegrasp.sim.simulation.simulate", diverge)
    code, _, err = _cli(capsys, "simulate", "maeda2012", *POSE, "--radius", "42.5", "--out",
                        str(tmp_path / "new"))
    assert code == 3 and not (tmp_path / "new").exists()


# ----------------------------------------------------------------- bounded inputs
def test_huge_design_and_bounds_files_are_refused_before_reading(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:  # 8 GB, sparse: nothing is written to the disk
        f.truncate(8 * 2 ** 30)
    rc, err, dt = _limited(["check", str(big), *POSE, "--radius", "42"])
    assert rc == 2 and dt < 30.0, err
    _one_line(err, "cagegrasp check: error: design file = ")
    assert "8589934592 bytes" in err and "at most 1048576" in err
    rc, err, dt = _limited(["codesign", "--base", "maeda2012", "--bounds", str(big), "--objects", "40"])
    assert rc == 2 and "--bounds = " in err and "at most 1048576" in err, err


def test_deeply_nested_toml_is_refused(tmp_path, capsys):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = _cli(capsys, "check", str(path), *POSE, "--radius", "42")
    assert code == 2
    _one_line(err, "cagegrasp check: error: design file = ")
    assert "nested deeper than 4 levels" in err
    path.write_text("name = 'x'\n[a.b.c.d.e]\nf = 1\n")  # tables count too
    assert _cli(capsys, "check", str(path), *POSE, "--radius", "42")[0] == 2


def test_sweep_specs_are_counted_before_they_are_expanded(tmp_path):
    rc, err, dt = _limited(["sweep", "maeda2012", "--r-min", "1:100000:1", "--r-max", "1:100000:1",
                            "--out", str(tmp_path / "s.csv")])
    assert rc == 2 and dt < 30.0, err
    _one_line(err, "cagegrasp sweep: error: sweep = 5000050000 is invalid: has 5000050000 cases")
    assert not (tmp_path / "s.csv").exists()


# ----------------------------------------------------------------- codesign
CODESIGN = ("codesign", "--base", "maeda2012", "--bounds", "design/codesign-example.toml")


@pytest.mark.parametrize("argv, start", [
    (["--objects", "1e7"], "--objects = 10000000 is invalid: must be at most"),
    (["--objects", "40", "--tolerance", "1e300"], "--tolerance = 1e+300 is invalid: must be at most"),
    (["--objects", "40", "--tolerance", "0.001"], "--tolerance = 0.001 is invalid: must be at least 0.01"),
    (["--objects", "40", "--scheduler", "123"], "--scheduler = '123' is invalid"),
    (["--objects", "40", "--scheduler", "ucx://127.0.0.1:8786"],
     "--scheduler = 'ucx://127.0.0.1:8786' is invalid: scheme ucx://"),
    (["--objects", "40", "--scheduler", "tls://127.0.0.1:8786"],
     "--scheduler = 'tls://127.0.0.1:8786' is invalid: scheme tls://"),
    (["--objects", "40", "--scheduler-timeout", "0"], "--scheduler-timeout = 0 is invalid"),
    (["--cover", "35", "55", "--poses", "99"], "--poses = 99 is invalid: must be a whole number from 1 to 12"),
    (["--objects", "40", "--starts", "0"], "--starts = 0 is invalid"),
])
def test_codesign_bad_input_is_exit_2_before_the_search(capsys, argv, start):
    t0 = time.monotonic()
    code, _, err = _cli(capsys, *CODESIGN, *argv)
    assert code == 2 and time.monotonic() - t0 < 15.0
    _one_line(err, "cagegrasp codesign: error: " + start)


def test_codesign_on_a_port_that_never_answers_fails_in_seconds(capsys, monkeypatch):
    import socket

    from cagegrasp.optimize import executor

    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        t0 = time.monotonic()
        code, _, err = _cli(capsys, *CODESIGN, "--objects", "40", "--starts", "1", "--no-exact",
                            "--scheduler", f"tcp://127.0.0.1:{srv.getsockname()[1]}")
    assert code == 3 and time.monotonic() - t0 < 15.0
    _one_line(err, "cagegrasp codesign: solver failure: cannot reach the dask cluster")
    assert "sent no handshake within 1 s" in err


def test_codesign_ctrl_c_is_one_line():
    code, err = _signalled([*CODESIGN, "--objects", "40-45,50", "--starts", "256"], signal.SIGINT, 3.0)
    assert code == 130, err
    # CasADi stops IPOPT itself and logs one warning line of its own, which cannot be turned
    # off; the command's own report is one line, and nothing else is printed
    lines = err.splitlines()
    assert "Traceback" not in err and lines[-1].startswith("cagegrasp codesign: interrupted")
    assert all('WARNING("KeyboardInterruptException")' in x for x in lines[:-1]) and len(lines) <= 2


# ----------------------------------------------------------------- the library's entry points
def _refused(fn, *args, field, **kwargs):
    with pytest.raises(InputError) as err:
        fn(*args, **kwargs)
    assert getattr(err.value, "field", None) == field, err.value
    assert "--" not in str(err.value).split(" is invalid")[0]  # the library names its argument
    return str(err.value)


def test_library_entry_points_validate_their_arguments():
    from cagegrasp.design.bounds import load_bounds, parse_bounds
    from cagegrasp.kinematics.exact import exact_grasp_range
    from cagegrasp.optimize.codesign import make_problem
    from cagegrasp.optimize.optimizer import optimize
    from cagegrasp.optimize.select import select_pose
    from cagegrasp.sim.simulation import bisect_escape, caging_test, grasp_test, simulate

    _refused(simulate, None, 0, 30, 42.5, field="design")
    _refused(caging_test, 3.5, 0, 30, 42.5, field="design")
    _refused(grasp_test, BASE, 0, 30, 42.5, foam_stiffness=-1, field="foam_stiffness")
    _refused(grasp_test, BASE, 0, 30, 42.5, foam_stiffness=1e300, field="foam_stiffness")
    _refused(caging_test, BASE, 0, 30, 42.5, seconds="1", field="seconds")
    _refused(simulate, BASE, 0, 30, 42.5, record="no", field="record")
    _refused(simulate, BASE, 0, 30, 42.5, trials=8.0, field="trials")
    _refused(simulate, BASE, 0, 30, 42.5, test="Cage", field="test")
    _refused(bisect_escape, BASE, 0, 30, 39.0, 40.0, tolerance=1e-15, field="tolerance")
    _refused(select_pose, BASE, radius=42.5, exact="yes", field="exact")
    _refused(optimize, BASE, radius=42.5, max_iter=-5, field="max_iter")
    _refused(optimize, BASE, radius=42.5, max_iter=2.5, field="max_iter")
    _refused(exact_grasp_range, BASE, 0, 30, method="Full", field="method")
    b = load_bounds("design/codesign-example.toml", BASE)
    _refused(make_problem, BASE, None, objects="40", field="bounds")
    _refused(make_problem, BASE, b, objects=[(40, "45")], field="objects")
    _refused(make_problem, BASE, b, objects="40", starts=True, field="starts")
    _refused(make_problem, 12, b, objects="40", field="base")
    _refused(parse_bounds, None, BASE, field="bounds")
    _refused(parse_bounds, {"foam": [0, True]}, BASE, field="foam max")
    # accepted: a design's name, a bounds mapping, single radii, numpy numbers
    pb = make_problem("maeda2012", {"foam": [0.0, 40.0]}, objects=[40, (41, np.float64(45))],
                      starts=np.int64(2))
    assert pb.ranges == ((40.0, 40.0), (41.0, 45.0)) and pb.starts == 2
    res = caging_test("maeda2012", np.float64(0), np.int64(30), np.float32(42.5), trials=np.int64(8),
                      seconds=np.float64(0.05), record=np.bool_(False))
    assert res.radius == 42.5


def test_messages_echo_twelve_digits_at_most(capsys):
    code, _, err = _cli(capsys, "check", "maeda2012", "--q1", "-20.000001", "--q2", "30", "--radius", "42")
    assert code == 2
    _one_line(err, "cagegrasp check: error: q1 = -20.000001 deg is outside the joint limits [-20, 60] deg")
    code, _, err = _cli(capsys, "simulate", "maeda2012", *POSE, "--radius", "4" * 400)
    assert code == 2 and len(err) < 300 and "4" * 20 not in err
    with pytest.raises(InvalidParameterError) as e:
        BASE.replace(link_width=10 ** 400)
    assert "an integer of 401 digits" in str(e.value)


def test_dask_address_from_the_environment_is_named_as_such(capsys, monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tls://127.0.0.1:1")
    code, _, err = _cli(capsys, *CODESIGN, "--objects", "40", "--starts", "1", "--no-exact")
    assert code == 2
    _one_line(err, "cagegrasp codesign: error: DASK_SCHEDULER_ADDRESS = 'tls://127.0.0.1:1' is invalid")


def test_optimize_out_that_cannot_be_written_is_exit_3(tmp_path, capsys, monkeypatch):
    import errno
    from pathlib import Path

    real = Path.write_text

    def full(self, *a, **k):
        if self.name == "hand.urdf":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    code, _, err = _cli(capsys, "optimize", "maeda2012", "--radius", "42", "--no-certify", "--out",
                        str(tmp_path / "o"))
    assert code == 3
    _one_line(err, "cagegrasp optimize: error: --out = ")
    assert "No space left on device" in err


def test_a_sweep_stopped_by_sigterm_keeps_its_rows(tmp_path):
    out = tmp_path / "s.csv"
    # 57 cases, about 22 s on an idle machine: still running when the signal comes at 4 s
    # (15 cases took 6-7 s once the exact check got faster: too close to 4 s under load)
    code, err = _signalled(["sweep", "maeda2012", "--radius", "38:52:0.25", "--foam", "27", "--out",
                            str(out)], signal.SIGTERM, 4.0)
    assert code == 143, err
    lines = err.splitlines()
    assert lines[-1] == "cagegrasp sweep: terminated (SIGTERM); nothing more written", err
    from cagegrasp.studies.sweep import read_rows
    from cagegrasp.studies.sweep_file import row_is_valid

    rows = read_rows(out) if out.exists() else []
    assert all(row_is_valid(list(r.values()), list(r)) for r in rows)  # whole rows only
    assert not (tmp_path / ".s.csv.lock").exists()  # the lock is released on the way out
