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
