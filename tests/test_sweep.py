"""Sweeps: the range syntax, the case grid, the CSV contract, resuming after an interruption."""

from __future__ import annotations

import json

import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.studies.sweep import columns, foam_pairs, make_cases, parse_spec, read_rows, run_sweep
from cagegrasp.studies.sweep_solver import CaseSolver


@pytest.mark.parametrize("text, values", [
    ("30:40:5", (30.0, 35.0, 40.0)),
    ("30:41:5", (30.0, 35.0, 40.0)),          # stop off the grid: not included
    ("0:1:0.1", tuple(k / 10 for k in range(11))),  # 1.0 included despite rounding
    ("1, 2,3", (1.0, 2.0, 3.0)),
    ("2,1,2", (2.0, 1.0)),                    # duplicates dropped, order kept
    ("42.5", (42.5,)),
    ("5:5:1", (5.0,)),
])
def test_parse_spec(text, values):
    assert parse_spec("--r-min", text) == pytest.approx(values, abs=1e-12)


@pytest.mark.parametrize("text, why", [
    ("a:b:c", "start:stop:step"), ("1:2", "start:stop:step"), ("1:2:3:4", "start:stop:step"),
    ("5:1:1", "stop must not be less than start"), ("1:2:0", "step must be positive"),
    ("1:2:-1", "step must be positive"), ("", "comma list"), ("1,,2", "comma list"),
    ("x", "comma list"), ("nan", "finite"), ("1:inf:1", "finite"), ("0:1e9:1", "at most"),
])
def test_parse_spec_errors(text, why):
    with pytest.raises(InvalidParameterError) as err:
        parse_spec("--foam-max", text)
    assert err.value.field == "--foam-max" and why in str(err.value)


def test_make_cases():
    cases = make_cases(None, (30.0, 40.0), (35.0, 45.0), foam_pairs((0.0, 10.0), (5.0, 20.0)), (0.8, 1.0))
    # ranges (30,35) (30,45) (40,45); foam bounds (0,5) (0,20) (10,20); two strains
    assert len(cases) == 3 * 3 * 2 and len({c.key() for c in cases}) == len(cases)
    assert all(c.r_min <= c.r_max and c.foam_min <= c.foam_max for c in cases)
    assert [(c.r_min, c.r_max) for c in make_cases((40.0,), None, None, [(0.0, 1.0)], (1.0,))] == [(40.0, 40.0)]
    for args, field in (((None, (30.0,), None), "r_min/r_max"), (((-1.0,), None, None), "radius"),
                        ((None, (50.0,), (40.0,)), "r_min")):
        with pytest.raises(InvalidParameterError) as err:
            make_cases(*args, [(0.0, 1.0)], (1.0,))
        assert err.value.field == field
    with pytest.raises(InvalidParameterError, match="max_strain"):
        make_cases((40.0,), None, None, [(0.0, 1.0)], (1.5,))
    with pytest.raises(InvalidParameterError) as err:
        foam_pairs((20.0,), (10.0,))
    assert err.value.field == "foam_min"


@pytest.fixture(scope="module")
def design():
    return load_design("maeda2012")


@pytest.fixture(scope="module")
def cases():
    # 2 ranges x 3 foam bounds (one a fixed foam) x 2 strains = 12 cases
    return make_cases(None, (38.0, 42.0), (48.0,), [(0.0, 20.0), (0.0, 40.0), (27.0, 27.0)], (0.6, 0.8))


