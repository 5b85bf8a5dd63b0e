"""The one exception hierarchy of cagegrasp.

Every error the project raises on purpose derives from :class:`CagegraspError`.
Each subclass carries the offending values as attributes, so that callers (the
CLI, robot code) can report them without parsing the message. The CLI prints
``str(error)`` and exits with code 2 for any :class:`InputError`.

Hierarchy::

    CagegraspError
    ├── InputError                 bad input: the user can fix it
    │   ├── InvalidParameterError  a field has a value outside what is allowed
    │   │   └── ResourceLimitError a request the resource budget cannot hold (names one that fits)
    │   ├── UnknownKeyError        a design file has a key that does not exist
    │   ├── MissingKeyError        a design file lacks a required key
    │   ├── UnknownDesignError     a design name that is neither bundled nor a file
    │   ├── TriangleInequalityError three distances that cannot form a triangle
    │   ├── PoseOutOfLimitsError   a joint angle outside the design's limits
    │   ├── CollisionError         a pose in which the hand collides with itself
    │   └── ObjectError            an object (spec, mesh or object file) that cannot be used
    │       └── BadMeshError       a mesh that is unreadable, empty, open, flat or too large
    ├── NotApplicableError         the sufficient condition is not applicable (domain)
    ├── ResourceNotFoundError      an installed data resource (e.g. robot URDFs) is missing
    ├── StorageError               an output file cannot be written (a full disk, permissions)
    └── SolverError                a numerical backend failed (wraps its message)
        ├── NotConvergedError      the solver did not converge: never an optimum
        ├── BudgetExceededError    a computation ran over its time budget after all
        └── ExecutorError          a task or the Dask cluster failed (exit 3)
"""

from __future__ import annotations

import difflib
from typing import Any, Iterable


class CagegraspError(Exception):
    """Base class of every error raised on purpose by cagegrasp.

    An error crosses a process boundary (a Dask worker) with its class and its
    attributes: :meth:`__reduce__` rebuilds it without calling ``__init__``
    (whose arguments differ per subclass), so an ``InputError`` raised on a
    worker is still an ``InputError`` (exit 2) where the task was submitted.
    """

    def __reduce__(self):
        return _rebuild, (type(self), self.args, dict(self.__dict__))


class InputError(CagegraspError, ValueError):
    """Invalid input: the message names the field, the value and what is allowed."""


