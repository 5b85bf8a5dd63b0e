"""Adversarial cases over simulate, codesign, sweep, design files, the cluster and the library,
as a new user would try them. Usage: python tests/benchmarks/adversarial_cases.py OUT.json
(PYTHONPATH selects the version: an older checkout installed elsewhere gives a 'before');
python tests/benchmarks/adversarial_table.py BEFORE.json AFTER.json prints the table.

Each CLI case runs in a fresh process under ulimit -v 4000000 with a 60 s timeout; the
library cases run in one process, each under a 60 s alarm. Outcome classes: traceback
(a Python traceback or an 'internal error' line), hang (timeout), wrong exit code (not the
expected one), nonsense accepted (bad input that ran: exit 0/1, or a library call that
returned).
"""
import json
import resource
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

PY = sys.executable
LIMIT = 4_000_000 * 1024
TMP = Path(tempfile.mkdtemp(prefix="cagegrasp-adversarial-"))
POSE = ["--q1", "0", "--q2", "30"]
CD = ["codesign", "--base", "maeda2012", "--bounds",
      str(Path(__file__).resolve().parents[2] / "design" / "codesign-example.toml")]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def setup():
    import tomli_w

    from cagegrasp.design.hand import load_design

    d = load_design("maeda2012")
    (TMP / "nul.toml").write_text(tomli_w.dumps(dict(d.to_dict(), name="ma\x00eda")))
    (TMP / "deep.toml").write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with open(TMP / "big.toml", "wb") as f:
        f.truncate(8 * 2 ** 30)
    k = 1e4
    big = d.replace(name="maeda_x1e4", finger_base_radius=d.finger_base_radius * k,
                    palm_plate_radius=d.palm_plate_radius * k, palm_thickness=d.palm_thickness * k,
                    link_lengths=tuple(x * k for x in d.link_lengths),
                    link_thickness=d.link_thickness * k, link_width=d.link_width * k,
                    foam_bounds=tuple(x * k for x in d.foam_bounds), foam=d.foam * k)
    big.save(TMP / "huge.toml")
    thin = d.replace(name="thin", link_thickness=0.002, link_width=0.002, foam=0.0,
                     foam_bounds=(0.0, 1.0))
    thin.save(TMP / "thin.toml")
    (TMP / "deepb.toml").write_text("foam = " + "[" * 5000 + "]" * 5000 + "\n")
    (TMP / "both").mkdir()


