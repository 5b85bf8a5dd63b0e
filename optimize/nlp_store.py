"""The structure's symbolic NLP kept on disk, so a new process does not rebuild it.

Building the NLP of a hand structure (:func:`cagegrasp.optimize.nlp.nlp_problem`:
the rows of docs/geometry.md sections 3-5 as CasADi SX expressions of ``x`` and
``p``) takes about 45 ms of Python, half of what a process's first ``optimize``
pays over a later one. CasADi serialises SX expressions
(``casadi.StringSerializer``): the four expressions ``x, p, f, g`` come back from
a 230 kB file in about 3 ms, and a Function of the decoded expressions computes
bit for bit what the built one does (``tests/test_nlp_store.py``).

The file's name is a SHA-256 of everything the expressions depend on:

* the CasADi version (the serial format);
* the structure (:class:`cagegrasp.kinematics.parametric.Structure`, its ``repr``:
  joint kinds, axes, placements' rotations; a structure tied to one model's
  identity is never stored);
* the source of the library itself (every ``.py`` file of ``design/``,
  ``kinematics/``, ``optimize/`` and the package's top-level modules), so any
  change of the code that builds the rows makes a new key and the old file is
  never read again.

The file holds the rows' names and bounds and a SHA-256 of the serialised
expressions, checked before they are decoded; a file that is missing, from
another format, damaged or undecodable is ignored (the NLP is built and the
file written again). Writes go to a temporary file renamed into place, so
processes that build the same structure at once (test workers, Dask workers)
leave one whole file. Nothing is written where the folder cannot be created.

Where: ``$CAGEGRASP_CACHE_DIR`` if set (set it empty to keep nothing on disk),
else ``$XDG_CACHE_HOME/cagegrasp``, else ``~/.cache/cagegrasp``. One file per
structure and version of the code, about 230 kB, and at most :data:`KEEP` files
(the oldest are removed when a new one is written); deleting the folder is
always safe.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import casadi as ca

if TYPE_CHECKING:
    from cagegrasp.kinematics.parametric import Structure

FORMAT = 1  #: the file layout; a file of another format is ignored
KEEP = 16   #: files kept in the folder, the most recently written (:func:`_prune`)
#: the library's packages whose source makes part of the key (folders next to cagegrasp/'s own modules)
SOURCE_PACKAGES = ("design", "kinematics", "optimize")


def cache_dir() -> Path | None:
    """The folder of the stored NLPs (module docstring), or None: nothing kept on disk."""
    env = os.environ.get("CAGEGRASP_CACHE_DIR")
    if env is not None:
        return Path(env).expanduser() if env.strip() else None
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except (RuntimeError, KeyError):  # no home directory to be found: keep nothing
            return None
    return Path(base) / "cagegrasp"


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of the library's source files (:data:`SOURCE_PACKAGES` and the package's
    top-level modules), paths and contents, read once per process."""
    top = importlib.util.find_spec("cagegrasp")
    files = sorted(Path(top.origin).parent.glob("*.py"))
    for name in SOURCE_PACKAGES:  # located, not imported
        for root in importlib.util.find_spec(f"cagegrasp.{name}").submodule_search_locations:
            files += sorted(Path(root).rglob("*.py"))
    h = hashlib.sha256()
    for f in files:
        h.update(f"{f.parent.name}/{f.name}\0".encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def problem_key(st: "Structure") -> str | None:
    """The file key of a structure's NLP, or None if it cannot be stored (a structure
    tied to one model's identity: its ``repr`` would differ in another process)."""
    if any(isinstance(e, tuple) and e and e[0] == "model" for e in st.model_key):
        return None
    text = "\n".join((f"format {FORMAT}", f"casadi {ca.__version__}", repr(st), source_digest()))
    return hashlib.sha256(text.encode()).hexdigest()


def _path(st: "Structure") -> Path | None:
    folder, key = cache_dir(), problem_key(st)
    return None if folder is None or key is None else folder / f"nlp-{key[:40]}.json"


def _read(path: Path) -> tuple[dict, tuple] | None:
    try:
        doc = json.loads(path.read_text())
        if doc.get("format") != FORMAT or doc.get("casadi") != ca.__version__:
            return None
        data = doc["expressions"]
        if hashlib.sha256(data.encode()).hexdigest() != doc["sha256"]:
            return None
        ds = ca.StringDeserializer(data)
        x, p, f, g = (ds.unpack() for _ in range(4))
        rows = tuple((str(n), float(lb), float(ub)) for n, lb, ub in doc["rows"])
    except (OSError, ValueError, KeyError, TypeError, RuntimeError):
        return None
    if g.shape[0] != len(rows):
        return None
    return {"x": x, "p": p, "f": f, "g": g}, rows


def _write(path: Path, nlp: dict, rows: tuple) -> None:
    s = ca.StringSerializer()
    for k in ("x", "p", "f", "g"):
        s.pack(nlp[k])
    data = s.encode()
    doc = {"format": FORMAT, "casadi": ca.__version__, "rows": [list(r) for r in rows],
           "sha256": hashlib.sha256(data.encode()).hexdigest(), "expressions": data}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as fh:
                json.dump(doc, fh)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        _prune(path.parent)
    except OSError:
        pass  # a folder we cannot write: the NLP is simply built again next time


def _prune(folder: Path) -> None:
    """Keep the :data:`KEEP` most recently written files (every change of the library's
    source makes a new key, so a developer's folder would otherwise only grow)."""
    files = sorted(folder.glob("nlp-*.json"), key=lambda f: f.stat().st_mtime, reverse=True)
    for f in files[KEEP:]:
        try:
            f.unlink()
        except OSError:
            pass  # another process removed it first


def stored_problem(st: "Structure", build: Callable[[], tuple[dict, tuple]]) -> tuple[dict, tuple]:
    """``(nlp dict, rows)`` of a structure: read from its file, else ``build()`` and stored."""
    path = _path(st)
    if path is not None:
        got = _read(path)
        if got is not None:
            return got
    nlp, rows = build()
    if path is not None:
        _write(path, nlp, rows)
    return nlp, rows
