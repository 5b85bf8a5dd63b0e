"""The symmetric three-fingered hand: its parameters, validation and design files.

This is docs/geometry.md sections 1, 2 and 8. A :class:`HandDesign` is frozen and
validated on construction; every length is in millimetres and every angle in
degrees (the human-facing units). Conversion to metres and radians happens only
in :mod:`cagegrasp.kinematics.urdf`.

Design files are flat TOML with exactly the keys of :data:`DESIGN_KEYS`
(``max_strain`` optional, default 1.0; ``foam_stiffness`` optional, default
0.5 N/mm, used only by the physics check); an unknown key is an error that suggests
the nearest valid key.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import tomli_w

from cagegrasp.design.scalars import MAX_LENGTH_MM, finite, length
from cagegrasp.exceptions import (
    InvalidParameterError,
    MissingKeyError,
    UnknownDesignError,
    UnknownKeyError,
)

#: Every key of a design file, in file order; all required but ``max_strain``.
DESIGN_KEYS = (
    "name",
    "finger_base_radius",
    "palm_plate_radius",
    "palm_thickness",
    "link_lengths",
    "link_thickness",
    "link_width",
    "q1_limits",
    "q2_limits",
    "foam",
    "foam_bounds",
    "max_strain",
    "foam_stiffness",
)
OPTIONAL_KEYS = {"max_strain": 1.0, "foam_stiffness": 0.5}

#: Physical joint-angle range the model accepts at all (degrees).
ANGLE_RANGE_DEG = (-180.0, 180.0)


def check_finite(field: str, value: float) -> float:
    """Return ``float(value)`` or raise unless it is a finite real number (not a string or bool)."""
    return finite(field, value)


def check_positive(field: str, value: float) -> float:
    """Return ``value`` as a float, or raise unless it is a length in (0, MAX_LENGTH_MM] mm."""
    return length(field, value)


def _check_pair(field: str, value: Any, lo_allowed: float, hi_allowed: float, unit: str):
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InvalidParameterError(field, value, f"must be a pair [min, max] in {unit}")
    lo = check_finite(f"{field}[0]", value[0])
    hi = check_finite(f"{field}[1]", value[1])
    if lo > hi:
        raise InvalidParameterError(field, [lo, hi], "limits are reversed: min must not exceed max")
    if lo < lo_allowed or hi > hi_allowed:
        raise InvalidParameterError(
            field, [lo, hi], f"must lie within [{lo_allowed:g}, {hi_allowed:g}] {unit}"
        )
    return (lo, hi)


def check_foam(field: str, value: float, bounds: tuple[float, float]) -> float:
    """A finite foam thickness (mm) within ``bounds = (lo, hi)``, else an error naming ``field``.

    The one foam check: design files, every library entry point that takes a
    foam thickness, and the CLI all go through it.
    """
    f = check_finite(field, value)
    lo, hi = bounds
    if not lo <= f <= hi:
        raise InvalidParameterError(field, f, f"must lie within foam_bounds [{lo:g}, {hi:g}] mm")
    return f


def check_max_strain(value: float) -> float:
    """``max_strain`` must lie in (0, 1] (docs/geometry.md section 2)."""
    x = check_finite("max_strain", value)
    if not 0.0 < x <= 1.0:
        raise InvalidParameterError("max_strain", value, "must lie in (0, 1]")
    return x


@dataclass(frozen=True)
class HandDesign:
    """Parameters of the symmetric three-fingered hand (docs/geometry.md sections 1-2).

    Attributes:
        name: a label for the design.
        finger_base_radius: ``rho0``, radial position of each finger's base (mm).
        palm_plate_radius: radius of the palm plate ``z in [-palm_thickness, 0]`` (mm).
        palm_thickness: thickness of the palm plate (mm).
        link_lengths: ``(l0, l1, l2)``, base, proximal and distal link lengths (mm).
        link_thickness: cuboid size in the flexion plane, along ``n`` (mm).
        link_width: cuboid size along the joint axes ``e_t`` (mm).
        q1_limits, q2_limits: joint limits (deg).
        foam: nominal foam thickness on the links' inner faces (mm).
        foam_bounds: the range the optimiser may choose the foam from (mm).
        max_strain: fraction of the foam that can be compressed, in (0, 1].
        foam_stiffness: normal stiffness of the foam layer at small compression
            (N/mm), used by the physics check only (docs/simulation.md).
    """

    name: str
    finger_base_radius: float
    palm_plate_radius: float
    palm_thickness: float
    link_lengths: tuple[float, float, float]
    link_thickness: float
    link_width: float
    q1_limits: tuple[float, float]
    q2_limits: tuple[float, float]
    foam: float
    foam_bounds: tuple[float, float]
    max_strain: float = 1.0
    foam_stiffness: float = 0.5

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen)
        if not isinstance(self.name, str) or not self.name.strip():
            raise InvalidParameterError("name", self.name, "must be a non-empty string")
        if not self.name.isprintable() or len(self.name) > MAX_NAME_CHARS:
            raise InvalidParameterError("name", self.name, "must be printable text (no control "
                                        f"characters such as NUL), at most {MAX_NAME_CHARS} characters")
        for key in ("finger_base_radius", "palm_plate_radius", "palm_thickness",
                    "link_thickness", "link_width"):
            set_(key, check_positive(key, getattr(self, key)))
        lengths = self.link_lengths
        if not isinstance(lengths, (list, tuple)) or len(lengths) != 3:
            raise InvalidParameterError(
                "link_lengths", lengths, "must be three lengths [base, proximal, distal] in mm")
        set_("link_lengths", tuple(check_positive(f"link_lengths[{i}]", v)
                                   for i, v in enumerate(lengths)))
        set_("q1_limits", _check_pair("q1_limits", self.q1_limits, *ANGLE_RANGE_DEG, "deg"))
        set_("q2_limits", _check_pair("q2_limits", self.q2_limits, *ANGLE_RANGE_DEG, "deg"))
        fb = _check_pair("foam_bounds", self.foam_bounds, 0.0, MAX_LENGTH_MM, "mm (non-negative)")
        set_("foam_bounds", fb)
        set_("foam", check_foam("foam", self.foam, fb))
        set_("max_strain", check_max_strain(self.max_strain))
        k = check_finite("foam_stiffness", self.foam_stiffness)
        if k <= 0.0:
            raise InvalidParameterError("foam_stiffness", self.foam_stiffness, "must be a positive stiffness (N/mm)")
        set_("foam_stiffness", k)
        if self.link_lengths[0] < self.half_thickness:
            raise InvalidParameterError(
                "link_lengths", list(self.link_lengths),
                f"the base link must be at least link_thickness / 2 = {self.half_thickness:g} mm "
                "long, or the first knuckle reaches below the palm")
        if self.palm_plate_radius < self.finger_base_radius:
            raise InvalidParameterError(
                "palm_plate_radius", self.palm_plate_radius,
                f"must be at least finger_base_radius ({self.finger_base_radius:g} mm): "
                "the fingers stand on the palm")

    # -- derived -----------------------------------------------------------------
    @property
    def half_thickness(self) -> float:
        """``link_thickness / 2``: the knuckle radius and the cuboid half-size along n (mm)."""
        return 0.5 * self.link_thickness

    def soft_radius(self, foam: float | None = None) -> float:
        """``r_soft = thickness/2 + foam``: radius of the soft cylinders (mm)."""
        return self.half_thickness + (self.foam if foam is None else foam)

    def effective_radius(self, foam: float | None = None,
                         max_strain: float | None = None) -> float:
        """``thickness/2 + (1 - max_strain) foam``: the effective rigid radius (mm)."""
        f = self.foam if foam is None else foam
        s = self.max_strain if max_strain is None else max_strain
        return self.half_thickness + (1.0 - s) * f

    def replace(self, **changes: Any) -> HandDesign:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- files ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The design-file mapping (mm, deg), keys in file order."""
        d = {k: getattr(self, k) for k in DESIGN_KEYS}
        for k in ("link_lengths", "q1_limits", "q2_limits", "foam_bounds"):
            d[k] = list(d[k])
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "design") -> "HandDesign":
        """Build from a design-file mapping; unknown or missing keys are errors."""
        for key in data:
            if key not in DESIGN_KEYS:
                raise UnknownKeyError(key, DESIGN_KEYS, source)
        values = dict(OPTIONAL_KEYS)
        for key in DESIGN_KEYS:
            if key in data:
                values[key] = data[key]
            elif key not in OPTIONAL_KEYS:
                raise MissingKeyError(key, source)
        return cls(**values)

    def save(self, path: str | Path) -> None:
        """Write this design as a TOML design file."""
        Path(path).write_text(tomli_w.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> "HandDesign":
        """Read a TOML design file (mm, deg); bounded as :func:`read_toml`."""
        path = Path(path)
        data = read_toml(path, "design file")
        return cls.from_dict(data, source=f"design file {path}")


#: The largest design or bounds file read (bytes): checked before reading.
MAX_FILE_BYTES = 1 << 20
#: The deepest nesting of tables and arrays a design or bounds file may have
#: (``link_lengths = [[min, max], ...]`` in a bounds file is 2).
MAX_NESTING = 4
#: The longest design name (characters).
MAX_NAME_CHARS = 200


def _depth(value: Any, limit: int, level: int = 0) -> int:
    """The nesting depth of a parsed TOML value, counting no further than ``limit + 1``."""
    if level > limit or not isinstance(value, (dict, list)):
        return level
    items = value.values() if isinstance(value, dict) else value
    return max((_depth(v, limit, level + 1) for v in items), default=level + 1)


def read_toml(path: str | Path, field: str) -> dict:
    """A TOML file's mapping, read only if it is at most :data:`MAX_FILE_BYTES` (mm, deg).

    The size is checked before the file is read (an 8 GB file is never loaded),
    and at most ``MAX_FILE_BYTES + 1`` bytes are read (a file that grows while
    read); the text must be UTF-8 and TOML, nested at most :data:`MAX_NESTING`
    levels (a deeply nested file is refused, never a ``RecursionError``).

    Raises:
        InvalidParameterError: naming ``field`` and the file, for each of these.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raise InvalidParameterError(field, str(path), f"is {size} bytes; a design or bounds "
                                            f"file is at most {MAX_FILE_BYTES} bytes (1 MiB)")
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InvalidParameterError(field, str(path),
                                    f"cannot be read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise InvalidParameterError(field, str(path), f"is over {MAX_FILE_BYTES} bytes (1 MiB)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidParameterError(field, str(path), "is not UTF-8 text (byte "
                                    f"0x{raw[exc.start]:02x} at offset {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidParameterError(field, str(path), f"is not valid TOML: {exc}") from None
    except RecursionError:
        data = None
    if data is None or _depth(data, MAX_NESTING) > MAX_NESTING:
        raise InvalidParameterError(field, str(path), f"is nested deeper than {MAX_NESTING} levels "
                                    "(tables and arrays)")
    return data


def bundled_designs() -> dict[str, Path]:
    """The bundled design files, by name."""
    folder = resources.files("cagegrasp.design") / "designs"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def load_design(name_or_path: str | Path) -> HandDesign:
    """A bundled design by name, or a design file by path.

    Raises:
        InvalidParameterError: ``name_or_path`` is not a ``str`` or ``os.PathLike``,
            or the file cannot be read, is not UTF-8 or not TOML.
        UnknownDesignError: neither a bundled name nor an existing file.
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise InvalidParameterError("design", name_or_path, "must be a bundled design's name or "
                                    f"the path of a design file, not {type(name_or_path).__name__}")
    bundled = bundled_designs()
    if str(name_or_path) in bundled:
        return HandDesign.load(bundled[str(name_or_path)])
    path = Path(name_or_path)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte: not a file
        is_file = False
    if is_file:
        return HandDesign.load(path)
    raise UnknownDesignError(str(name_or_path), bundled)
