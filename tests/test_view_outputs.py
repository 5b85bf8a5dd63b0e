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
    paths = {n: g for n, g in scene.geometry.items() if "trajectory" in n}  # one tube a trial
    escaped = [n for n in paths if "escaped" in n]
    assert len(paths) == len(trials) == 8
    assert len(escaped) == sum(t["escaped"] for t in trials) == 1  # the tip, +z
    # each path is the trial's recorded ball centres (trajectory.csv), in metres with y up
    rows = [r.split(",") for r in (out / "trajectory.csv").read_text().splitlines()[1:]]
    tip = np.array([[float(r[4]), float(r[5]), float(r[6])] for r in rows if r[2] == "tip +z"])
    transform, geom = scene.graph[next(n for n in scene.graph.nodes_geometry if "escaped" in n)]
    v = scene.geometry[geom].vertices @ transform[:3, :3].T + transform[:3, 3]
    v_mm = 1e3 * np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])  # back to the hand frame (mm)
    # the tube (radius 0.8 mm) runs along the recorded path, from its start
    seg_a, seg_b = tip[:-1], tip[1:]

    def distance_to_path(p):
        d = seg_b - seg_a
        t = np.clip(np.einsum("ij,ij->i", p - seg_a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1)
        return np.min(np.linalg.norm(seg_a + t[:, None] * d - p, axis=1))

    from cagegrasp.studies.view import TUBE_RADIUS

    slack = 1e-3  # mm: trajectory.csv rounds to 1e-4 mm, the glTF stores float32 metres
    sample = v_mm[:: max(1, len(v_mm) // 300)]
    assert max(distance_to_path(p) for p in sample) <= TUBE_RADIUS + slack
    assert np.min(np.linalg.norm(v_mm - tip[0], axis=1)) <= TUBE_RADIUS + slack
    assert v_mm[:, 2].max() > tip[:, 2].max() - 1.0  # it climbs out through the tip opening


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
