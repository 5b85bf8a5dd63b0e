"""The structure's NLP stored on disk (optimize/nlp_store.py).

The stored expressions must compute what the built ones compute, bit for bit, at
random points (two CasADi Functions, one of the built SX graph, one of the
decoded one); a damaged or foreign file must never be used; a change of the
library's source or of CasADi's version must give another file; and a folder
that cannot be written must not stop the build.
"""

import json
import os

import casadi as ca
import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.parametric import template_key
from cagegrasp.optimize import nlp, nlp_store


@pytest.fixture(scope="module")
def built():
    """The maeda2012 structure and its NLP built in memory (no file involved)."""
    st, rep = template_key(load_design("maeda2012"))
    prob, rows = _build(st, rep)
    return st, rep, prob, rows


def _build(st, rep):
    """nlp_problem's own build, with no folder at all."""
    mp = pytest.MonkeyPatch()
    mp.setenv("CAGEGRASP_CACHE_DIR", "")
    try:
        nlp.nlp_problem.cache_clear()
        return nlp.nlp_problem(st, rep)
    finally:
        nlp.nlp_problem.cache_clear()
        mp.undo()


def _values(prob, xs, ps):
    F = ca.Function("fg", [prob["x"], prob["p"]], [prob["f"], prob["g"]])
    return [np.concatenate([np.asarray(v).ravel() for v in F(x, p)]) for x, p in zip(xs, ps)]


def _points(prob, n=20, seed=3):
    rng = np.random.default_rng(seed)
    nx, np_ = prob["x"].shape[0], prob["p"].shape[0]
    return rng.uniform(-1.0, 1.0, (n, nx)), rng.uniform(0.0, 60.0, (n, np_))


def _no_home(cls):
    raise RuntimeError("Could not determine home directory.")  # what Path.home() raises


def _never():
    raise AssertionError("built again although a valid file is stored")


def test_a_stored_nlp_computes_what_the_built_one_computes(tmp_path, monkeypatch, built):
    st, rep, prob, rows = built
    monkeypatch.setenv("CAGEGRASP_CACHE_DIR", str(tmp_path))
    first = nlp_store.stored_problem(st, lambda: (prob, rows))   # writes the file
    assert first[0] is prob and len(list(tmp_path.glob("nlp-*.json"))) == 1
    again, rows2 = nlp_store.stored_problem(st, _never)          # reads it
    assert again["g"] is not prob["g"] and rows2 == rows
    xs, ps = _points(prob)
    for a, b in zip(_values(prob, xs, ps), _values(again, xs, ps)):
        assert np.array_equal(a, b, equal_nan=True)


def test_a_damaged_file_is_ignored_and_written_again(tmp_path, monkeypatch, built):
    st, rep, prob, rows = built
    monkeypatch.setenv("CAGEGRASP_CACHE_DIR", str(tmp_path))
    nlp_store.stored_problem(st, lambda: (prob, rows))
    (path,) = tmp_path.glob("nlp-*.json")
    doc = json.loads(path.read_text())
    data = doc["expressions"]
    doc["expressions"] = data[:1000] + ("0" if data[1000] != "0" else "1") + data[1001:]
    path.write_text(json.dumps(doc))
    calls = []
    got, _ = nlp_store.stored_problem(st, lambda: calls.append(1) or (prob, rows))
    assert calls == [1] and got is prob                       # the checksum caught it
    assert json.loads(path.read_text())["expressions"] == data  # and the file is whole again
    path.write_text("{not json")
    assert nlp_store.stored_problem(st, lambda: calls.append(2) or (prob, rows))[0] is prob
    assert calls == [1, 2]


def test_the_key_follows_the_source_and_casadi(monkeypatch, built):
    st = built[0]
    k0 = nlp_store.problem_key(st)
    monkeypatch.setattr(nlp_store, "source_digest", lambda: "another version of the code")
    k1 = nlp_store.problem_key(st)
    monkeypatch.setattr(nlp_store.ca, "__version__", "0.0.0")
    k2 = nlp_store.problem_key(st)
    assert len({k0, k1, k2}) == 3
    other = template_key(load_design("compact_gripper"))[0]
    if other != st:
        monkeypatch.undo()
        assert nlp_store.problem_key(other) != k0


def test_no_folder_or_an_unwritable_one_still_builds(tmp_path, monkeypatch, built):
    st, rep, prob, rows = built
    monkeypatch.setenv("CAGEGRASP_CACHE_DIR", "")
    assert nlp_store.cache_dir() is None
    assert nlp_store.stored_problem(st, lambda: (prob, rows))[0] is prob
    monkeypatch.delenv("CAGEGRASP_CACHE_DIR")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setattr(nlp_store.Path, "home", classmethod(_no_home))
    assert nlp_store.cache_dir() is None
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert nlp_store.cache_dir() == tmp_path / "xdg" / "cagegrasp"
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("CAGEGRASP_CACHE_DIR", str(blocker / "sub"))  # mkdir fails: a file is in the way
    assert nlp_store.stored_problem(st, lambda: (prob, rows))[0] is prob
    assert blocker.read_text() == ""


def test_optimize_gives_the_same_answer_from_a_stored_nlp(tmp_path, monkeypatch):
    """The whole optimiser on decoded expressions: the same answer to the last bit."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent / "benchmarks"))
    from bench_optimize import clear_caches

    from cagegrasp.optimize.optimizer import optimize

    d = load_design("maeda2012")
    answers = []
    for folder in ("", str(tmp_path), str(tmp_path)):  # built; built and written; read
        monkeypatch.setenv("CAGEGRASP_CACHE_DIR", folder)
        clear_caches(structure=True)
        r = optimize(d, r_min=40.0, r_max=45.0, certify=False)
        answers.append((r.q1, r.q2, r.foam, tuple(sorted(r.margins.items())), r.feasible))
    clear_caches(structure=True)
    assert len(list(tmp_path.glob("nlp-*.json"))) == 1
    assert answers[0] == answers[1] == answers[2]


def test_the_folder_keeps_the_newest_files_only(tmp_path, monkeypatch, built):
    st, rep, prob, rows = built
    monkeypatch.setenv("CAGEGRASP_CACHE_DIR", str(tmp_path))
    old = []
    for i in range(nlp_store.KEEP + 3):  # files of other versions of the code, oldest first
        f = tmp_path / f"nlp-old{i:02d}.json"
        f.write_text("{}")
        os.utime(f, (1000.0 + i, 1000.0 + i))
        old.append(f.name)
    nlp_store.stored_problem(st, lambda: (prob, rows))
    left = sorted(f.name for f in tmp_path.glob("nlp-*.json"))
    assert len(left) == nlp_store.KEEP
    assert sorted(old[-(nlp_store.KEEP - 1):]) == sorted(n for n in left if n.startswith("nlp-old"))
