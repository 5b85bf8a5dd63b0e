"""One case of a design sweep and the way its cells are written in the CSV.

Shared by :mod:`cagegrasp.studies.sweep` (the grid of cases and the output file) and
:mod:`cagegrasp.studies.sweep_solver` (solving one case). Lengths in mm.
"""

from __future__ import annotations

from dataclasses import dataclass

KEY_COLUMNS = ("r_min", "r_max", "foam_min", "foam_max", "max_strain")
#: The columns a sweep over objects (``sweep --object``) adds after the others: the
#: object, its inscribed sphere (radius and bound, mm) and its placement at the row's
#: pose (the clearance in mm, or what blocks it; docs/objects.md).
OBJECT_COLUMNS = ("object", "inscribed_radius", "inscribed_bound", "placement_clearance",
                  "placement_limiting")


@dataclass(frozen=True)
class Case:
    """One sweep case: the object range, the foam bounds (mm) and max_strain."""

    r_min: float
    r_max: float
    foam_min: float
    foam_max: float
    max_strain: float

    def key(self) -> tuple[str, ...]:
        """The case as it is written in the CSV (the resume key)."""
        return tuple(fmt(getattr(self, k)) for k in KEY_COLUMNS)


def fmt(x: float | bool | str | None) -> str:
    """A CSV cell: floats with 12 significant digits, booleans as true/false, None empty."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return format(x, ".12g")
    return str(x)
