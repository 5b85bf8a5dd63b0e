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
