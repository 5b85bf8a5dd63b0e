"""Fuzzing the command line and design files (Hypothesis, bounded in time).

* Random argument vectors for every command (``simulate`` and ``codesign``
  with small budgets), each flag drawn from valid, boundary and invalid values
  (or left out, or repeated), must keep the contract of each outcome
  (:func:`check_outcome`): exit 2 is one stderr line that names a field or a
  flag; exit 0 or 1 with ``--json`` is valid JSON whose verdict matches the exit
  code (and commands without a verdict never exit 1); exit 3 only for a time
  budget the flags set, never otherwise on finite input; no traceback, no
  other exit code. ``main(..., reraise=True)``: any exception that is not a
  project, I/O, memory or encoding error escapes and fails the test.
* Two phases: the derandomized regression set (the same cases on every run)
  and a seeded random phase whose seed is printed (``CAGEGRASP_FUZZ_SEED=N``
  replays it). Hypothesis keeps its files in a temporary folder, never in the
  checkout.
* Random design files, built from a bundled one by deleting keys, adding
  unknown ones and replacing values by values of random TOML types, must load or
  fail with an input error naming a key; the CLI then exits 2 with that key in
  its one-line message.

The budgets keep the whole file under a minute (``derandomize=True``: the same
cases on every run; the exact check runs with ``--max-time`` among its flags at
the cheap tolerances, the costly ones are refused by the estimate).
"""

from __future__ import annotations

import contextlib
import datetime
import io
import json
import math
import os
import random
import re
import tempfile
from pathlib import Path

import hypothesis.configuration
import pytest
import tomli_w
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

# Hypothesis writes a cache (.hypothesis/) in the working folder even without a database:
# it goes to a temporary folder instead (test_no_hypothesis_folder_in_the_checkout)
hypothesis.configuration.set_hypothesis_home_dir(tempfile.mkdtemp(prefix="cagegrasp-hypothesis-"))

from cagegrasp.cli import main  # noqa: E402  (after the Hypothesis home is set)
from cagegrasp.design.hand import DESIGN_KEYS, load_design  # noqa: E402
from cagegrasp.exceptions import InputError  # noqa: E402

pytestmark = pytest.mark.slow

FUZZ = settings(derandomize=True, deadline=None, database=None, print_blob=False,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])
#: The random phase's seed: printed, and replayed with CAGEGRASP_FUZZ_SEED=N.
SEED = int(os.environ.get("CAGEGRASP_FUZZ_SEED") or random.SystemRandom().randrange(2 ** 32))
print(f"\ntests/test_fuzz.py random phase seed: {SEED} (replay: CAGEGRASP_FUZZ_SEED={SEED})")


def fuzz(n: int) -> settings:
    """The fuzz settings with ``n`` examples (the derandomized regression set)."""
    return settings(FUZZ, max_examples=n)


def fuzz_random(n: int) -> settings:
    """``n`` examples of the seeded random phase."""
    return settings(FUZZ, derandomize=False, max_examples=n)

BAD_NUMBERS = ["0", "-0", "-1", "nan", "inf", "-inf", "1e308", "-1e308", "1e-308", "1e6", "1e-6",
               "abc", "", "1e", "0x10", "1_0", "NaN", "--", "3,5"]
#: invalid values of a path flag: always inside the example's folder
BAD_PATHS = ["{tmp}/none/x.csv", "{tmp}", "{tmp}/x.unknown", "{tmp}/latin1.toml/x.png", "{tmp}/nan"]
COUNT = {"cases": 0}
#: how an example draws its values: all valid, one flag invalid, or anything anywhere
MODES = ["valid"] * 5 + ["one_bad"] * 3 + ["wild"] * 2


def pick(draw, options):
    return draw(st.sampled_from(list(options)))


def chance(draw, percent: int) -> bool:
    """True with about ``percent`` % probability (sampled_from draws uniformly)."""
    return pick(draw, range(100)) < percent


