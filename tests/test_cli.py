"""The CLI through main(argv): the paper's figures, the JSON contract, exit codes."""

import json
import math

import pytest

from cagegrasp.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_paper_json(capsys):
    code, out, _ = run(capsys, "paper", "--json", "--no-exact")
    assert code == 0
    p = json.loads(out)
    assert set(p) >= {"section3", "section3_no_foam", "section4"}
    s4 = p["section4"]
    # (25): 42.5 - max(68/sqrt3, 77/2, 126/sqrt3 - 45) = 42.5 - 39.26 = 3.24 mm
    assert s4["margin"] == pytest.approx(42.5 - 68 / math.sqrt(3), abs=1e-9)
    assert round(s4["margin"], 2) == 3.24
    assert s4["limiting"] == "tip" and s4["holds"] is True
    assert p["section3"]["holds"] is True and p["section3"]["caging"] is True
    assert p["section3_no_foam"]["caging"] is True and p["section3_no_foam"]["holds"] is False
    assert set(p["section3"]) >= {"caging", "holds", "theta", "theta_soft"}


def test_paper_text(capsys):
    code, out, _ = run(capsys, "paper")
    assert code == 0 and "3.24 mm, limited by tip" in out


def test_check_section_iv_figures(capsys):
    code, out, _ = run(capsys, "check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5",
                       "--condition", "paper", "--json")
    assert code == 0
    r = json.loads(out)
    assert set(r) >= {"d_tip", "L", "D", "a", "h_open", "h_star", "R_fit", "S_axis", "z_soft",
                      "margins", "margin", "limiting", "holds", "applicable", "condition"}
    assert r["condition"] == "paper"
    assert set(r["margins"]) == {"tip", "side", "soft", "soft_sound", "fit"}
    # docs/geometry.md section 7: d_tip about 68.7, L about 76.8, D 126.0, a 45.0
    assert r["d_tip"] == pytest.approx(68.7, abs=0.05)
    assert r["L"] == pytest.approx(76.8, abs=0.05)
    assert r["D"] == pytest.approx(126.0, abs=0.01)
    assert r["a"] == pytest.approx(45.0, abs=1e-9)
    paper = {k: r["margins"][k] for k in ("tip", "side", "soft", "fit")}   # condition (25) + fit
    assert r["margin"] == min(paper.values())
    assert r["limiting"] == min(paper, key=paper.get)
    assert r["holds"] is True
    # the vertical soft faces at rho0 - t/2 - foam = 72.746 - 18 - 27 mm bound the axis ball
    assert r["S_axis"] == pytest.approx(27.746, abs=1e-8)
    assert r["margins"]["soft_sound"] == pytest.approx(42.5 - 27.746, abs=1e-8)


def test_check_range_and_text(capsys):
    code, out, _ = run(capsys, "check", "maeda2012", "--q1", "0", "--q2", "30", "--r-min", "40", "--r-max", "48")
    assert code == 0 and "verdict" in out and "holds" in out
    code, out, _ = run(capsys, "check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "30", "--json")
    assert code == 1 and json.loads(out)["holds"] is False


def test_check2d_json(capsys):
    code, out, _ = run(capsys, "check2d", "--r-rigid", "168", "--r-soft", "198", "--radius", "150",
                       "--d12", "600", "--d23", "600", "--d31", "600", "--json")
    r = json.loads(out)
    assert code == 0 and r["holds"] and r["caging"]
    assert r["theta"] == pytest.approx(math.degrees(6 * math.acos(600 / 636)), abs=1e-9)


def test_designs(capsys):
    code, out, _ = run(capsys, "designs", "--json")
    assert code == 0
    assert {"maeda2012", "compact_gripper"} <= set(json.loads(out))


BAD = [
    (("check", "maeda2013", "--q1", "0", "--q2", "30", "--radius", "42"), "did you mean 'maeda2012'"),
    (("check", "maeda2012", "--q1", "nan", "--q2", "30", "--radius", "42"), "q1 = nan"),
    (("check", "maeda2012", "--q1", "70", "--q2", "30", "--radius", "42"), "joint limits"),
    (("check", "maeda2012", "--q1", "40", "--q2", "0", "--radius", "42"), "in collision"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "-4"), "radius = -4"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "inf"), "radius = inf"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30"), "--radius"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "4", "--r-min", "3", "--r-max", "5"), "not both"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30", "--r-min", "45", "--r-max", "40"), "--r-min = 45"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42", "--foam", "55"), "foam = 55"),
    (("check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42", "--max-strain", "1.5"), "(0, 1]"),
    (("check2d", "--r-rigid", "168", "--r-soft", "198", "--radius", "150", "--d12", "600",
      "--d23", "600", "--d31", "1300"), "triangle inequality"),
    (("check2d", "--r-rigid", "168", "--r-soft", "100", "--radius", "150", "--d12", "600",
      "--d23", "600", "--d31", "600"), "--r-soft = 100"),
]