# (surface, argv, expected exit codes)
def cli_cases(silent, idle):
    s = "simulate"
    out = [
        (s, [s, "maeda2012", *POSE, "--bisect", "--r-min", "39", "--r-max", "40", "--tolerance", "1e-15"], {2}),
        (s, [s, str(TMP / "huge.toml"), *POSE, "--radius", "425000", "--test", "cage"], {0, 1}),
        (s, [s, "maeda2012", *POSE, "--radius", "0.1"], {0, 1, 2}),
        (s, [s, "maeda2012", *POSE, "--radius", "0.05"], {0, 1, 2}),
        (s, [s, "maeda2012", *POSE, "--radius", "0.001"], {2}),
        (s, [s, str(TMP / "thin.toml"), *POSE, "--radius", "40"], {0, 1, 2}),
        (s, [s, str(TMP / "nul.toml"), *POSE, "--radius", "42.5"], {2}),
        (s, [s, "maeda2012", *POSE, "--radius", "1e5"], {2}),
        (s, [s, "maeda2012", *POSE, "--radius", "4" * 400], {2}),
        (s, [s, "maeda2012", *POSE, "--radius", "42.5", "--foam-stiffness", "1e300"], {2}),
        (s, [s, "maeda2012", *POSE, "--radius", "42.5", "--foam-stiffness", "1e4"], {2}),
        (s, [s, "maeda2012", *POSE, "--r-min", "39", "--r-max", "40", "--bisect", "--tolerance", "0"], {2}),
        (s, [s, "maeda2012", *POSE, "--radius", "42.5", "--trials", "3"], {2}),
        (s, [s, "maeda2012", "--q1", "-20.000001", "--q2", "30", "--radius", "42.5"], {2}),
        (s, [s, "maeda2012", *POSE, "--radius", "42.5", "--test", "cage", "--out", str(TMP / "both")], {0, 1}),
        ("design files", ["check", str(TMP / "deep.toml"), *POSE, "--radius", "42"], {2}),
        ("design files", ["check", str(TMP / "big.toml"), *POSE, "--radius", "42"], {2}),
        ("design files", ["check", str(TMP / "nul.toml"), *POSE, "--radius", "42"], {2}),
        ("design files", [*CD[:3], "--bounds", str(TMP / "big.toml"), "--objects", "40"], {2}),
        ("design files", [*CD[:3], "--bounds", str(TMP / "deepb.toml"), "--objects", "40"], {2}),
        ("sweep", ["sweep", "maeda2012", "--r-min", "1:100000:1", "--r-max", "1:100000:1", "--out", str(TMP / "big.csv")], {2}),
        ("sweep", ["sweep", "maeda2012", "--radius", "40", "--foam", "27", "--scheduler", "ucx://127.0.0.1:1", "--out", str(TMP / "u.csv")], {2}),
        ("sweep", ["sweep", "maeda2012", "--radius", "40", "--foam", "27", "--tolerance", "1e300", "--out", str(TMP / "t.csv")], {2}),
        ("codesign", [*CD, "--objects", "1e7", "--starts", "1", "--no-exact"], {2}),
        ("codesign", [*CD, "--objects", "40", "--tolerance", "1e300", "--starts", "1"], {2}),
        ("codesign", [*CD, "--objects", "40", "--scheduler", "123"], {2}),
        ("codesign", [*CD, "--objects", "40", "--scheduler", "ucx://127.0.0.1:8786"], {2}),
        ("codesign", [*CD, "--objects", "40", "--scheduler", "tls://127.0.0.1:8786"], {2}),
        ("codesign", [*CD, "--objects", "40", "--scheduler", "tcp://1.2.3:8786"], {2}),
        ("codesign", [*CD, "--objects", "40", "--starts", "99999"], {2}),
        ("codesign", [*CD, "--cover", "35", "55", "--poses", "0"], {2}),
        ("codesign", [*CD, "--objects", "40", "--max-strain", "nan"], {2}),
        ("cluster", [*CD, "--objects", "40", "--starts", "1", "--no-exact", "--scheduler", silent], {3}),
        ("cluster", [*CD, "--objects", "40", "--starts", "1", "--no-exact", "--scheduler", idle], {3}),
    ]
    return out


def run_cli(argv, timeout=60):
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))

    t0 = time.monotonic()
    try:
        p = subprocess.run([PY, "-m", "cagegrasp.cli", *argv], capture_output=True, text=True,
                           timeout=timeout, preexec_fn=limit, cwd=TMP)
        return p.returncode, p.stderr, time.monotonic() - t0, False
    except subprocess.TimeoutExpired as e:
        err = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
        return None, err, time.monotonic() - t0, True