@st.composite
def flags(draw, spec: dict, required=(), switches=(), groups=(), p_optional=50):
    """An argument vector from ``spec`` (flag -> valid values), switches and groups.

    ``groups``: lists of alternative argument lists (e.g. ``--radius R`` or
    ``--r-min A --r-max B``), one of which is used. The example's mode (MODES)
    decides where invalid values (BAD_NUMBERS) go; in the wild mode required
    flags may be missing, flags repeated, and a stray argument added.
    """
    mode = pick(draw, MODES)
    wild = mode == "wild"
    present = [f for f in spec
               if (f in required and not (wild and chance(draw, 25))) or chance(draw, p_optional)]
    bad_flag = pick(draw, present) if mode == "one_bad" and present else None
    argv = []
    for group in groups:
        if wild and chance(draw, 30):
            continue
        choice = list(pick(draw, group))
        if mode != "valid" and chance(draw, 30):
            choice = [a if a.startswith("--") else pick(draw, BAD_NUMBERS) for a in choice]
        argv += choice
    for flag in present:
        bad = flag == bad_flag or (wild and chance(draw, 30))
        is_path = any("{tmp}" in v for v in spec[flag])
        argv += [flag, pick(draw, (BAD_PATHS if is_path else BAD_NUMBERS) if bad else spec[flag])]
        if wild and chance(draw, 5):
            argv += [flag, pick(draw, spec[flag])]
    argv += [sw for sw in switches if chance(draw, 50)]
    if wild and chance(draw, 20):
        argv.append(pick(draw, ["--bogus", "extra", "-x", "--json=1"]))
    return argv


POSE = {"--q1": ["0", "10", "-20", "60", "20", "-21"], "--q2": ["30", "0", "60", "45", "61"]}
RANGE = [["--radius", r] for r in ("40", "42.5", "45", "30", "2687", "2688")] + \
        [["--r-min", lo, "--r-max", hi] for lo, hi in (("40", "45"), ("38", "48"), ("45", "40"))]
FOAM = {"--foam": ["27", "0", "40", "41"], "--max-strain": ["0.8", "1", "0.5", "1.5"]}
EXACT = {"--tolerance": ["0.25", "0.5", "1", "0.01", "0.005", "12", "20"],
         "--max-memory": ["2", "0.5", "0.4", "2048"], "--max-time": ["5", "2", "0.5", "1e7"]}
SPEC = ["40", "40,42", "38:40:2", "nan", "a:b:c", "1:2", "5:1:1", "0:1e9:1", "1e308", "-1", ""]
DESIGNS = ["maeda2012", "compact_gripper", "maeda2013", "", "{tmp}", "{tmp}/none.toml",
           "{tmp}/latin1.toml", "{tmp}/copy.toml"]


