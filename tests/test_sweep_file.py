"""The sweep's output file: corrupt rows dropped on resume, atomic rewrites, a full disk,
its provenance checked on resume, its lock, a rejected run, a symlink."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import subprocess
import sys
import time

import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import InvalidParameterError, StorageError
from cagegrasp.studies import sweep_file
from cagegrasp.studies.sweep import columns, make_cases, read_rows, run_sweep
from cagegrasp.studies.sweep_file import row_is_valid

RADII = (38.0, 40.0, 42.0, 44.0, 46.0, 48.0, 50.0, 52.0)


@pytest.fixture(scope="module")
def design():
    return load_design("maeda2012")


@pytest.fixture(scope="module")
def cases():
    return make_cases(RADII, None, None, [(27.0, 27.0)], (0.8,))  # 8 cases, fixed foam


@pytest.fixture(scope="module")
def reference(design, cases, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.csv"
    s = run_sweep(design, cases, out)
    assert (s.cases, s.written) == (8, 8)
    return out.read_bytes()


def _cells(line: bytes) -> list[str]:
    return line.decode().rstrip("\n").split(",")


def _join(cells) -> bytes:
    return (",".join(cells) + "\n").encode()


def test_row_domains():
    header = columns(False)
    good = ["40", "40", "27", "27", "0.8", "0", "30", "27", "1.5", "1.5", "2", "3", "3.5", "4",
            "tip", "true", "optimal"]
    assert len(good) == len(header)
    assert row_is_valid(good, header)
    assert row_is_valid(good[:5] + [""] * 9 + ["", "false", "no valid pose"], header)
    bad = {0: "garbage", 1: "-3", 4: "1.5", 4 + 0: "0", 5: "nan", 8: "inf", 14: "bottom",
           15: "maybe", 16: "", 2: "1e-0"}  # "1e-0" is 1 but not as the sweep writes it
    for i, text in bad.items():
        row = list(good)
        row[i] = text
        assert not row_is_valid(row, header), (i, text)
    assert not row_is_valid(good[:-1], header)  # a cell short
    assert not row_is_valid(["50", "40"] + good[2:], header)  # r_min > r_max
    assert not row_is_valid(good[:2] + ["30", "27"] + good[4:], header)  # foam_min > foam_max


def test_corrupt_rows_are_dropped_and_solved_again(design, cases, reference, tmp_path):
    lines = reference.splitlines(keepends=True)
    head, rows = lines[0] + lines[1], lines[2:]  # the provenance line and the header
    strain = columns(False).index("max_strain")
    feas = columns(False).index("feasible")
    bad_strain = _cells(rows[3])
    bad_strain[strain] = "1.5"
    bad_feasible = _cells(rows[4])
    bad_feasible[feas] = "maybe"
    corrupt = [head, rows[0], rows[1], rows[2],
               b"garbage,,\n",                 # the hand-cut row
               _join(bad_strain),              # max_strain outside (0, 1]
               _join(bad_feasible),            # feasible neither true nor false
               rows[0],                        # a second copy of a row
               b"\xff\xfe,40\n",               # not UTF-8
               rows[5][: len(rows[5]) // 2] + b"\n",  # a row cut short, then a newline
               rows[6]]
    out = tmp_path / "s.csv"
    out.write_bytes(b"".join(corrupt) + rows[7][:10])  # and a last line cut short
    s = run_sweep(design, cases, out)
    # kept: rows 0, 1, 2, 6; solved again: 3, 4, 5, 7
    assert (s.skipped, s.written) == (4, 4)
    got = out.read_bytes().splitlines(keepends=True)
    assert got[0] + got[1] == head and sorted(got[2:]) == sorted(rows)  # the uninterrupted run's rows
    s = run_sweep(design, cases, out)  # a rerun counts each row once and writes nothing
    assert (s.skipped, s.written) == (8, 0)
    assert sorted(out.read_bytes().splitlines(keepends=True)[2:]) == sorted(rows)
    assert [p.name for p in tmp_path.iterdir()] == ["s.csv"]  # no temporary file left


def _full_disk_after(monkeypatch, n_ok: int):
    """The n_ok+1-th write writes half its bytes, then the disk is full."""
    calls = {"n": 0}
    real = os.write

    def write(fd, data):
        calls["n"] += 1
        if calls["n"] <= n_ok:
            return real(fd, data)
        if calls["n"] == n_ok + 1 and len(data) > 1:
            return real(fd, bytes(data[: len(data) // 2]))
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(sweep_file, "_write", write)


def test_full_disk_leaves_the_file_as_before_the_failing_row(design, cases, reference, tmp_path,
                                                            monkeypatch):
    lines = reference.splitlines(keepends=True)
    out = tmp_path / "s.csv"
    # the provenance line and the header (1 write), 3 rows, then the 4th row meets a full disk
    _full_disk_after(monkeypatch, 4)
    with pytest.raises(StorageError) as err:
        run_sweep(design, cases, out)
    assert err.value.field == "out" and "No space left on device" in str(err.value)
    assert out.read_bytes() == b"".join(lines[:5])  # head and 3 whole rows, nothing partial
    monkeypatch.undo()
    s = run_sweep(design, cases, out)  # free space again: resume
    assert (s.skipped, s.written) == (3, 5) and out.read_bytes() == reference


def test_full_disk_during_the_rewrite_keeps_the_old_file(design, cases, reference, tmp_path,
                                                         monkeypatch):
    lines = reference.splitlines(keepends=True)
    out = tmp_path / "s.csv"
    before = b"".join(lines[:4]) + b"garbage,,\n"  # a row to drop: a rewrite
    out.write_bytes(before)
    _full_disk_after(monkeypatch, 0)
    with pytest.raises(StorageError):
        run_sweep(design, cases, out)
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.csv"]


def test_cli_full_disk_is_exit_3_with_one_line(tmp_path, monkeypatch, capsys):
    out = tmp_path / "s.csv"
    _full_disk_after(monkeypatch, 1)
    code = main(["sweep", "maeda2012", "--radius", "40,42", "--foam", "27", "--out", str(out)])
    _, err = capsys.readouterr()
    assert code == 3
    assert err.count("\n") == 1 and "--out" in err and "No space left on device" in err
    assert "Traceback" not in err
    assert not out.exists()  # no row written: the file this run created is removed


def test_exact_row_without_a_cage_pocket(tmp_path, capsys):
    """Found by the fuzz test: a case whose pose has no cage pocket (empty rigid range)."""
    out = tmp_path / "s.csv"
    code = main(["sweep", "compact_gripper", "--radius", "40", "--foam", "40", "--max-strain", "0.8",
                 "--out", str(out), "--exact", "--tolerance", "0.5"], reraise=True)
    capsys.readouterr()
    assert code == 0
    rows = read_rows(out)
    assert len(rows) == 1 and row_is_valid(list(rows[0].values()), columns(True))
    row = rows[0]
    # the optimum of this case has no cage pocket: empty ranges, and an empty range never holds
    assert row["exact_rigid_lo"] == row["exact_rigid_hi"] == row["exact_grasp_lo"] == ""
    assert row["exact_verdict"] == "fails" and float(row["exact_bound"]) <= 0.5


# ----------------------------------------------------------------- provenance, lock, symlink
def test_the_file_records_its_configuration(design, reference, tmp_path):
    from cagegrasp.studies.sweep import read_provenance
    from cagegrasp.studies.sweep_file import design_digest

    out = tmp_path / "s.csv"
    out.write_bytes(reference)
    prov = read_provenance(out)
    # an independent digest: the design file's mapping as canonical JSON, hashed here
    text = json.dumps(design.to_dict(), sort_keys=True)
    assert prov == {"design": "maeda2012", "design_sha256": hashlib.sha256(text.encode()).hexdigest(),
                    "condition": "sound", "max_strain": design.max_strain, "tolerance": 0.25,
                    "exact": False}
    assert design_digest(design.replace(link_width=design.link_width + 1e-9)) != prov["design_sha256"]


@pytest.mark.parametrize("change, field, old, new", [
    (dict(design="compact_gripper"), "design", "'maeda2012'", "'compact_gripper'"),
    (dict(condition="paper"), "condition", "'sound'", "'paper'"),
    (dict(tolerance=5.0), "tolerance", "0.25", "5"),
    (dict(exact=True), "exact", "False", "True"),
])
def test_a_resume_with_another_configuration_is_refused_and_touches_nothing(
        design, cases, reference, tmp_path, change, field, old, new):
    out = tmp_path / "s.csv"
    out.write_bytes(reference)
    kwargs = dict(change)
    d = load_design(kwargs.pop("design")) if "design" in kwargs else design
    with pytest.raises(InvalidParameterError) as err:
        run_sweep(d, cases, out, **kwargs)
    assert err.value.field == field
    assert f"written with {field} = {old}" in str(err.value) and f"= {new} is invalid" in str(err.value)
    assert out.read_bytes() == reference
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]  # no lock or temporary file left


def test_cli_resume_with_another_condition_is_exit_2_naming_the_flag(reference, tmp_path, capsys):
    out = tmp_path / "s.csv"
    out.write_bytes(reference)
    code = main(["sweep", "maeda2012", "--radius", "38:52:2", "--foam", "27", "--max-strain", "0.8",
                 "--condition", "paper", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("cagegrasp sweep: error: --condition = 'paper' is invalid")
    assert "written with condition = 'sound'" in err
    assert out.read_bytes() == reference


def test_a_file_without_provenance_is_refused(design, cases, reference, tmp_path):
    out = tmp_path / "s.csv"
    old = b"".join(reference.splitlines(keepends=True)[1:])  # an older version's file: header first
    out.write_bytes(old)
    with pytest.raises(InvalidParameterError) as err:
        run_sweep(design, cases, out)
    assert err.value.field == "out" and "no provenance line" in str(err.value)
    assert out.read_bytes() == old


def test_a_second_writer_is_refused_at_once_with_the_holders_pid(tmp_path, capsys):
    out = tmp_path / "s.csv"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom cagegrasp.studies.sweep_file import OutputLock\n"
         f"with OutputLock({str(out)!r}):\n    print('locked', flush=True)\n    sys.stdin.readline()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        t0 = time.monotonic()
        code = main(["sweep", "maeda2012", "--radius", "40", "--foam", "27", "--out", str(out)])
        waited = time.monotonic() - t0
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1
        assert f"PID {holder.pid}" in err and "another sweep" in err
        assert waited < 30.0  # refused, not queued behind the holder (a sweep case takes longer)
        assert not out.exists()  # the refused run wrote nothing
    finally:
        holder.communicate("\n", timeout=30)
    assert holder.returncode == 0
    assert not (tmp_path / ".s.csv.lock").exists()  # the holder removed its lock file


def test_a_rejected_run_leaves_no_file(design, cases, tmp_path, monkeypatch):
    from cagegrasp.studies import sweep_solver

    def refuse(self, case):
        raise InvalidParameterError("tolerance", 1e-9, "a stand-in for a case the worker refuses")

    monkeypatch.setattr(sweep_solver.CaseSolver, "row", refuse)
    out = tmp_path / "s.csv"
    with pytest.raises(InvalidParameterError):
        run_sweep(design, cases, out)
    assert list(tmp_path.iterdir()) == []


def test_a_symlink_out_is_followed_not_replaced(design, cases, reference, tmp_path):
    target = tmp_path / "data" / "real.csv"
    target.parent.mkdir()
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    s = run_sweep(design, cases, link)
    assert s.written == 8 and s.out == str(link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes() == reference
    s = run_sweep(design, cases, link)  # resumed through the link
    assert (s.skipped, s.written) == (8, 0) and link.is_symlink()
