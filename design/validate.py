"""Validation at the library's entry points: real numbers, designs, physical bounds (mm, deg).

Every public function that takes a design and numbers (``check_pose``,
``optimize``, ``select_pose``, ``exact_grasp_range``) calls :func:`entry` first,
so that the same rules hold for the CLI, notebooks and robot code:

* **Numbers** are real numbers (:func:`cagegrasp.design.scalars.real`): a Python
  ``int`` or ``float``, a numpy integer or floating scalar, or a 0-d real numpy
  array. ``bool``, ``str``, ``bytes``, ``None`` where a value is required, complex
  numbers and any other type are an
  :class:`~cagegrasp.exceptions.InvalidParameterError` naming the argument and
  the type (``"42.5"`` is not silently read as 42.5).
* **Counts, switches and choices** (:func:`~cagegrasp.design.scalars.integer`,
  :func:`~cagegrasp.design.scalars.boolean`, :func:`~cagegrasp.design.scalars.choice`):
  an integer is a Python or numpy integer (never ``2.5``, ``"3"`` or ``True``), a
  boolean is ``True`` or ``False`` (never the truthy ``"no"``), a choice is one
  of its strings exactly.
* **Designs** (:func:`as_design`) are a :class:`~cagegrasp.design.hand.HandDesign`,
  the name of a bundled design, or the path (``str`` or ``os.PathLike``) of a
  design file; anything else is the same error naming ``design``.
* **Physical bounds** (docs/limits.md): every length, distance and radius is at
  most :data:`MAX_LENGTH_MM` (1 km), and an object radius is at most
  :data:`RADIUS_FACTOR` times the hand's size (:func:`hand_size`). A radius that
  large can never be caged (the answer would be "infeasible" anyway); above the
  bound the input is taken as a mistake (``1e308`` is bad input, never an
  overflow deep in a solver).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from cagegrasp.design.hand import HandDesign, load_design
from cagegrasp.design.scalars import MAX_LENGTH_MM, boolean, bounded, choice, finite, integer, length, real  # noqa: F401
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.tolerances import EXACT_TOLERANCE_MIN

#: An object radius may be at most this many times :func:`hand_size`.
RADIUS_FACTOR = 10.0
#: The entry-point arguments that are object radii (bounded by the hand's size).
RADIUS_FIELDS = ("radius", "r_min", "r_max")
#: The entry-point arguments that are pairs (min, max).
PAIR_FIELDS = ("foam_bounds",)


def hand_size(design: HandDesign) -> float:
    """The hand's size (mm): its largest horizontal reach with the fingers stretched out.

    ``max(palm_plate_radius, finger_base_radius + l0 + l1 + l2 + link_thickness
    + foam_bounds[1])``: no point of the hand (foam included) is farther from its
    axis at any pose.
    """
    reach = (design.finger_base_radius + sum(design.link_lengths) + design.link_thickness
             + design.foam_bounds[1])
    return max(design.palm_plate_radius, reach)


def max_object_radius(design: HandDesign) -> float:
    """The largest object radius (mm) accepted for ``design``: RADIUS_FACTOR x :func:`hand_size`."""
    return RADIUS_FACTOR * hand_size(design)


def object_radius(field: str, value: Any, design: HandDesign) -> float:
    """An object radius (mm): positive and at most :func:`max_object_radius` of ``design``."""
    limit = max_object_radius(design)
    return length(field, value, min(limit, MAX_LENGTH_MM),
                  f"{RADIUS_FACTOR:g} times the size of the hand {design.name}, "
                  f"{hand_size(design):g} mm")


def as_design(design: Any, field: str = "design") -> HandDesign:
    """A :class:`HandDesign` from itself, a bundled design's name or a design file's path."""
    if isinstance(design, HandDesign):
        return design
    if isinstance(design, (str, os.PathLike)):
        return load_design(design)
    raise InvalidParameterError(field, design, "must be a HandDesign, a bundled design's name or "
                                f"the path of a design file, not {type(design).__name__}")


def pair(field: str, value: Any) -> tuple[float, float]:
    """A pair (min, max) of real numbers (a list, tuple or 1-d array of two) as floats."""
    if not isinstance(value, (list, tuple, np.ndarray)) or np.ndim(value) != 1 or len(value) != 2:
        raise InvalidParameterError(field, value, "must be a pair (min, max) of real numbers, "
                                    f"not {type(value).__name__}")
    return tuple(real(f"{field}[{i}]", v) for i, v in enumerate(value))


def _value(field: str, value: Any, design) -> Any:
    if value is None:
        return None
    if field in PAIR_FIELDS:
        return pair(field, value)
    x = real(field, value)
    if field in RADIUS_FIELDS and math.isfinite(x) and x > 0.0:
        return object_radius(field, x, design)
    return x


def entry(design: Any, **values: Any) -> tuple:
    """Validate a library call's arguments: ``(HandDesign, *values)`` in the order given.

    ``design`` goes through :func:`as_design`; each value is None (left for the
    callee's default), a pair (``foam_bounds``: a list, tuple or 1-d array of two
    real numbers, returned as a tuple of floats) or a real number (returned as a
    float; :func:`real`). Object radii (:data:`RADIUS_FIELDS`) are also checked
    against :func:`max_object_radius`. Signs, finiteness and ranges are left to
    the callee, whose messages are more specific.

    Example::

        design, radius, foam = entry(design, radius=radius, foam=foam)
    """
    d = as_design(design)
    return (d,) + tuple(_value(k, v, d) for k, v in values.items())


def check_tolerance(tolerance: float) -> float:
    """The exact check's tolerance (mm): a length of at least :data:`EXACT_TOLERANCE_MIN`.

    Here, not in the exact check's package, so a process that only validates a
    request (the client of a distributed sweep) does not import the check.
    """
    t = length("tolerance", tolerance)
    if t < EXACT_TOLERANCE_MIN:
        raise InvalidParameterError("tolerance", t, f"must be at least {EXACT_TOLERANCE_MIN:g} mm")
    return t