class InvalidParameterError(InputError):
    """A field has a value outside its allowed set.

    Attributes:
        field: name of the field, as in design files and CLI flags.
        value: the offending value.
        allowed: human-readable description of what is allowed.
    """

    def __init__(self, field: str, value: Any, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {_fmt(value)} is invalid: {allowed}")


class ResourceLimitError(InvalidParameterError):
    """A request that the resource budget (memory, time) cannot hold, refused before it runs.

    Attributes:
        field, value: the request that does not fit (e.g. ``tolerance``, mm).
        needed_bytes, needed_seconds: the estimate of what it would take.
        max_bytes, max_seconds: the budget.
        smallest: the smallest value of ``field`` estimated to fit the budget.
    """

    def __init__(self, field: str, value: float, needed_bytes: float, needed_seconds: float,
                 max_bytes: float, max_seconds: float, smallest: float):
        self.needed_bytes, self.needed_seconds = needed_bytes, needed_seconds
        self.max_bytes, self.max_seconds = max_bytes, max_seconds
        self.smallest = smallest
        gib = 2.0 ** 30
        super().__init__(
            field, value,
            f"the exact check would need about {needed_bytes / gib:.3g} GiB and "
            f"{needed_seconds:.3g} s, over its budget of {max_bytes / gib:.3g} GiB and "
            f"{max_seconds:.3g} s (max_memory and max_seconds; --max-memory and --max-time); "
            f"the smallest {field} that fits is about {smallest:.2g} mm")


class UnknownKeyError(InputError):
    """A design file contains a key that is not a design parameter."""

    def __init__(self, key: str, valid: Iterable[str], source: str = "design file"):
        self.key = key
        self.valid = sorted(valid)
        self.source = source
        close = difflib.get_close_matches(key, self.valid, n=1, cutoff=0.5)
        self.suggestion = close[0] if close else None
        hint = f"; did you mean '{self.suggestion}'?" if self.suggestion else ""
        super().__init__(
            f"unknown key '{key}' in {source}{hint} (valid keys: {', '.join(self.valid)})"
        )


class MissingKeyError(InputError):
    """A design file lacks a required key."""

    def __init__(self, key: str, source: str = "design file"):
        self.key = key
        self.source = source
        super().__init__(f"missing required key '{key}' in {source}")


class UnknownDesignError(InputError):
    """A design argument that is neither a bundled design name nor a readable file."""

    def __init__(self, name: str, bundled: Iterable[str]):
        self.name = name
        self.bundled = sorted(bundled)
        close = difflib.get_close_matches(name, self.bundled, n=1, cutoff=0.6)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        super().__init__(
            f"design '{name}' is neither a bundled design ({', '.join(self.bundled)}) "
            f"nor a readable TOML file{hint}"
        )


class TriangleInequalityError(InputError):
    """Three inter-robot distances that do not form a (non-degenerate) triangle."""

    def __init__(self, d12: float, d23: float, d31: float):
        self.d12, self.d23, self.d31 = d12, d23, d31
        super().__init__(
            f"distances d12 = {_fmt(d12)}, d23 = {_fmt(d23)}, d31 = {_fmt(d31)} mm break "
            "the triangle inequality: each must be less than the sum of the other two"
        )


class PoseOutOfLimitsError(InputError):
    """A joint angle outside the design's joint limits (degrees)."""

    def __init__(self, joint: str, value_deg: float, limits_deg: tuple[float, float]):
        self.joint = joint
        self.value = value_deg
        self.limits = limits_deg
        super().__init__(
            f"{joint} = {_fmt(value_deg)} deg is outside the joint limits "
            f"[{_fmt(limits_deg[0])}, {_fmt(limits_deg[1])}] deg"
        )


class CollisionError(InputError):
    """A pose in which the hand collides with itself.

    Attributes:
        q1, q2: the pose (degrees).
        reason: which parts collide and by how much (mm).
    """

    def __init__(self, q1_deg: float, q2_deg: float, reason: str):
        self.q1 = q1_deg
        self.q2 = q2_deg
        self.reason = reason
        super().__init__(
            f"pose q1 = {_fmt(q1_deg)} deg, q2 = {_fmt(q2_deg)} deg is in collision: {reason}"
        )


class ObjectError(InputError):
    """An object argument (a primitive spec, a mesh or an object file) that cannot be used.

    Attributes:
        field: the argument (``object``, ``--object``, a key of an object file).
        value: the offending value (the spec, the path).
        allowed: what is allowed instead.
    """

    def __init__(self, field: str, value: Any, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field} = {_fmt(value)} is invalid: {allowed}")


class BadMeshError(ObjectError):
    """A mesh that cannot be an object: unreadable, empty, not watertight, of zero volume, too large.

    Attributes:
        path: the mesh file (or ``"<mesh>"`` for one given as arrays).
        reason: what is wrong, with the numbers (e.g. ``"not watertight: 12 open edges"``).
        open_edges: the number of edges used by one face only (0 if not the reason).
    """

    def __init__(self, path: str, reason: str, open_edges: int = 0):
        self.path, self.reason, self.open_edges = str(path), reason, int(open_edges)
        ObjectError.__init__(self, "mesh", str(path), reason)


class NotApplicableError(CagegraspError):
    """The paper's sufficient condition does not apply at this pose (domain)."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(f"the sufficient condition (25) is not applicable: {reason}")


class ResourceNotFoundError(CagegraspError):
    """A data resource that should come with an installed package cannot be found.

    Attributes:
        resource: what was looked for (e.g. "example-robot-data robots folder").
        searched: the places that were tried, in order.
    """

    def __init__(self, resource: str, searched: Iterable[str]):
        self.resource = resource
        self.searched = [str(s) for s in searched]
        where = "; ".join(self.searched) if self.searched else "nowhere"
        super().__init__(f"{resource} not found (searched: {where})")


class StorageError(CagegraspError):
    """An output file cannot be written; the file is left as it was before the failing write.

    Attributes:
        field: the flag or argument that names the file (e.g. ``--out``).
        path: the file.
        reason: the operating system's message (e.g. "No space left on device").
    """

    def __init__(self, field: str, path: str, reason: str):
        self.field, self.path, self.reason = field, path, reason
        super().__init__(f"{field} = {path!r} cannot be written: {reason} (the file is left as "
                         "it was before the failing write)")


class SolverError(CagegraspError):
    """A numerical backend (IPOPT, scipy) failed; the backend's message is kept."""

    def __init__(self, message: str, status: str | None = None):
        self.status = status
        super().__init__(message)


class NotConvergedError(SolverError):
    """The solver stopped without converging; its iterate is not an optimum."""

    def __init__(self, status: str, iterations: int):
        self.iterations = iterations
        super().__init__(
            f"the solver did not converge (status {status} after {iterations} iterations)",
            status=status,
        )


class BudgetExceededError(SolverError):
    """A computation that fitted its estimate ran over its time budget all the same."""

    def __init__(self, what: str, seconds: float, max_seconds: float):
        self.seconds, self.max_seconds = seconds, max_seconds
        super().__init__(f"{what} ran over its time budget: {seconds:.1f} s of {max_seconds:g} s "
                         "(give a larger tolerance or a larger time budget)", status="budget")
class ExecutorError(SolverError):
    """A task of the executor failed (its workers kept dying, or it raised), or the cluster
    cannot be reached; a resource failure (exit 3)."""

    def __init__(self, message: str):
        super().__init__(message, status="executor")


def _rebuild(cls, args, state):
    """An error of class ``cls`` with ``args`` and attributes ``state`` (unpickling)."""
    exc = cls.__new__(cls)
    exc.args = args
    exc.__dict__.update(state)
    return exc


#: Significant digits of a number echoed in a message: enough to show why
#: -20.000001 is outside [-20, 60], never a 400-digit echo.
ECHO_DIGITS = 12
ECHO_CHARS = 80  #: longest text (a string, a sequence) echoed in a message


def _fmt(value: Any) -> str:
    """``value`` for a message: numbers with at most :data:`ECHO_DIGITS` significant digits."""
    try:
        import numpy as np

        if isinstance(value, np.generic) and value.dtype.kind in "iuf":
            value = value.item()
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return f"{value:.{ECHO_DIGITS}g}"
    if isinstance(value, int):
        if abs(value) < 10 ** 15:
            return str(value)
        if abs(value) < 10 ** 308:
            return f"{float(value):.{ECHO_DIGITS}g}"
        return f"an integer of {len(str(abs(value)))} digits"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value[:8]) + (", ...]" if len(value) > 8 else "]")
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= ECHO_CHARS else text[:ECHO_CHARS - 3] + "..."
