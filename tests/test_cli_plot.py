"""``cagegrasp optimize ... --plot FILE``: the margin map with the optimum, written after the solve."""

import json

from cagegrasp.cli import main


def test_optimize_plot_writes_the_figure(tmp_path, capsys):
    out = tmp_path / "opt.png"
    code = main(["optimize", "maeda2012", "--r-min", "40", "--r-max", "45", "--plot", str(out), "--json"])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["feasible"]
    assert out.stat().st_size > 10_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_optimize_plot_bad_extension_exits_2_before_solving(tmp_path, capsys):
    code = main(["optimize", "maeda2012", "--radius", "42", "--plot", str(tmp_path / "x.gif")])
    err = capsys.readouterr().err
    assert code == 2 and "--plot" in err and ".png" in err and "Traceback" not in err
    assert not (tmp_path / "x.gif").exists()


def test_plot_map_condition_flag(tmp_path, capsys, monkeypatch):
    """``plot --kind map``: the sound condition by default (its legend names soft_sound),
    ``--condition paper`` the paper's (24); a bad condition is exit 2."""
    import matplotlib

    monkeypatch.setitem(matplotlib.rcParams, "svg.fonttype", "none")   # text stays text
    base = ["plot", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5", "--kind", "map"]
    texts = {}
    for cond in ("sound", "paper"):
        out = tmp_path / f"{cond}.svg"
        flags = [] if cond == "sound" else ["--condition", "paper"]
        assert main(base + ["--out", str(out), "--json"] + flags) == 0
        assert json.loads(capsys.readouterr().out)["out"] == str(out)
        texts[cond] = out.read_text()
    assert "soft_sound (whole cage)" in texts["sound"] and "soft (24)" not in texts["sound"]
    assert "soft (24)" in texts["paper"] and "soft_sound (whole cage)" not in texts["paper"]
    assert "sound condition" in texts["sound"] and "paper condition" in texts["paper"]
    assert main(base + ["--out", str(tmp_path / "x.svg"), "--condition", "nope"]) == 2
    assert "--condition" in capsys.readouterr().err


def test_plot_map_places_the_optimum_of_the_fixed_foam(tmp_path, capsys):
    """The star is the optimiser's pose at the map's foam: its margin is the reference
    path's at that pose (check_pose, 1e-9 mm) and at least the best of the map's grid
    (the grid is a subset of the poses the optimiser searches; 1e-6 mm)."""
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.quantities import check_pose
    from cagegrasp.studies.figures_maps import margin_map

    out = tmp_path / "map.png"
    assert main(["plot", "maeda2012", "--q1", "0", "--q2", "30", "--r-min", "40", "--r-max", "45",
                 "--kind", "map", "--out", str(out), "--json"]) == 0
    star = json.loads(capsys.readouterr().out)["optimum"]
    assert star["note"] is None and star["label"] == "optimum (optimize, foam fixed)"
    d = load_design("maeda2012")
    ref = check_pose(d, star["q1_deg"], star["q2_deg"], r_min=40.0, r_max=45.0)
    assert abs(star["margin_mm"] - ref.margin) <= 1e-9
    _, _, grid_best = margin_map(d, r_min=40.0, r_max=45.0, n=21).best()
    assert star["margin_mm"] >= grid_best - 1e-6


def test_plot_map_reports_a_failed_optimiser(tmp_path, capsys, monkeypatch):
    """A solver failure is not hidden: the grid's best point is marked, and the note says
    why, in --json, in the printed line and on the figure."""
    import matplotlib

    from cagegrasp.exceptions import NotConvergedError
    from cagegrasp.optimize import optimizer

    def failing(*args, **kwargs):
        raise NotConvergedError("Maximum_Iterations_Exceeded", 150)

    monkeypatch.setattr(optimizer, "optimize", failing)
    monkeypatch.setitem(matplotlib.rcParams, "svg.fonttype", "none")
    base = ["plot", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5", "--kind", "map"]
    out = tmp_path / "map.svg"
    assert main(base + ["--out", str(out), "--json"]) == 0
    star = json.loads(capsys.readouterr().out)["optimum"]
    assert star["label"] == "grid argmax (optimiser failed)"
    assert "NotConvergedError" in star["note"] and "Maximum_Iterations_Exceeded" in star["note"]
    assert "the optimiser failed" in out.read_text()
    assert main(base + ["--out", str(out)]) == 0
    assert "the optimiser failed (NotConvergedError" in capsys.readouterr().out
