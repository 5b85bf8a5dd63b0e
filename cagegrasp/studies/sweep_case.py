"""One case of a design sweep and the way its cells are written in the CSV.

Shared by :mod:`cagegrasp.studies.sweep` (the grid of cases and the output file) and
:mod:`cagegrasp.studies.sweep_solver` (solving one case), and light (numpy only): the
process that only plans and writes a distributed sweep imports no solver. Lengths in mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

KEY_COLUMNS = ("r_min", "r_max", "foam_min", "foam_max", "max_strain")
#: The columns a sweep over objects (``sweep --object``) adds after the others: the
#: object, its inscribed sphere (radius and bound, mm) and its placement at the row's
#: pose (the clearance in mm, or what blocks it; docs/objects.md).
OBJECT_COLUMNS = ("object", "inscribed_radius", "inscribed_bound", "placement_clearance",
                  "placement_limiting")
N_FOAM = 9  #: foam values of the solver's grid over the sweep's whole foam range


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


def case_class(case: Case) -> tuple[float, float, float, float]:
    """``(max_strain, foam_min, foam_max, c)``, ``c = R_min + R_max``: cases of one class
    share their optimal pose (see :meth:`cagegrasp.studies.sweep_solver.CaseSolver.solve`)."""
    return (case.max_strain, case.foam_min, case.foam_max, round(case.r_min + case.r_max, 9))


def grid_foams(cases: Sequence[Case]) -> np.ndarray:
    """Foam values for the grid (mm): N_FOAM over the cases' whole range and every bound itself."""
    ends = [v for c in cases for v in (c.foam_min, c.foam_max)]
    return np.unique(np.concatenate([np.linspace(min(ends), max(ends), N_FOAM), ends]))