@st.composite
def argv_of(draw, command: str):
    design = [pick(draw, DESIGNS[:2] * 6 + DESIGNS[2:])]
    if command == "check":
        return ["check"] + design + draw(flags({**POSE, **FOAM, **EXACT}, ("--q1", "--q2"),
                                               ("--exact", "--json"), [RANGE], p_optional=30))
    if command == "check2d":
        planar = {"--r-rigid": ["168", "10"], "--r-soft": ["198", "168", "12"],
                  "--radius": ["150", "140", "5"], "--d12": ["600", "50"], "--d23": ["600", "50"],
                  "--d31": ["600", "50", "1300"]}
        return ["check2d"] + draw(flags({**planar, **EXACT}, tuple(planar), ("--exact", "--json"),
                                        p_optional=30))
    if command == "optimize":
        extra = {"--out": ["{tmp}/opt", "{tmp}/none/sub/x", "{tmp}/latin1.toml"],
                 "--plot": ["{tmp}/p.png", "{tmp}/p.txt", "{tmp}/none/p.png"], **EXACT}
        foam = [["--foam-bounds", "0", "10"], ["--foam-bounds", "10", "40"], ["--foam", "27"],
                ["--foam-bounds", "40", "0"], ["--max-strain", "0.6"]]
        return ["optimize"] + design + draw(flags(extra, (), ("--certify", "--json"), [RANGE, foam],
                                                  p_optional=15))
    if command == "optimize2d":
        fb = [["--foam-bounds", "0", "40"], ["--foam-bounds", "5", "1"], ["--json"]]
        return ["optimize2d"] + draw(flags({"--r-rigid": ["168", "40", "1"]}, ("--r-rigid",),
                                           ("--json",), [RANGE, fb]))
    if command == "plot":
        extra = {"--kind": ["section", "finger", "hand", "map", "nope"],
                 "--out": ["{tmp}/f.png", "{tmp}/f.svg", "{tmp}/f.txt", "{tmp}/none/f.png"],
                 "--dpi": ["50", "10", "9", "1200", "1201"], **FOAM}
        return ["plot"] + design + draw(flags({**POSE, **extra}, ("--q1", "--q2", "--kind", "--out"),
                                              (), [RANGE], p_optional=20))
    if command == "sweep":
        extra = {"--foam": SPEC, "--max-strain": ["0.8", "0.6,0.8", "1.5", "0:1:0.5"],
                 "--out": ["{tmp}/s.csv", "{tmp}/s.txt", "{tmp}/none/s.csv", "{tmp}"],
                 "--jobs": ["1", "0", "-1"], "--tolerance": ["0.5", "1", "0.005", "1e308"]}
        radius = [["--radius", v] for v in SPEC] + [["--r-min", "40", "--r-max", "42,44"]]
        return ["sweep"] + design + draw(flags(extra, ("--out",), ("--exact", "--json"), [radius],
                                               p_optional=30))
    if command == "export-urdf":
        extra = {"--out": ["{tmp}/h.urdf", "{tmp}/none/h.urdf", "{tmp}"], "--foam": ["27", "41"]}
        pose = [["--q1", "0", "--q2", "30"], ["--q1", "10"], ["--q2", "90"]]
        return ["export-urdf"] + design + draw(flags(extra, ("--out",), ("--json",), [pose]))
    if command == "simulate":
        extra = {"--test": ["cage", "cage", "grasp", "both", "shake"], "--trials": ["8", "3", "300"],
                 "--seed": ["0", "7", "-1"], "--foam-stiffness": ["0.5", "2", "0", "1e300", "1e3"],
                 "--out": ["{tmp}/sim", "{tmp}/none/sim", "{tmp}/latin1.toml"], **FOAM}
        ranges = RANGE + [["--radius", r] for r in ("0.1", "0.005", "1e7")] + [
            ["--bisect", "--r-min", "39", "--r-max", "40", "--tolerance", t] for t in ("1e-15", "0")] + [
            ["--bisect", "--radius", "40"]]
        return ["simulate"] + design + draw(flags({**POSE, **extra}, ("--q1", "--q2", "--test"),
                                                  ("--json",), [ranges], p_optional=30))
    if command == "codesign":
        extra = {"--bounds": ["{tmp}/bounds.toml"] * 4 + ["{tmp}/deep.toml", "{tmp}/none.toml",
                                                           "{tmp}/latin1.toml", "{tmp}/badkey.toml"],
                 "--starts": ["1", "2", "1", "0", "5000", "1.5"],
                 "--tolerance": ["0.5", "1", "1e300", "0.001"], "--max-strain": ["0.8", "1.5"],
                 "--condition": ["sound", "paper", "x"], "--seed": ["0", "3", "-1"],
                 "--scheduler-timeout": ["5", "0"],
                 "--scheduler": ["123", "ucx://127.0.0.1:8786", "tls://127.0.0.1:1", "tcp://"],
                 "--out": ["{tmp}/cd", "{tmp}/none/cd", "{tmp}/copy.toml"]}
        objects = [["--objects", v] for v in ("40", "40-45", "40-45,50", "1e7", "45-40", "a", "0")] \
            + [["--cover", "35", "55", "--poses", p] for p in ("1", "2", "99")] + [["--poses", "2"]]
        no_exact = [["--no-exact"]] * 5 + [[]]
        base = ["--base", pick(draw, ["maeda2012"] * 4 + ["{tmp}/copy.toml", "nope", "{tmp}/deep.toml"])]
        argv = draw(flags(extra, ("--bounds", "--starts"), ("--json",), [objects, no_exact],
                          p_optional=15))
        if "--scheduler" in argv and chance(draw, 90):  # only the invalid addresses: no network
            i = argv.index("--scheduler")
            argv = argv[:i] + argv[i + 2:]
        return ["codesign"] + base + argv
    if command == "paper":
        return ["paper", "--no-exact"] + draw(flags({}, (), ("--json",)))
    return ["designs"] + draw(flags({}, (), ("--json",)))