@pytest.mark.parametrize("argv,fragment", BAD, ids=[a[1] if len(a) > 1 else a[0] for a, _ in BAD])
def test_bad_input_exits_2_without_traceback(capsys, argv, fragment):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert fragment in err
    assert "Traceback" not in err and out == ""


def test_unknown_key_in_design_file(capsys, tmp_path):
    from cagegrasp.design.hand import load_design

    text = load_design("maeda2012").to_dict()
    path = tmp_path / "hand.toml"
    import tomli_w

    text["palm_radius"] = text.pop("palm_plate_radius")
    path.write_text(tomli_w.dumps(text))
    code, _, err = run(capsys, "check", str(path), "--q1", "0", "--q2", "30", "--radius", "42")
    assert code == 2 and "palm_radius" in err and "did you mean 'palm_plate_radius'" in err


def test_argparse_errors_exit_2(capsys):
    code, _, err = run(capsys, "check", "maeda2012", "--q2", "30", "--radius", "42")
    assert code == 2 and "--q1" in err
    code, _, err = run(capsys, "check", "maeda2012", "--q1", "abc", "--q2", "30", "--radius", "42")
    assert code == 2 and "invalid float value" in err


def test_check2d_exact_section_3b(capsys):
    """Issue 4's done-when: the exact grasp range of Section III-B is (148.4, 178.4] mm:
    by hand, the soft discs' circumradius gap 600/sqrt3 - 198 = 148.41 and the rigid
    fit 600/sqrt3 - 168 = 178.41 (the escape, 600/2 - 168 = 132, lies below)."""
    code, out, _ = run(capsys, "check2d", "--r-rigid", "168", "--r-soft", "198", "--radius", "150",
                       "--d12", "600", "--d23", "600", "--d31", "600", "--exact", "--json")
    ex = json.loads(out)["exact"]
    assert code == 0 and ex["verdict"] == "holds"
    lo, hi = ex["grasp_range"]
    assert ex["bound"] <= 0.1
    assert abs(lo - (600 / math.sqrt(3) - 198)) <= ex["bound"]
    assert abs(hi - (600 / math.sqrt(3) - 168)) <= ex["bound"]
    assert abs(ex["rigid_range"][0] - 132.0) <= ex["bound"]


def test_check_exact_maeda(capsys):
    code, out, _ = run(capsys, "check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5",
                       "--exact", "--tolerance", "0.25", "--json")
    r = json.loads(out)
    ex = r["exact"]
    assert code == 0 and ex["verdict"] == "holds" and ex["bound"] <= 0.25
    assert set(ex) >= {"rigid_range", "soft_sup", "grasp_range", "bound", "verdict", "conservatism"}
    lo, hi = ex["grasp_range"]
    assert lo < 42.5 <= hi
    # the tip saddle lies on the axis at this pose: (22) is exact there, so the exact
    # lower end is d_tip / sqrt(3) within the bound
    assert abs(lo - r["d_tip"] / math.sqrt(3)) <= ex["bound"]
    assert ex["conservatism"]["condition_25"] == pytest.approx(r["d_tip"] / math.sqrt(3), abs=1e-9)


def test_paper_exact(capsys):
    code, out, _ = run(capsys, "paper", "--json")
    p = json.loads(out)
    assert code == 0
    assert p["section4_design"]["exact"]["verdict"] == "holds"
    assert p["section3"]["exact"]["verdict"] == "holds"
    assert p["section3_no_foam"]["exact"]["grasp_range"] is None  # only caging without foam
    assert p["section3_no_foam"]["exact"]["rigid_range"] is not None


def test_exact_tolerance_validated(capsys):
    code, _, err = run(capsys, "check", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5",
                       "--exact", "--tolerance", "-1")
    assert code == 2 and "tolerance" in err and "Traceback" not in err