LIB = r'''
import json, signal, sys, numpy as np
from cagegrasp.exceptions import InputError
from cagegrasp.design.hand import load_design
B = load_design("maeda2012")
def alarm(*a): raise TimeoutError("hang")
signal.signal(signal.SIGALRM, alarm)
cases = {
 "simulate(None design)": "from cagegrasp.sim.simulation import simulate; simulate(None, 0, 30, 42.5)",
 "simulate(design name)": "from cagegrasp.sim.simulation import simulate; simulate('maeda2012', 0, 30, 42.5, test='cage')",
 "caging_test(name)": "from cagegrasp.sim.simulation import caging_test; caging_test('maeda2012', 0, 30, 42.5)",
 "grasp_test(foam_stiffness=-1)": "from cagegrasp.sim.simulation import grasp_test; grasp_test(B, 0, 30, 42.5, foam_stiffness=-1)",
 "grasp_test(foam_stiffness=1e300)": "from cagegrasp.sim.simulation import grasp_test; grasp_test(B, 0, 30, 42.5, foam_stiffness=1e300)",
 "optimize(max_iter=-5)": "from cagegrasp.optimize import optimize; optimize(B, radius=42, max_iter=-5)",
 "optimize(max_iter=2.5)": "from cagegrasp.optimize import optimize; optimize(B, radius=42, max_iter=2.5, certify=False)",
 "exact(method='Full')": "from cagegrasp.kinematics.exact import exact_grasp_range; exact_grasp_range(B, 0, 30, method='Full')",
 "codesign(base='maeda2012' str, dict bounds)": "from cagegrasp.optimize.codesign import make_problem; make_problem('maeda2012', {'foam': [0, 40]}, objects='40')",
 "codesign(bounds=None)": "from cagegrasp.optimize.codesign import make_problem; make_problem(B, None, objects='40')",
 "codesign(objects=[40])": "from cagegrasp.optimize.codesign import make_problem; from cagegrasp.design.bounds import parse_bounds; make_problem(B, parse_bounds({}, B), objects=[40])",
 "caging_test(seconds='1')": "from cagegrasp.sim.simulation import caging_test; caging_test(B, 0, 30, 42.5, seconds='1')",
 "simulate(record='no')": "from cagegrasp.sim.simulation import simulate; simulate(B, 0, 30, 42.5, test='cage', record='no')",
 "select_pose(exact='yes')": "from cagegrasp.optimize import select_pose; select_pose(B, radius=42.5, exact='yes')",
 "simulate(radius above check's bound)": "from cagegrasp.sim.simulation import simulate; simulate(B, 0, 30, 5000.0, test='cage')",
 "bisect(np.float64 radii)": "from cagegrasp.sim.simulation import bisect_escape; bisect_escape(B, 0, 30, np.float64(30), np.float64(45), tolerance=np.float64(20))",
 "executor_spec(np.int64 jobs)": "from cagegrasp.optimize.executor import executor_spec; executor_spec(jobs=np.int64(2))",
 "parse_bounds(None)": "from cagegrasp.design.bounds import parse_bounds; parse_bounds(None, B)",
 "simulate(trials=8.0)": "from cagegrasp.sim.simulation import simulate; simulate(B, 0, 30, 42.5, trials=8.0, test='cage')",
 "simulate(test='Cage')": "from cagegrasp.sim.simulation import simulate; simulate(B, 0, 30, 42.5, test='Cage')",
 "run_sweep(exact='yes')": "from cagegrasp.studies.sweep import run_sweep, make_cases; import tempfile, os; run_sweep(B, make_cases([40.0], None, None, [(27.0, 27.0)], [0.8]), os.path.join(tempfile.mkdtemp(), 's.csv'), exact='yes')",
}
# expected: 'input' (an InputError), 'ok' (accepted and runs)
expect = {k: "input" for k in cases}
for k in ("simulate(design name)", "caging_test(name)", "codesign(base='maeda2012' str, dict bounds)",
          "codesign(objects=[40])", "bisect(np.float64 radii)", "executor_spec(np.int64 jobs)"):
    expect[k] = "ok"
out = {}
for k, code in cases.items():
    signal.alarm(60)
    try:
        exec(code, dict(B=B, np=np))
        got = "ok"
    except InputError as e:
        got = "input"
    except TimeoutError:
        got = "hang"
    except Exception as e:
        got = "raw " + type(e).__name__
    finally:
        signal.alarm(0)
    out[k] = (expect[k], got)
print("RESULT " + json.dumps(out))
'''


def main():
    setup()
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    conns = []
    threading.Thread(target=lambda: [conns.append(silent.accept()) for _ in range(8)], daemon=True).start()
    port = free_port()
    sched = subprocess.Popen([PY, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(5)
    rows = []
    try:
        for surface, argv, expected in cli_cases(f"tcp://127.0.0.1:{silent.getsockname()[1]}",
                                                  f"tcp://127.0.0.1:{port}"):
            rc, err, dt, hang = run_cli(argv)
            tb = "Traceback" in err or "internal error" in err
            rows.append(dict(surface=surface, case=" ".join(argv)[:160], rc=rc, seconds=round(dt, 1),
                             hang=hang, traceback=tb, wrong=(not hang and rc not in expected),
                             accepted=(not hang and expected == {2} and rc in (0, 1)), expected=sorted(expected),
                             line=err.strip().splitlines()[-1][:300] if err.strip() else ""))
            print(rows[-1], flush=True)
    finally:
        sched.terminate()
        sched.wait(timeout=20)
        silent.close()
    p = subprocess.run([PY, "-c", LIB], capture_output=True, text=True, timeout=1800, cwd=TMP)
    lib = json.loads(p.stdout.split("RESULT ", 1)[1]) if "RESULT " in p.stdout else {}
    for k, (exp, got) in lib.items():
        rows.append(dict(surface="library", case=k, rc=None, seconds=None, hang=got == "hang",
                         traceback=got.startswith("raw"), wrong=(exp == "ok" and got == "input"),
                         accepted=(exp == "input" and got == "ok"), line=got))
        print(rows[-1], flush=True)
    Path(sys.argv[1]).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