def _workspace(tmp: Path) -> None:
    maeda = load_design("maeda2012")
    maeda.save(tmp / "copy.toml")
    # a small co-design: two keys varied (cheap), a nested file, an unknown key
    (tmp / "bounds.toml").write_text("finger_base_radius = [66.0, 78.0]\nfoam = [10.0, 35.0]\n")
    (tmp / "deep.toml").write_text("foam = " + "[" * 3000 + "]" * 3000 + "\n")
    (tmp / "badkey.toml").write_text("foam_max = [0, 1]\n")
    (tmp / "latin1.toml").write_bytes((tmp / "copy.toml").read_text()
                                      .replace('"maeda2012"', '"Maeda à Yokohama"').encode("latin-1"))


def run_cli(argv: list[str], cwd: str) -> tuple[int, str, str]:
    """``main(argv)`` in folder ``cwd`` (a relative path never lands in the repository)."""
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv, reraise=True)
    finally:
        os.chdir(here)
    return code, out.getvalue(), err.getvalue()


#: Each command's verdict in its JSON (exit 0 when true, 1 when false); the others never exit 1.
VERDICTS = {
    "check": lambda p, argv: p["holds"], "check2d": lambda p, argv: p["holds"],
    "optimize": lambda p, argv: p["feasible"], "optimize2d": lambda p, argv: p["feasible"],
    "simulate": lambda p, argv: p.get("holds", True),
    "codesign": lambda p, argv: p["feasible"] and ("--no-exact" in argv or p["certified"]),
}
#: Exit 2 names what is wrong: a flag, a key or field (``name = value``), or the argument.
NAMES_A_FIELD = re.compile(r"--[a-z]|\w+ = |key '|design|argument|required|unrecognized|choose from")
NOT_FINITE = ("nan", "inf", "-inf", "1e308", "-1e308", "NaN", "1e300")


def check_outcome(argv, code: int, err: str, out: str = "") -> None:
    """The contract of each outcome (module docstring)."""
    assert code in (0, 1, 2, 3), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    command = argv[0]
    if code in (2, 3):
        assert err.count("\n") == 1 and err.startswith("cagegrasp"), (argv, err)
    if code == 2:
        assert NAMES_A_FIELD.search(err), (argv, err)
    if code == 3:
        finite = not any(a in NOT_FINITE for a in argv)
        budget = "time budget" in err or "--max-time" in argv
        assert budget or not finite, ("exit 3 on finite input", argv, err)
    if code in (0, 1):
        verdict = VERDICTS.get(command)
        if verdict is None:
            assert code == 0, (argv, code, err)
        if "--json" in argv:
            payload = json.loads(out)  # valid JSON, or the test fails here
            if verdict is not None:
                assert code == (0 if verdict(payload, argv) else 1), (argv, code, payload)


def _fuzz(command: str, n: int, random_phase: bool = False):
    @fuzz_random(n) if random_phase else fuzz(n)
    @given(argv_of(command))
    def test(argv):
        COUNT["cases"] += 1
        with tempfile.TemporaryDirectory() as tmp:
            _workspace(Path(tmp))
            argv = [a.replace("{tmp}", tmp) for a in argv]
            code, out, err = run_cli(argv, tmp)
            check_outcome(argv, code, err, out)
    return seed(SEED)(test) if random_phase else test


# examples per command: the costly ones (optimiser, exact check, figures, sweeps) fewer
test_fuzz_check = _fuzz("check", 60)
test_fuzz_check2d = _fuzz("check2d", 50)
test_fuzz_optimize = _fuzz("optimize", 20)
test_fuzz_optimize2d = _fuzz("optimize2d", 40)
test_fuzz_plot = _fuzz("plot", 15)
test_fuzz_sweep = _fuzz("sweep", 12)
test_fuzz_export = _fuzz("export-urdf", 25)
test_fuzz_simulate = _fuzz("simulate", 10)
test_fuzz_codesign = _fuzz("codesign", 10)
test_fuzz_paper_designs = _fuzz("paper", 3)
test_fuzz_designs = _fuzz("designs", 3)

