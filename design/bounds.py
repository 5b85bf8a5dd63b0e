"""Co-design bounds files: the min/max of each varied design key (mm), validated.

A bounds file is flat TOML; every key is optional and names a design key that
``codesign`` may vary (the others keep the base design's value)::

    finger_base_radius = [60.0, 85.0]        # [min, max] (mm)
    link_lengths = [[30, 50], [35, 60], 35]  # per link: [min, max], or one number: fixed
    link_thickness = [24.0, 40.0]
    link_width = [24.0, 44.0]
    foam = [0.0, 40.0]                       # one foam shared by every object range

``min == max`` fixes a key. The manufacturing constraints hold for every design
``codesign`` returns (they are rows of its NLP, :data:`CONSTRAINTS`):

* ``link_thickness <= finger_base_radius`` (the base link stands on the palm
  clear of the axis);
* ``link_lengths[0] >= link_thickness / 2`` (the first knuckle above the palm,
  as :class:`~cagegrasp.design.hand.HandDesign` requires);
* ``finger_base_radius <= palm_plate_radius`` (the fingers stand on the palm):
  a bound, checked here.

Errors (:class:`~cagegrasp.exceptions.InvalidParameterError`,
:class:`~cagegrasp.exceptions.UnknownKeyError`) name the key: an unknown key,
a malformed pair, ``min > max``, a length that is not positive, a negative
foam, a ``finger_base_radius`` above the palm, or bounds whose constraints no
design can meet.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from cagegrasp.design.hand import HandDesign, read_toml
from cagegrasp.design.scalars import MAX_LENGTH_MM, finite
from cagegrasp.exceptions import InvalidParameterError, UnknownKeyError

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy as np

#: The design vector of co-design, in this order (mm): ``rho0, l0, l1, l2, thickness, width, foam``.
VECTOR_KEYS = ("finger_base_radius", "link_lengths[0]", "link_lengths[1]", "link_lengths[2]",
               "link_thickness", "link_width", "foam")
FILE_KEYS = ("finger_base_radius", "link_lengths", "link_thickness", "link_width", "foam")
CONSTRAINTS = ("link_thickness <= finger_base_radius", "link_lengths[0] >= link_thickness / 2",
               "finger_base_radius <= palm_plate_radius")


def base_vector(design: HandDesign) -> tuple[float, ...]:
    """The design's values of :data:`VECTOR_KEYS` (mm)."""
    return (design.finger_base_radius, *design.link_lengths, design.link_thickness,
            design.link_width, design.foam)


def design_at(base: HandDesign, v: Sequence[float] | np.ndarray, name: str | None = None) -> HandDesign:
    """``base`` with the :data:`VECTOR_KEYS` values ``v`` (mm); the foam bounds widened to
    contain the foam (validated by :class:`HandDesign`)."""
    v = [float(x) for x in v]
    lo, hi = base.foam_bounds
    return base.replace(name=name or base.name, finger_base_radius=v[0], link_lengths=tuple(v[1:4]),
                        link_thickness=v[4], link_width=v[5], foam=v[6],
                        foam_bounds=(min(lo, v[6]), max(hi, v[6])))


@dataclass(frozen=True)
class DesignBounds:
    """``lo``, ``hi``: per :data:`VECTOR_KEYS` entry (mm); equal ends: not varied."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    @property
    def varied(self) -> tuple[str, ...]:
        """The keys with ``lo < hi``."""
        return tuple(k for k, a, b in zip(VECTOR_KEYS, self.lo, self.hi) if a < b)

    def to_dict(self) -> dict:
        return {k: [a, b] for k, a, b in zip(VECTOR_KEYS, self.lo, self.hi)}


def _number(key: str, value: Any) -> float:
    x = finite(key, value)  # numpy numbers too; never a bool or a string
    if abs(x) > MAX_LENGTH_MM:
        raise InvalidParameterError(key, value, f"must be at most {MAX_LENGTH_MM:g} mm (1 km)")
    return x


def _pair(key: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple, str, bytes, dict)) and value is not None:
        x = _number(key, value)
        return x, x
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InvalidParameterError(key, value, "must be [min, max] (mm) or one number (fixed)")
    lo, hi = _number(f"{key} min", value[0]), _number(f"{key} max", value[1])
    if lo > hi:
        raise InvalidParameterError(key, [lo, hi], "min must not exceed max")
    return lo, hi


def parse_bounds(data: Mapping[str, Any], base: HandDesign, source: str = "bounds") -> DesignBounds:
    """Validate a bounds mapping (module docstring) against the base design.

    ``data`` is a mapping (a bounds file's TOML); ``base`` a
    :class:`~cagegrasp.design.hand.HandDesign`; anything else is an error naming them.
    """
    if not isinstance(data, Mapping):
        raise InvalidParameterError("bounds", data, "must be a mapping of design keys to [min, max] "
                                    f"(a bounds file's TOML), not {type(data).__name__}")
    if not isinstance(base, HandDesign):
        raise InvalidParameterError("base", base, f"must be a HandDesign, not {type(base).__name__}")
    for key in data:
        if key not in FILE_KEYS:
            raise UnknownKeyError(key, FILE_KEYS, source)
    vals = base_vector(base)
    lo, hi = list(vals), list(vals)
    for key in FILE_KEYS:
        if key not in data:
            continue
        if key == "link_lengths":
            ll = data[key]
            if not isinstance(ll, (list, tuple)) or len(ll) != 3:
                raise InvalidParameterError(key, ll, "must be three entries (base, proximal, "
                                            "distal), each [min, max] or one number (mm)")
            for i, entry in enumerate(ll):
                lo[1 + i], hi[1 + i] = _pair(f"link_lengths[{i}]", entry)
        else:
            j = VECTOR_KEYS.index(key)
            lo[j], hi[j] = _pair(key, data[key])
    for j, key in enumerate(VECTOR_KEYS):
        if key == "foam":
            if lo[j] < 0.0:
                raise InvalidParameterError(key, [lo[j], hi[j]], "must be >= 0 mm")
        elif lo[j] <= 0.0:
            raise InvalidParameterError(key, [lo[j], hi[j]], "must be a positive length (mm)")
    if hi[0] > base.palm_plate_radius:
        raise InvalidParameterError("finger_base_radius", [lo[0], hi[0]],
                                    f"must not exceed the base design's palm_plate_radius "
                                    f"({base.palm_plate_radius:g} mm)")
    if lo[4] > hi[0]:
        raise InvalidParameterError("link_thickness", [lo[4], hi[4]],
                                    f"min exceeds the largest finger_base_radius ({hi[0]:g} mm): "
                                    "no design has link_thickness <= finger_base_radius")
    if hi[1] < lo[4] / 2.0:
        raise InvalidParameterError("link_lengths[0]", [lo[1], hi[1]],
                                    f"max is below link_thickness / 2 ({lo[4] / 2.0:g} mm) for "
                                    "every thickness allowed")
    return DesignBounds(tuple(lo), tuple(hi))


def load_bounds(path: str | Path, base: HandDesign, field: str = "path") -> DesignBounds:
    """Read and validate a bounds file (TOML); ``field`` names the file in errors."""
    path = Path(path)
    if not path.is_file():
        raise InvalidParameterError(field, str(path), "must be an existing TOML file")
    data = read_toml(path, field)
    return parse_bounds(data, base, source=f"bounds file {path}")
