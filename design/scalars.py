"""Real numbers and lengths: the scalar checks of every input (mm).

A real number is a Python ``int`` or ``float``, a numpy integer or floating
scalar, or a 0-d real numpy array. ``bool``, ``str``, ``bytes``, ``None``, complex
numbers and any other type are an
:class:`~cagegrasp.exceptions.InvalidParameterError` naming the field and the
type (``"42.5"`` is never read as 42.5). Every length is at most
:data:`MAX_LENGTH_MM` (docs/limits.md). :mod:`cagegrasp.design.validate`
builds the entry-point checks on these.
"""

from __future__ import annotations

import math
import numbers
import sys
from typing import TYPE_CHECKING, Any

from cagegrasp.exceptions import InvalidParameterError

if TYPE_CHECKING:
    from collections.abc import Sequence

#: The largest length (mm) any input may have: 1 km. Design lengths, foam,
#: object radii, disc radii and distances, exact-check tolerances.
MAX_LENGTH_MM = 1.0e6


def real(field: str, value: Any) -> float:
    """``value`` as a float if it is a real number (module docstring), else an error naming ``field``.

    Finiteness is not checked here (:func:`finite` does); NaN and inf pass as floats.
    """
    np = sys.modules.get("numpy")  # a numpy value means numpy is loaded: none imported here
    reals: tuple = (numbers.Real,)
    bools: tuple = (bool,)
    if np is not None:
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value[()]
        reals, bools = (numbers.Real, np.integer, np.floating), (bool, np.bool_)
    if isinstance(value, bools) or not isinstance(value, reals):
        raise InvalidParameterError(field, value,
                                    f"must be a real number, not {type(value).__name__}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):  # an exotic Real subclass
        raise InvalidParameterError(field, value, "must be a real number") from None


def finite(field: str, value: Any) -> float:
    """A finite real number as a float, else an error naming ``field``."""
    x = real(field, value)
    if not math.isfinite(x):
        raise InvalidParameterError(field, value, "must be a finite real number")
    return x


def length(field: str, value: Any, maximum: float = MAX_LENGTH_MM, what: str = "1 km") -> float:
    """A positive length (mm) of at most ``maximum``, else an error naming ``field``."""
    x = finite(field, value)
    if x <= 0.0:
        raise InvalidParameterError(field, value, "must be a positive length (mm)")
    if x > maximum:
        raise InvalidParameterError(field, value, f"must be at most {maximum:g} mm ({what})")
    return x


def integer(field: str, value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """A whole number (a Python ``int`` or a numpy integer) in ``[lo, hi]``, else an error naming ``field``.

    ``bool``, floats (``2.5``, and ``2.0`` too: a count is not a measurement),
    strings and ``None`` are refused by type.
    """
    np = sys.modules.get("numpy")  # a numpy value means numpy is loaded: none imported here
    ints: tuple = (int,)
    bools: tuple = (bool,)
    if np is not None:
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iu":
            value = value[()]
        ints, bools = (int, np.integer), (bool, np.bool_)
    if isinstance(value, bools) or not isinstance(value, ints):
        raise InvalidParameterError(field, value, f"must be a whole number, not {type(value).__name__}")
    n = int(value)
    if (lo is not None and n < lo) or (hi is not None and n > hi):
        where = (f"from {lo} to {hi}" if lo is not None and hi is not None
                 else f"at least {lo}" if lo is not None else f"at most {hi}")
        raise InvalidParameterError(field, n, f"must be a whole number {where}")
    return n


def boolean(field: str, value: Any) -> bool:
    """``True`` or ``False`` (a numpy bool too), else an error naming ``field`` (no truthy strings)."""
    np = sys.modules.get("numpy")
    if isinstance(value, (bool,) if np is None else (bool, np.bool_)):
        return bool(value)
    raise InvalidParameterError(field, value, f"must be True or False, not {type(value).__name__}")


def choice(field: str, value: Any, options: Sequence[str]) -> str:
    """One of the strings ``options`` (case-sensitive), else an error naming ``field`` and them."""
    if not isinstance(value, str) or value not in options:
        raise InvalidParameterError(field, value, "must be one of " + ", ".join(map(str, options)))
    return value


def bounded(field: str, value: Any, lo: float, hi: float, unit: str = "") -> float:
    """A finite real number in ``[lo, hi]``, else an error naming ``field`` and the interval."""
    x = finite(field, value)
    if not lo <= x <= hi:
        raise InvalidParameterError(field, value, f"must lie within [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
    return x