@pytest.fixture(scope="module")
def reference(design, cases, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "ref.csv"
    s = run_sweep(design, cases, out)
    assert (s.cases, s.skipped, s.written) == (12, 0, 12)
    return out.read_text()


def test_rows(design, cases, reference, tmp_path):
    out = tmp_path / "ref.csv"
    out.write_text(reference)
    rows = read_rows(out)
    assert list(rows[0]) == list(columns(False))
    assert len(rows) == len(cases)
    for row, case in zip(rows, cases):
        assert tuple(row[k] for k in ("r_min", "r_max", "foam_min", "foam_max", "max_strain")) == case.key()
        if row["status"] == "no valid pose":
            continue
        q1, q2, foam = float(row["q1"]), float(row["q2"]), float(row["foam"])
        assert case.foam_min <= foam <= case.foam_max
        ref = check_pose(design.replace(max_strain=case.max_strain), q1, q2, r_min=case.r_min,
                         r_max=case.r_max, foam=foam)
        for k in ("tip", "side", "soft", "fit"):
            assert float(row[f"margin_{k}"]) == pytest.approx(ref.margins[k], rel=1e-10, abs=1e-9)
        assert float(row["margin"]) == pytest.approx(ref.margin, rel=1e-10, abs=1e-9)
        # the optimum often ties margins: any margin within 1e-6 mm of the smallest may be named
        assert ref.margins[row["limiting"]] <= ref.margin + 1e-6
        assert row["feasible"] == ("true" if ref.holds else "false")
        assert row["status"] in ("optimal", "grid") or row["status"].startswith("grid (")


def test_resume_after_truncation(design, cases, reference, tmp_path):
    out = tmp_path / "s.csv"
    lines = reference.splitlines(keepends=True)
    out.write_text("".join(lines[:7]) + lines[7][:17])  # provenance, header, 5 rows, a row cut short
    s = run_sweep(design, cases, out)
    assert (s.skipped, s.written) == (5, 7)
    assert out.read_text() == reference
    s = run_sweep(design, cases, out)  # complete: nothing to do
    assert (s.skipped, s.written) == (12, 0) and out.read_text() == reference


def test_resume_after_interrupt(design, cases, reference, tmp_path, monkeypatch):
    out = tmp_path / "s.csv"
    calls = {"n": 0}
    original = CaseSolver.row

    def interrupted(self, case):
        calls["n"] += 1
        if calls["n"] > 4:
            raise KeyboardInterrupt
        return original(self, case)

    monkeypatch.setattr(CaseSolver, "row", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(design, cases, out)
    assert len(read_rows(out)) == 4  # every finished row is in the file
    monkeypatch.setattr(CaseSolver, "row", original)
    s = run_sweep(design, cases, out, jobs=2)  # resume in two processes
    assert (s.skipped, s.written) == (4, 8)
    assert out.read_text() == reference  # same rows, no duplicates, same order


def test_other_header_is_an_error(design, cases, tmp_path):
    out = tmp_path / "s.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(InvalidParameterError) as err:
        run_sweep(design, cases, out)
    assert err.value.field == "out"


def test_cli_sweep(tmp_path, capsys):
    out = tmp_path / "cli.csv"
    argv = ["sweep", "maeda2012", "--radius", "40,42", "--foam", "20,27", "--out", str(out), "--json"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["cases"], s["written"]) == (4, 4)
    rows = read_rows(out)
    assert [(r["r_min"], r["foam_min"], r["foam_max"]) for r in rows] == [
        ("40", "20", "20"), ("42", "20", "20"), ("40", "27", "27"), ("42", "27", "27")]
    assert all(float(r["foam"]) == float(r["foam_min"]) for r in rows if r["foam"])
    for bad, field in ((["--radius", "1:x:1"], "--radius"), (["--radius", "40", "--max-strain", "0"], "--max-strain"),
                       (["--radius", "40", "--foam", "5", "--foam-max", "9"], "--foam"),
                       (["--r-min", "40"], "--r-min/--r-max"), (["--radius", "40", "--jobs", "0"], "--jobs")):
        assert main(["sweep", "maeda2012", *bad, "--out", str(tmp_path / "x.csv")]) == 2
        assert field in capsys.readouterr().err
    assert main(["sweep", "maeda2012", "--radius", "40", "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out" in capsys.readouterr().err


def test_cases_of_one_class_share_the_optimum(design, tmp_path):
    """Two cases with the same R_min + R_max (and foam bounds, max_strain) share their
    optimal pose; each row's margin equals optimize() run on that case alone (to the
    optimiser's global tolerance, 0.01 mm) and its own check at the pose."""
    from cagegrasp.optimize.optimizer import optimize

    cases = make_cases(None, (40.0, 42.0), (44.0, 46.0), [(0.0, 30.0)], (0.8,))
    same_c = [c for c in cases if c.r_min + c.r_max == 86.0]
    assert len(same_c) == 2
    out = tmp_path / "c.csv"
    run_sweep(design, same_c, out)
    rows = read_rows(out)
    assert rows[0]["q1"] == rows[1]["q1"] and rows[0]["q2"] == rows[1]["q2"]
    for row in rows:
        r_min, r_max = float(row["r_min"]), float(row["r_max"])
        alone = optimize(design, r_min=r_min, r_max=r_max, foam_bounds=(0.0, 30.0), max_strain=0.8)
        assert float(row["margin"]) == pytest.approx(alone.margin, abs=0.01)
        ref = check_pose(design, float(row["q1"]), float(row["q2"]), r_min=r_min, r_max=r_max,
                         foam=float(row["foam"]), max_strain=0.8)
        assert float(row["margin"]) == pytest.approx(ref.margin, abs=1e-5)


def test_sweep_exact_columns(design, tmp_path):
    """--exact: each row carries the exact range at its own optimum, as exact_grasp_range gives it."""
    from cagegrasp.kinematics.exact import exact_grasp_range

    cases = make_cases(None, (40.0,), (45.0,), [(0.0, 40.0)], (0.8,))
    out = tmp_path / "x.csv"
    run_sweep(design, cases, out, exact=True, tolerance=0.25)
    (row,) = read_rows(out)
    assert list(row) == list(columns(True))
    ex = exact_grasp_range(design, float(row["q1"]), float(row["q2"]), float(row["foam"]), 0.8,
                           tolerance=0.25).to_json(40.0, 45.0)
    assert float(row["exact_grasp_lo"]) == pytest.approx(ex["grasp_range"][0], abs=1e-6)
    assert float(row["exact_grasp_hi"]) == pytest.approx(ex["grasp_range"][1], abs=1e-6)
    assert row["exact_verdict"] == ex["verdict"] == "holds"
    assert float(row["exact_bound"]) <= 0.25
