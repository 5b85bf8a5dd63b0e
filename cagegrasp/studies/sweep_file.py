"""The output file of a sweep: its provenance, a lock, rows checked on resume, rewritten atomically.

A sweep CSV holds a provenance line, a header and one row per solved case. The
provenance line (:func:`provenance_line`) is a comment, ``# cagegrasp sweep``
followed by a JSON object: the design's name and the SHA-256 of its content,
the condition, the design's ``max_strain``, the exact check's tolerance,
``exact`` and the objects of ``sweep --object`` (read the file with ``csv`` after skipping it, or
``pandas.read_csv(path, skiprows=1)``; :func:`cagegrasp.studies.sweep.read_rows` does).
A resume whose configuration differs is refused before anything is touched
(:class:`~cagegrasp.exceptions.InvalidParameterError` naming the first field
that differs and both values): rows of another design or condition never mix.

While a sweep runs, :class:`OutputLock` holds an exclusive ``fcntl`` lock on
``.NAME.lock`` beside the file (it holds the PID of the holder): a second
sweep on the same file is refused at once, naming that PID.

 On resume
(:func:`open_output`) every row is checked: it must parse completely (as many
cells as the header, UTF-8, one line) and each cell must lie in its column's
domain (:data:`RULES`: the key's radii positive with ``r_min <= r_max``, foam
bounds non-negative and ordered, ``max_strain`` in (0, 1], angles, foam and
margins finite numbers or empty, ``limiting`` a margin's name, ``feasible``
true/false, ...). A row that fails, a line cut short (no final newline) and a
second row of a key already seen are dropped, so their cases are solved again;
the file is then rewritten atomically (a temporary file in the same folder,
flushed and synced, renamed over the old one), so that an interruption leaves
either the old file or the new one.

Rows are appended by :class:`RowWriter`, one unbuffered write per row; if a
write fails (a full disk), the file is cut back to its size before that row and
a :class:`~cagegrasp.exceptions.StorageError` names the file and the reason: the
file is as it was before the failing row. Lengths in mm, angles in deg.
"""

from __future__ import annotations

import csv
import errno
import fcntl
import hashlib
import io
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from cagegrasp.design.conditions import MARGIN_NAMES
from cagegrasp.exceptions import InvalidParameterError, StorageError
from cagegrasp.studies.sweep_case import KEY_COLUMNS, fmt

if TYPE_CHECKING:
    from cagegrasp.design.hand import HandDesign
    from cagegrasp.design.objects import Inscribed, ObjectModel

_write = os.write  #: the one low-level write (a test replaces it to simulate a full disk)


def _number(text: str) -> float | None:
    try:
        x = float(text)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _key_number(ok: Callable[[float], bool]) -> Callable[[str], bool]:
    """A key cell: a finite number written as the sweep writes it (resume keys match exactly)."""
    def rule(text: str) -> bool:
        x = _number(text)
        return x is not None and fmt(x) == text and ok(x)
    return rule


def _optional_number(text: str) -> bool:
    return text == "" or _number(text) is not None


def _optional_nonneg(text: str) -> bool:
    return text == "" or (_number(text) is not None and _number(text) >= 0.0)


def _verdict(text: str) -> bool:
    from cagegrasp.kinematics.exact.hand import VERDICTS

    return text in VERDICTS or text == "" or text.startswith("error: ")


#: The domain of each column: a predicate on the cell's text.
RULES: dict[str, Callable[[str], bool]] = {
    "r_min": _key_number(lambda x: x > 0.0),
    "r_max": _key_number(lambda x: x > 0.0),
    "foam_min": _key_number(lambda x: x >= 0.0),
    "foam_max": _key_number(lambda x: x >= 0.0),
    "max_strain": _key_number(lambda x: 0.0 < x <= 1.0),
    "q1": _optional_number, "q2": _optional_number, "foam": _optional_nonneg,
    "margin": _optional_number, "margin_tip": _optional_number, "margin_side": _optional_number,
    "margin_soft": _optional_number, "margin_fit": _optional_number,
    "limiting": lambda t: t == "" or t in MARGIN_NAMES,
    "feasible": lambda t: t in ("true", "false"),
    "status": lambda t: t.strip() != "",
    "exact_rigid_lo": _optional_number, "exact_rigid_hi": _optional_number,
    "exact_soft_sup": _optional_number, "exact_grasp_lo": _optional_number,
    "exact_grasp_hi": _optional_number, "exact_bound": _optional_nonneg,
    "exact_verdict": _verdict,
    "object": lambda t: t.strip() != "",
    "inscribed_radius": _optional_nonneg, "inscribed_bound": _optional_nonneg,
    "placement_clearance": _optional_number, "placement_limiting": lambda t: True,
}


