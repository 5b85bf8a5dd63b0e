"""The output file of a sweep: rows checked on resume, rewritten atomically, appended safely.

A sweep CSV holds a header and one row per solved case. On resume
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
import io
import math
import os
from pathlib import Path
from typing import Callable, Sequence

from cagegrasp.design.conditions import MARGIN_NAMES
from cagegrasp.exceptions import InvalidParameterError, StorageError
from cagegrasp.sweep_case import KEY_COLUMNS, fmt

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


def open_output(path: Path, header: Sequence[str]) -> set[tuple[str, ...]]:
    """Prepare ``path`` for appending and return the keys of the valid rows it has (module docstring).

    A missing or empty file gets the header. A file with another header is an
    error naming ``--out``: its rows belong to another kind of sweep.

    Raises:
        InvalidParameterError: another header, or the file cannot be read.
        StorageError: the file cannot be written (the old file is left as it was).
    """
    path = Path(path)
    head = (",".join(header) + "\n").encode()
    try:
        if not path.exists() or path.stat().st_size == 0:
            replace_atomically(path, head)
            return set()
        data = path.read_bytes()
    except OSError as exc:
        raise InvalidParameterError("--out", str(path), f"cannot be read: {exc.strerror or exc}") from None
    lines = data.split(b"\n")
    complete, tail = lines[:-1], lines[-1]  # tail: after the last newline (a cut write if any)
    first = _parse_line(complete[0]) if complete else None
    if first is None or tuple(first) != tuple(header):
        raise InvalidParameterError("--out", str(path), "exists with other columns "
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
        replace_atomically(path, b"\n".join(kept) + b"\n")
    return keys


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
        raise StorageError("--out", str(path), exc.strerror or str(exc)) from None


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
            raise StorageError("--out", str(self.path), exc.strerror or str(exc)) from None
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
            raise StorageError("--out", str(self.path), exc.strerror or str(exc)) from None
