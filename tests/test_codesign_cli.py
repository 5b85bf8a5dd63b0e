"""``cagegrasp codesign`` on the command line: the files it writes, exit codes, bad bounds files."""

from __future__ import annotations

import json

import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.exact import exact_grasp_range
from cagegrasp.kinematics.quantities import check_pose


def test_cover_writes_files_that_check_agrees_with(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["codesign", "--base", "maeda2012", "--bounds", "design/codesign-example.toml",
               "--cover", "35", "55", "--poses", "2", "--starts", "6", "--out", str(out), "--json"])
    res = json.loads(capsys.readouterr().out)
    # this cover is feasible and certified (the exact check below, run here, says so): exit 0
    assert rc == 0 and res["feasible"] is True and res["certified"] is True
    for name in ("design.toml", "result.json", "hand.urdf", "hand.srdf", "coverage.png"):
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "result.json").read_text())["margin"] == res["margin"]
    srdf = (out / "hand.srdf").read_text()
    assert srdf.count("<group_state ") == 2
    # `cagegrasp check` on the written design at each pose agrees with result.json
    for r in res["ranges"]:
        rc = main(["check", str(out / "design.toml"), f"--q1={r['q1']!r}", f"--q2={r['q2']!r}",
                   f"--r-min={r['r_min']!r}", f"--r-max={r['r_max']!r}", "--json"])
        chk = json.loads(capsys.readouterr().out)
        assert rc == 0 and chk["holds"] is True and chk["margin"] > 0
        for k, v in r["margins"].items():
            assert chk["margins"][k] == pytest.approx(v, abs=1e-9)
        d = HandDesign.load(out / "design.toml")
        ex = exact_grasp_range(d, r["q1"], r["q2"], d.foam, d.max_strain, tolerance=0.25)
        assert ex.verdict(r["r_min"], r["r_max"]) == "holds"
    # the URDF carries the shared foam: soft cylinders of radius thickness/2 + foam (metres)
    d = HandDesign.load(out / "design.toml")
    import re

    urdf = (out / "hand.urdf").read_text()
    radii = re.findall(r'f0_link1_soft"><origin[^>]*/><geometry><cylinder radius="([0-9.e-]+)"', urdf)
    assert radii and float(radii[0]) == pytest.approx((d.half_thickness + d.foam) / 1000, rel=1e-12)
    assert check_pose(d, res["ranges"][0]["q1"], res["ranges"][0]["q2"], r_min=35.0,
                      r_max=res["ranges"][0]["r_max"]).applicable


def test_infeasible_exits_1_with_advice(tmp_path, capsys):
    b = tmp_path / "b.toml"
    b.write_text("finger_base_radius = [70.0, 75.0]\n")
    rc = main(["codesign", "--base", "maeda2012", "--bounds", str(b), "--cover", "25", "60",
               "--poses", "1", "--starts", "2", "--no-exact"])
    text = capsys.readouterr().out
    assert rc == 1
    assert "advice" in text and "limited by" in text


@pytest.mark.parametrize("content, key", [
    ("link_widht = [30, 40]\n", "link_widht"),
    ("link_width = [40, 30]\n", "link_width"),
    ("foam = [-1, 30]\n", "foam"),
    ("finger_base_radius = [60, 150]\n", "finger_base_radius"),
    ("link_lengths = [[30, 40], 20]\n", "link_lengths"),
    ("link_thickness = [0, 30]\n", "link_thickness"),
    ("foam = [0, \n", "--bounds"),
])
def test_bad_bounds_files_exit_2_naming_the_key(tmp_path, capsys, content, key):
    b = tmp_path / "bounds.toml"
    b.write_text(content)
    rc = main(["codesign", "--base", "maeda2012", "--bounds", str(b), "--objects", "40-45"])
    err = capsys.readouterr().err
    assert rc == 2
    assert key in err and "Traceback" not in err


@pytest.mark.parametrize("argv, field", [
    (["--objects", "45-40"], "--objects"),
    (["--cover", "55", "35", "--poses", "2"], "--cover"),
    (["--cover", "35", "55"], "--poses"),
    (["--cover", "35", "55", "--poses", "0"], "--poses"),
    (["--objects", "40", "--starts", "0"], "--starts"),
    (["--objects", "40", "--jobs", "0"], "--jobs"),
])
def test_bad_arguments_exit_2(capsys, argv, field):
    rc = main(["codesign", "--base", "maeda2012", "--bounds", "design/codesign-example.toml", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and field in err
