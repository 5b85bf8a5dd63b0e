"""``cagegrasp optimize`` and ``optimize2d`` through ``cli.main``: JSON contract and exit codes."""

from __future__ import annotations

import json
import os

import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design

KEYS = {"q1", "q2", "foam", "margin", "margins", "active", "feasible", "limiting", "status",
        "iterations", "solve_time_s", "condition", "certified"}


def run(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_optimize_json_feasible_confirmed_by_check(capsys):
    code, out, _ = run(capsys, ["optimize", "maeda2012", "--r-min", "40", "--r-max", "45", "--json"])
    assert code == 0
    res = json.loads(out)
    assert set(res) == KEYS and set(res["margins"]) == {"tip", "side", "soft", "soft_sound", "fit"}
    assert res["feasible"] is True and res["condition"] == "sound"
    assert res["certified"]["verdict"] == "holds" and res["certified"]["tolerance"] <= 0.25
    code, out, _ = run(capsys, ["check", "maeda2012", "--q1", repr(res["q1"]), "--q2", repr(res["q2"]),
                                "--foam", repr(res["foam"]), "--r-min", "40", "--r-max", "45", "--json"])
    chk = json.loads(out)
    assert code == 0
    for k, v in chk["margins"].items():
        assert v == pytest.approx(res["margins"][k], abs=1e-9)


def test_optimize_infeasible_exit_1_with_advice(capsys):
    code, out, _ = run(capsys, ["optimize", "maeda2012", "--r-min", "20", "--r-max", "60", "--json"])
    res = json.loads(out)
    assert code == 1 and res["feasible"] is False and res["limiting"] == "side"
    assert "R_min must exceed 38.41 mm" in res["advice"]


@pytest.mark.parametrize("argv", [
    ["optimize", "maeda2012", "--r-min", "45", "--r-max", "40"],
    ["optimize", "maeda2012"],
    ["optimize", "maeda2012", "--radius", "abc"],
    ["optimize", "nosuch", "--radius", "40"],
    ["optimize", "maeda2012", "--radius", "40", "--foam", "5", "--foam-bounds", "1", "2"],
    ["optimize", "maeda2012", "--radius", "40", "--foam-bounds", "1", "99"],
    ["optimize", "maeda2012", "--radius", "40", "--max-strain", "0"],
    ["optimize2d", "--r-rigid", "-3", "--radius", "10"],
])
def test_bad_input_exit_2_with_message(capsys, argv):
    code, out, err = run(capsys, argv)
    assert code == 2 and err.strip() and "Traceback" not in err


def test_optimize_out_writes_result_and_urdf(capsys, tmp_path):
    code, out, _ = run(capsys, ["optimize", "compact_gripper", "--radius", "20", "--foam", "8",
                                "--out", str(tmp_path)])
    assert code == 0 and "design margin" in out
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["foam"] == 8.0
    assert (tmp_path / "hand.urdf").read_text().startswith("<?xml")
    assert sorted(os.listdir(tmp_path)) == ["design.toml", "hand.urdf", "result.json", "view.html"]


def test_optimize_out_saves_the_max_strain_override(capsys, tmp_path):
    """``--out`` with ``--max-strain``: the saved design is the hand as optimised, so a
    check of the saved file at the result's pose gives the result's margins; with the
    bundled file's max_strain (0.7) the fit margin differs (the override matters)."""
    code, out, _ = run(capsys, ["optimize", "compact_gripper", "--radius", "20", "--foam", "8",
                                "--max-strain", "0.5", "--out", str(tmp_path), "--json"])
    assert code in (0, 1)
    res = json.loads(out)
    saved = load_design(str(tmp_path / "design.toml"))
    assert saved.max_strain == 0.5 and saved.foam == 8.0
    pose = ["--q1", repr(res["q1"]), "--q2", repr(res["q2"]), "--radius", "20", "--json"]
    _, out_saved, _ = run(capsys, ["check", str(tmp_path / "design.toml"), *pose])
    _, out_bundled, _ = run(capsys, ["check", "compact_gripper", "--foam", "8", *pose])
    for k, v in res["margins"].items():
        assert json.loads(out_saved)["margins"][k] == pytest.approx(v, abs=1e-6), k
    # less compressible foam (0.7 -> 0.5 of 8 mm) leaves a thicker effective body: 1.6 mm
    # more rigid foam on every link, so the fit sphere is smaller with the override
    assert json.loads(out_bundled)["margins"]["fit"] > res["margins"]["fit"] + 0.1


def test_optimize2d_json(capsys):
    code, out, _ = run(capsys, ["optimize2d", "--r-rigid", "168", "--radius", "150",
                                "--foam-bounds", "0", "30", "--json"])
    res = json.loads(out)
    assert code == 0 and res["feasible"] and "distance" in res and "q1" not in res
    assert set(res["margins"]) == {"side", "soft", "fit"}
    code, out, _ = run(capsys, ["optimize2d", "--r-rigid", "168", "--r-min", "100", "--r-max", "200"])
    assert code == 1 and "advice" in out


def test_certify_flag(capsys):
    argv = ["optimize", "compact_gripper", "--radius", "20", "--foam", "8", "--certify", "--json"]
    code, out, err = run(capsys, argv)
    res = json.loads(out)
    assert code in (0, 1)
    assert {"rigid_range", "soft_sup", "grasp_range", "bound", "verdict"} <= set(res["certified"])
