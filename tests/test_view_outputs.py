"""The views written beside other outputs: ``simulate --out`` and ``optimize --out``.

The scene in a written page is read back from the page itself (its base64
glTF), so the test sees what a browser gets.
"""

from __future__ import annotations

import base64
import io
import json
import re

import numpy as np
import pytest


def page_scene(path):
    """The trimesh Scene embedded in a view page."""
    import trimesh

    text = path.read_text(encoding="utf-8")
    data = re.search(r'var SCENE_GLB = "([A-Za-z0-9+/=]+)";', text).group(1)
    return trimesh.load(io.BytesIO(base64.b64decode(data)), file_type="glb")


def test_simulate_out_draws_each_trial_path(tmp_path, capsys):
    pytest.importorskip("mujoco")
    from cagegrasp.cli import main

    out = tmp_path / "run"
    code = main(["simulate", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "39",
                 "--test", "cage", "--out", str(out), "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["out"]["view"] == str(out / "view.html")
    trials = payload["cage"][0]["trials"]
    scene = page_scene(out / "view.html")
    paths = {n: g for n, g in scene.geometry.items() if "trajectory" in n}
    escaped = [n for n in paths if "escaped" in n]
    assert len(paths) == len(trials) == 8
    assert len(escaped) == sum(t["escaped"] for t in trials) == 1  # the tip, +z
    # each path is the trial's recorded ball centres (trajectory.csv), in metres with y up
    rows = [r.split(",") for r in (out / "trajectory.csv").read_text().splitlines()[1:]]
    tip = np.array([[float(r[4]), float(r[5]), float(r[6])] for r in rows if r[2] == "tip +z"])
    transform, geom = scene.graph[next(n for n in scene.graph.nodes_geometry if "escaped" in n)]
    v = scene.geometry[geom].vertices @ transform[:3, :3].T + transform[:3, 3]
    assert v[0] == pytest.approx(1e-3 * np.array([tip[0, 0], tip[0, 2], -tip[0, 1]]), abs=1e-6)
    assert v[:, 1].max() > 1e-3 * tip[:, 2].max() - 1e-3  # it climbs out through the tip opening


def test_optimize_out_writes_the_answer_view(tmp_path, capsys):
    from cagegrasp.cli import main

    out = tmp_path / "opt"
    code = main(["optimize", "maeda2012", "--r-min", "42", "--r-max", "45", "--no-certify",
                 "--out", str(out), "--json"])
    json.loads(capsys.readouterr().out)
    assert code == 0
    scene = page_scene(out / "view.html")
    names = list(scene.geometry)
    assert any("ball R = 42 mm" in n for n in names) and any("cage pocket" in n for n in names)
    text = (out / "view.html").read_text(encoding="utf-8")
    assert "maeda2012: the optimum for 42 to 45 mm" in text
