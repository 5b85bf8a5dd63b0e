"""The library's errors name its parameters, the command line's its flags; first the sweep's,
on its two surfaces: the library names its own parameters (``out``,
``radius``, ``r_min``...), the command line names the flag the user typed (``--out``,
``--radius``...) in the same one-line message, exit 2 (exit 3 for a file that cannot be
written). Nothing here solves a case: every error is raised before the first solve."""

from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

from cagegrasp.cli import main
from cagegrasp.exceptions import InvalidParameterError, StorageError
from cagegrasp.studies import sweep_file
from cagegrasp.studies.sweep import fixed_foams, foam_pairs, make_cases, object_radii, run_sweep
from cagegrasp.studies.sweep_case import Case

ROOT = Path(__file__).resolve().parents[1]
FOAMS = [(0.0, 1.0)]


@pytest.mark.parametrize("args, field", [
    (((40.0,), (30.0,), None, FOAMS, (1.0,)), "radius"),        # a radius and a range
    ((None, (30.0,), None, FOAMS, (1.0,)), "r_min/r_max"),      # half a range
    (((-1.0,), None, None, FOAMS, (1.0,)), "radius"),
    ((None, (-1.0,), (40.0,), FOAMS, (1.0,)), "r_min"),
    ((None, (30.0,), (-1.0,), FOAMS, (1.0,)), "r_max"),
    ((None, (50.0,), (40.0,), FOAMS, (1.0,)), "r_min"),         # no r_min <= any r_max
    (((40.0,), None, None, FOAMS, (1.5,)), "max_strain"),
])
def test_make_cases_names_its_parameters(args, field):
    with pytest.raises(InvalidParameterError) as err:
        make_cases(*args)
    assert err.value.field == field and str(err.value).startswith(f"{field} = ")
    assert "--" not in str(err.value)


def test_foam_errors_name_the_parameters():
    with pytest.raises(InvalidParameterError) as err:
        foam_pairs((20.0,), (10.0,))
    assert err.value.field == "foam_min" and "--" not in str(err.value)
    with pytest.raises(InvalidParameterError) as err:
        foam_pairs((1.0,), (-1.0,))
    assert err.value.field == "foam_max"
    with pytest.raises(InvalidParameterError) as err:
        fixed_foams((-1.0,))
    assert err.value.field == "foam"


CASES = [Case(40.0, 40.0, 27.0, 27.0, 0.8)]


@pytest.mark.parametrize("name, why", [("s.txt", "must end in .csv"), ("no/such/s.csv", "does not exist")])
def test_run_sweep_names_out(tmp_path, name, why):
    with pytest.raises(InvalidParameterError) as err:
        run_sweep("maeda2012", CASES, tmp_path / name)
    assert err.value.field == "out" and why in str(err.value) and "--" not in str(err.value)


def test_a_file_of_other_columns_names_out(tmp_path):
    out = tmp_path / "s.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(InvalidParameterError) as err:
        run_sweep("maeda2012", CASES, out)
    assert err.value.field == "out"


def test_a_locked_file_names_out(tmp_path):
    out = tmp_path / "s.csv"
    with sweep_file.OutputLock(out), pytest.raises(InvalidParameterError) as err:
        with sweep_file.OutputLock(out):
            pass
    assert err.value.field == "out" and f"PID {os.getpid()}" in str(err.value)


def _lock_cannot_be_created(monkeypatch):
    real = os.open

    def fail_on_lock(path, *a, **kw):
        if str(path).endswith(".lock"):
            raise OSError(13, "Permission denied")
        return real(path, *a, **kw)

    monkeypatch.setattr(sweep_file.os, "open", fail_on_lock)


def test_an_unwritable_file_names_out(tmp_path, monkeypatch):
    _lock_cannot_be_created(monkeypatch)
    with pytest.raises(StorageError) as err:
        with sweep_file.OutputLock(tmp_path / "s.csv"):
            pass
    assert err.value.field == "out" and "Permission denied" in str(err.value)


def test_object_radii_names_objects():
    from cagegrasp.optimize.objects import prepare_object

    twins = [prepare_object("sphere:10"), prepare_object("sphere:10")]
    with pytest.raises(InvalidParameterError) as err:
        object_radii(twins)
    assert err.value.field == "objects" and "the row's key" in str(err.value)


# ------------------------------------------------------------------ the command line
@pytest.mark.parametrize("bad, flag", [
    (["--radius", "40", "--r-min", "30"], "--radius"),
    (["--r-min", "40"], "--r-min/--r-max"),
    (["--radius", "-1"], "--radius"),
    (["--r-min", "-1", "--r-max", "40"], "--r-min"),
    (["--r-min", "30", "--r-max", "-1"], "--r-max"),
    (["--r-min", "50", "--r-max", "40"], "--r-min"),
    (["--radius", "40", "--max-strain", "1.5"], "--max-strain"),
    (["--radius", "40", "--foam", "-1"], "--foam"),
    (["--radius", "40", "--foam-min", "20", "--foam-max", "10"], "--foam-min"),
    (["--radius", "40", "--foam-min", "1", "--foam-max", "-1"], "--foam-max"),
    (["--object", "sphere:10", "--object", "sphere:10"], "--object"),
])
def test_cli_errors_name_the_flag(tmp_path, capsys, bad, flag):
    code = main(["sweep", "maeda2012", *bad, "--out", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"cagegrasp sweep: error: {flag} = "), err


@pytest.mark.parametrize("name", ["s.txt", "no/such/s.csv"])
def test_cli_out_errors_name_the_flag(tmp_path, capsys, name):
    code = main(["sweep", "maeda2012", "--radius", "40", "--out", str(tmp_path / name)])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("cagegrasp sweep: error: --out = "), err


def test_cli_storage_error_names_the_flag(tmp_path, capsys, monkeypatch):
    _lock_cannot_be_created(monkeypatch)
    code = main(["sweep", "maeda2012", "--radius", "40", "--foam", "27", "--out", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert code == 3 and err.startswith("cagegrasp sweep: error: --out = "), err
    assert "Permission denied" in err


def _flag_fields(path: Path) -> list[str]:
    """The ``"--flag"`` first arguments of the error constructors a module calls."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.Call) and getattr(node.func, "id", "").endswith("Error") and node.args
                and isinstance(node.args[0], ast.Constant) and str(node.args[0].value).startswith("--")):
            out.append(node.args[0].value)
    return out


def test_flag_finder_sees_one(tmp_path):
    planted = tmp_path / "m.py"
    planted.write_text('def f():\n    raise InvalidParameterError("--out", 1, "no")\n')
    assert _flag_fields(planted) == ["--out"]


def test_the_library_names_no_flag():
    """Below the command line, an error's field is a parameter's name, never a flag: the
    command line maps it (cagegrasp.cli.app, cagegrasp.cli.common.renamed)."""
    folders = [ROOT / "design", ROOT / "kinematics", ROOT / "optimize", ROOT / "cagegrasp"]
    files = [p for d in folders for p in d.rglob("*.py") if "cli" not in p.relative_to(ROOT).parts]
    found = {str(p.relative_to(ROOT)): _flag_fields(p) for p in sorted(files)}
    assert len(found) > 50 and not {k: v for k, v in found.items() if v}
