"""Every failure path of the CLI: exit 2 (bad input) or 3 (solver or resource), one line, no traceback.

The commands of the adversarial pass (each was a hang, a traceback or a wrong
exit code before): each must end with its exit code and a single stderr line
that names the field.
"""

from __future__ import annotations

import errno
import os

import pytest

from cagegrasp.cli import app, main
from cagegrasp.design.hand import load_design


def run(capsys, *argv):
    code = main(list(argv), reraise=True)
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str) -> bool:
    return err.count("\n") == 1 and err.endswith("\n") and "Traceback" not in err


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("designs")
    text = (folder / "m.toml")
    load_design("maeda2012").save(text)
    base = text.read_text()
    out = {}
    for name, old, new in (("wide", "link_width = 36.0", "link_width = 1e308"),
                           ("string", "link_thickness = 36.0", 'link_thickness = "36"')):
        assert old in base
        (folder / f"{name}.toml").write_text(base.replace(old, new))
        out[name] = str(folder / f"{name}.toml")
    (folder / "latin1.toml").write_bytes(base.replace('"maeda2012"', '"Maeda à Yokohama"')
                                         .encode("latin-1"))
    out["latin1"] = str(folder / "latin1.toml")
    return out


POSE = ("--q1", "0", "--q2", "30")
CASES = [
    # the resource cases: refused at the estimate, in seconds, naming the tolerance that fits
    (("optimize", "maeda2012", "--radius", "42", "--certify", "--tolerance", "0.01"), 2,
     "smallest tolerance that fits"),
    (("check2d", "--r-rigid", "1e-6", "--r-soft", "1e-6", "--radius", "1e-6", "--d12", "1e6",
      "--d23", "1e6", "--d31", "1e6", "--exact"), 2, "smallest tolerance that fits"),
    (("check", "maeda2012", *POSE, "--radius", "42", "--exact", "--max-memory", "0.5",
      "--tolerance", "0.05"), 2, "--max-memory"),
    (("check", "maeda2012", *POSE, "--radius", "42", "--exact", "--max-memory", "nan"), 2,
     "--max-memory = nan"),
    (("check", "maeda2012", *POSE, "--radius", "42", "--exact", "--max-time", "-1"), 2,
     "--max-time = -1"),
    # absurd values are bad input everywhere
    (("check", "maeda2012", *POSE, "--radius", "42", "--exact", "--tolerance", "1e308"), 2,
     "tolerance = 1e+308"),
    (("optimize", "maeda2012", "--radius", "1e308"), 2, "radius = 1e+308"),
    (("optimize", "maeda2012", "--radius", "3000"), 2, "10 times the size of the hand"),
    (("optimize2d", "--r-rigid", "1e308", "--radius", "40"), 2, "--r-rigid = 1e+308"),
    (("optimize2d", "--r-rigid", "40", "--radius", "1e308"), 2, "radius = 1e+308"),
    (("plot", "maeda2012", *POSE, "--radius", "1e308", "--kind", "map", "--out", "{tmp}/m.png"), 2,
     "radius = 1e+308"),
    (("check", "{wide}", *POSE, "--radius", "42"), 2, "link_width = 1e+308"),
    (("check", "{string}", *POSE, "--radius", "42"), 2, "link_thickness = '36'"),
    (("check", "{latin1}", *POSE, "--radius", "42"), 2, "not UTF-8"),
] + [
    (("plot", "maeda2012", *POSE, "--radius", "40", "--kind", "section", "--out", "{tmp}/s.png",
      "--dpi", dpi), 2, f"--dpi = {shown}")
    for dpi, shown in (("nan", "nan"), ("inf", "inf"), ("-0", "-0"), ("-5", "-5"), ("2.5", "2.5"),
                       ("1e308", "1e+308"), ("100000", "100000"))
]


@pytest.mark.parametrize("argv, code, fragment", CASES, ids=[" ".join(a[:2]) + f" {i}"
                                                              for i, (a, _, _) in enumerate(CASES)])
def test_failure_paths(capsys, tmp_path, files, argv, code, fragment):
    argv = [a.format(tmp=tmp_path, **files) for a in argv]
    got, out, err = run(capsys, *argv)
    assert got == code, err
    assert fragment in err and one_line(err)
    assert err.startswith(f"cagegrasp {argv[0]}: ")


def test_a_valid_dpi_still_plots(capsys, tmp_path):
    code, _, err = run(capsys, "plot", "maeda2012", *POSE, "--radius", "40", "--kind", "section",
                       "--out", str(tmp_path / "s.png"), "--dpi", "50")
    assert code == 0 and err == "" and (tmp_path / "s.png").stat().st_size > 0


@pytest.mark.parametrize("argv, fragment", [
    (("check", "maeda2012", "--q2", "30", "--radius", "42"), "--q1"),
    (("check", "maeda2012", "--q1", "abc", "--q2", "30", "--radius", "42"), "invalid float value"),
    (("chekc",), "invalid choice"),
    ((), "required"),
    (("optimize", "maeda2012", "--radius", "42", "--foam", "1", "--foam-bounds", "0", "2"), "not allowed"),
])
def test_argparse_errors_are_one_line_with_a_pointer_to_help(capsys, argv, fragment):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert fragment in err and one_line(err) and "--help" in err
    assert "usage:" not in err


@pytest.mark.parametrize("exc, code, fragment", [
    (OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/full/disk.csv"), 3, "No space left on device"),
    (PermissionError(errno.EACCES, os.strerror(errno.EACCES), "/root/x"), 3, "'/root/x'"),
    (MemoryError(), 3, "out of memory"),
    (UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"), 2, "UTF-8"),
    (RuntimeError("a bug"), 3, "internal error: RuntimeError: a bug"),
])
def test_the_main_wrapper_maps_every_exception(capsys, monkeypatch, exc, code, fragment):
    def boom(args):
        raise exc

    monkeypatch.setattr("cagegrasp.cli.core.cmd_designs", boom)
    got = main(["designs"])  # the user's main: no exception escapes
    _, err = capsys.readouterr()
    assert got == code and fragment in err and one_line(err)
    assert err.startswith("cagegrasp designs: ")


def test_reraise_lets_a_bug_through(monkeypatch):
    def boom(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr("cagegrasp.cli.core.cmd_designs", boom)
    with pytest.raises(RuntimeError):
        main(["designs"], reraise=True)


def test_exit_code_by_class():
    from cagegrasp.exceptions import (
        BudgetExceededError,
        InvalidParameterError,
        NotConvergedError,
        ResourceLimitError,
        StorageError,
    )

    assert app.exit_code(InvalidParameterError("x", 1, "no")) == 2
    assert app.exit_code(ResourceLimitError("tolerance", 0.01, 1e12, 1e4, 2e9, 60.0, 0.07)) == 2
    assert app.exit_code(NotConvergedError("Maximum_Iterations_Exceeded", 150)) == 3
    assert app.exit_code(BudgetExceededError("the exact check", 61.0, 60.0)) == 3
    assert app.exit_code(StorageError("--out", "x.csv", "No space left on device")) == 3