# the seeded random phase (module docstring): fewer examples, new ones on every run
test_random_check = _fuzz("check", 15, random_phase=True)
test_random_check2d = _fuzz("check2d", 10, random_phase=True)
test_random_optimize2d = _fuzz("optimize2d", 8, random_phase=True)
test_random_sweep = _fuzz("sweep", 3, random_phase=True)
test_random_export = _fuzz("export-urdf", 5, random_phase=True)
test_random_simulate = _fuzz("simulate", 3, random_phase=True)
test_random_codesign = _fuzz("codesign", 3, random_phase=True)


# ----------------------------------------------------------------- design files
TOML_VALUES = st.one_of(
    st.integers(-10**6, 10**6),
    st.sampled_from([0.0, -0.0, -1.0, 1e-308, 1e308, -1e308, math.inf, -math.inf, math.nan, 1e6,
                     1e6 + 1, 0.5, 18.0, 36.0, 200.0]),
    st.floats(-1e4, 1e4, allow_nan=False),
    st.text(max_size=8), st.booleans(),
    st.just(datetime.date(1979, 5, 27)), st.just(datetime.datetime(2026, 1, 1, 12, 0)),
    st.lists(st.one_of(st.floats(-100, 200, allow_nan=False), st.text(max_size=3)), max_size=4),
    st.lists(st.lists(st.integers(0, 3), max_size=2), max_size=2),
    st.dictionaries(st.sampled_from(["a", "b"]), st.integers(0, 3), max_size=2),
)


@st.composite
def mutated_design(draw):
    """A bundled design's mapping with random keys deleted, added and values replaced."""
    data = load_design(draw(st.sampled_from(["maeda2012", "compact_gripper"]))).to_dict()
    touched = []
    for _ in range(draw(st.integers(1, 3))):
        action = pick(draw, ["replace", "replace", "perturb", "perturb", "perturb", "delete", "add",
                             "element"])
        key = draw(st.sampled_from(DESIGN_KEYS))
        if action == "replace":
            data[key] = draw(TOML_VALUES)
        elif action == "perturb":  # a plausible number: scaled by 0.5 to 1.5
            f = pick(draw, [0.5, 0.8, 0.95, 1.05, 1.2, 1.5])
            v = data.get(key)
            if isinstance(v, float):
                data[key] = v * f
            elif isinstance(v, list):
                data[key] = [x * f if isinstance(x, float) else x for x in v]
        elif action == "delete":
            data.pop(key, None)
        elif action == "add":
            key = draw(st.sampled_from(["palm_radius", "link_length", "foam_max", "Name", "x"]))
            data[key] = draw(TOML_VALUES)
        elif isinstance(data.get(key), list) and data[key]:
            i = draw(st.integers(0, len(data[key]) - 1))
            data[key][i] = draw(TOML_VALUES)
        touched.append(key)
    return data, touched


def _named_key(exc: InputError) -> str | None:
    """The design key an input error names (its field or key attribute), if any."""
    for attr in ("key", "field"):
        v = getattr(exc, attr, None)
        if isinstance(v, str):
            return v.split("[")[0]
    return None


@fuzz(80)
@given(mutated_design())
def test_fuzz_design_files(case):
    data, touched = case
    COUNT["cases"] += 1
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.toml"
        try:
            path.write_text(tomli_w.dumps(data))
        except (TypeError, ValueError):  # a value TOML cannot hold (tomli_w refuses): not a file
            return
        try:
            load_design(path)
            loaded, key = True, None
        except InputError as exc:
            loaded, key = False, _named_key(exc)
            # the key named is a design key or one the mutation added
            assert key in set(DESIGN_KEYS) | set(touched), (data, exc)
        argv = ["check", str(path), "--q1", "0", "--q2", "30", "--radius", "42"]
        code, out, err = run_cli(argv, tmp)
        check_outcome(argv, code, err, out)
        if not loaded:
            assert code == 2 and key in err, (data, err)


def test_no_hypothesis_folder_in_the_checkout():
    root = Path(__file__).resolve().parents[1]
    home = hypothesis.configuration.storage_directory()
    home = Path(getattr(home, "home_directory", home)).resolve()  # a StorageDirectory, or a path
    assert root not in home.parents and home != root / ".hypothesis", home


def teardown_module():
    print(f"\nfuzz cases run: {COUNT['cases']}")  # shown with pytest -s (the note reports it)