def row_is_valid(cells: Sequence[str], header: Sequence[str]) -> bool:
    """Whether a parsed row has every cell of ``header``, each in its column's domain."""
    if len(cells) != len(header):
        return False
    values = dict(zip(header, cells))
    if not all(RULES.get(name, lambda t: True)(text) for name, text in values.items()):
        return False
    return (float(values["r_min"]) <= float(values["r_max"])
            and float(values["foam_min"]) <= float(values["foam_max"]))


def _parse_line(line: bytes) -> list[str] | None:
    """The cells of one CSV line (without its newline), or None if it is not one UTF-8 record."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError:
        return None
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error:
        return None
    return rows[0] if len(rows) == 1 else None


PROVENANCE_PREFIX = b"# cagegrasp sweep "
#: The provenance fields, in the order a resume compares them.
PROVENANCE_FIELDS = ("design", "design_sha256", "condition", "max_strain", "tolerance", "exact",
                     "objects")


def design_digest(design: HandDesign) -> str:
    """The SHA-256 of a design's content (its design-file mapping as canonical JSON)."""
    text = json.dumps(design.to_dict(), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def provenance(design: HandDesign, condition: str, tolerance: float, exact: bool,
               objects: Sequence[tuple[ObjectModel, Inscribed]] | None = None) -> dict:
    """What a sweep file's rows depend on besides their keys (module docstring).

    ``tolerance`` is recorded as None when it has no effect (no exact column and
    the paper's condition, which is not certified). ``objects``: the prepared
    objects of ``sweep --object`` (``(ObjectModel, Inscribed)`` pairs), recorded by
    name, shape, radius used and, for a mesh, the SHA-256 of its vertices and faces
    (absent for a sweep of radii), so a resume with other objects is refused.
    """
    used = exact or condition == "sound"
    prov = {"design": design.name, "design_sha256": design_digest(design), "condition": condition,
            "max_strain": float(design.max_strain),
            "tolerance": float(tolerance) if used else None, "exact": bool(exact)}
    if objects:
        prov["objects"] = [object_record(o, i) for o, i in objects]
    return prov


def object_record(obj: ObjectModel, ins: Inscribed) -> dict:
    """An object as a sweep's provenance records it (name, shape, radius used, mesh digest)."""
    import numpy as np

    rec = {"name": obj.name, "shape": obj.spec, "radius": float(ins.best.certain)}
    if not obj.is_primitive:
        h = hashlib.sha256()
        for a in (obj.vertices, obj.faces):
            h.update(memoryview(np.ascontiguousarray(a)).cast("B"))
        rec["sha256"] = h.hexdigest()
    return rec


def provenance_line(prov: dict) -> bytes:
    return PROVENANCE_PREFIX + json.dumps(prov, allow_nan=False).encode("utf-8") + b"\n"


def _check_provenance(path: Path, line: bytes | None, prov: dict) -> None:
    """Refuse a file written with another configuration (module docstring)."""
    old = None
    if line is not None and line.startswith(PROVENANCE_PREFIX):
        try:
            old = json.loads(line[len(PROVENANCE_PREFIX):].decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            old = None
    if not isinstance(old, dict):
        raise InvalidParameterError("out", str(path), "has no provenance line (its first line "
                                    "must be '# cagegrasp sweep {...}', as this version writes): "
                                    "its rows cannot be matched to this configuration; use "
                                    "another file")
    for key in PROVENANCE_FIELDS:
        if old.get(key) != prov.get(key):
            raise InvalidParameterError(key, prov.get(key), f"{path} was written with {key} = "
                                        f"{old.get(key)!r}; resume it with the same "
                                        "configuration, or write to another file")


def open_output(path: Path, header: Sequence[str], prov: dict | None = None) -> set[tuple[str, ...]]:
    """Prepare ``path`` for appending and return the keys of the valid rows it has (module docstring).

    A missing or empty file gets the provenance line ``prov`` and the header. A
    file of another configuration (:func:`_check_provenance`) or with another
    header is an error, and the file is left untouched.

    Raises:
        InvalidParameterError: another provenance or header, or the file cannot be read.
        StorageError: the file cannot be written (the old file is left as it was).
    """
    path = Path(path)
    prefix = b"" if prov is None else provenance_line(prov)
    head = prefix + (",".join(header) + "\n").encode()
    try:
        if not path.exists() or path.stat().st_size == 0:
            replace_atomically(path, head)
            return set()
        data = path.read_bytes()
    except OSError as exc:
        raise InvalidParameterError("out", str(path), f"cannot be read: {exc.strerror or exc}") from None
    lines = data.split(b"\n")
    if prov is not None:
        _check_provenance(path, lines[0] if len(lines) > 1 else None, prov)
        prefix, lines = lines[0] + b"\n", lines[1:]
    complete, tail = lines[:-1], lines[-1]  # tail: after the last newline (a cut write if any)
    first = _parse_line(complete[0]) if complete else None
    if first is None or tuple(first) != tuple(header):
        raise InvalidParameterError("out", str(path), "exists with other columns "
                                    f"({','.join(first) if first else 'none'}); use another file "
                                    "or the flags it was written with")
    n = len(KEY_COLUMNS)
    keys, kept, dropped = set(), [complete[0]], bool(tail)
    for line in complete[1:]:
        cells = _parse_line(line)
        if cells is None or not row_is_valid(cells, header) or tuple(cells[:n]) in keys:
            dropped = True
            continue
        keys.add(tuple(cells[:n]))
        kept.append(line)
    if dropped:
        replace_atomically(path, prefix + b"\n".join(kept) + b"\n")
    return keys


class OutputLock:
    """An exclusive lock on a sweep file while it is written (module docstring).

    ``with OutputLock(path): ...``; a second holder gets an
    :class:`~cagegrasp.exceptions.InvalidParameterError` naming ``out`` and the
    first holder's PID, at once (no waiting). The lock file is removed on exit.
    """

    def __init__(self, path: str | Path):
        path = Path(path)
        self.path = path.with_name(f".{path.name}.lock")
        self.fd = None

    def __enter__(self) -> "OutputLock":
        for _ in range(5):  # the holder may remove the file between our open and our lock
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise StorageError("out", str(self.path), exc.strerror or str(exc)) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise StorageError("out", str(self.path), exc.strerror or str(exc)) from None
                raise InvalidParameterError("out", str(self.path.with_name(self.path.name[1:-5])),
                                            f"is being written by another sweep (PID {holder}); "
                                            "wait for it to finish, or use another file") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self.fd = fd
                return self
            os.close(fd)
        raise StorageError("out", str(self.path), "the lock file keeps being replaced")

    def __exit__(self, *exc) -> None:
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)  # releases the lock
        self.fd = None


def replace_atomically(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in its folder and a rename.

    Raises:
        StorageError: the temporary file cannot be written (it is removed; ``path``
            is left as it was).
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise StorageError("out", str(path), exc.strerror or str(exc)) from None


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[_write(fd, view):]


class RowWriter:
    """Appends CSV rows to a sweep file, one unbuffered write per row (module docstring).

    ``with RowWriter(path) as w: w.writerow(cells)``.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.fd = None

    def __enter__(self) -> "RowWriter":
        try:
            self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise StorageError("out", str(self.path), exc.strerror or str(exc)) from None
        return self

    def __exit__(self, *exc) -> None:
        os.close(self.fd)
        self.fd = None

    def writerow(self, cells: Sequence[str]) -> None:
        """Append one row; on failure cut the file back to its size before it and raise."""
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        data = buf.getvalue().encode("utf-8")
        size = os.fstat(self.fd).st_size
        try:
            _write_all(self.fd, data)
        except OSError as exc:
            try:
                os.ftruncate(self.fd, size)
            except OSError:  # pragma: no cover - the disk refuses even to shrink the file
                pass
            raise StorageError("out", str(self.path), exc.strerror or str(exc)) from None
