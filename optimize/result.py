"""The optimiser's answer: a frozen :class:`Result` and its JSON contract (docs/cli.md).

Lengths in mm, angles in degrees. ``margins`` has the keys ``tip, side, soft,
fit`` for the hand (docs/geometry.md section 4) and ``side, soft, fit`` for the
planar formation of Section III (conditions (16), (19), (17)).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

from cagegrasp.tolerances import ACTIVE_TOL


@dataclass(frozen=True)
class Result:
    """An optimum (or the best compromise of an infeasible request).

    Attributes:
        q1, q2: the joint angles (deg); ``None`` for the planar formation.
        distance: the equilateral inter-robot distance (mm); ``None`` for the hand.
        foam: the foam thickness (mm).
        margins: each condition's margin (mm), as verified by the reference path.
        margin: the design margin, the smallest of ``margins`` (mm).
        active: the margins within :data:`ACTIVE_TOL` of ``margin``.
        feasible: every margin positive.
        limiting: the name of the smallest margin.
        status: ``"optimal"``, ``"closed_form"`` (planar), ``"certified"`` (within
            ``gap`` of the optimum: ``select_pose``'s table) or the reason it is not.
        iterations: solver iterations spent, over every start and stage.
        solve_time_s: wall time of the call (s).
        r_min, r_max: the object radius range (mm).
        advice: for an infeasible request, what would make it feasible.
        gap: for an answer of ``select_pose``'s pose table (status ``"certified"``),
            the certified suboptimality (mm): the optimum design margin is at most
            ``margin + gap`` (:mod:`~cagegrasp.optimize.select`); ``None`` otherwise.
        certified: the exact check's JSON at the answer (``{"rigid_range", "soft_sup",
            "grasp_range", "bound", "verdict", "tolerance"}``), if it was run.
        condition: the soft condition maximised (``"sound"`` or ``"paper"``).
        cuts: the exact check's witnesses the answer had to respect (JSON of
            :class:`~cagegrasp.kinematics.soft_sound.Cut`; sound condition).
    """

    q1: float | None
    q2: float | None
    distance: float | None
    foam: float
    margins: Mapping[str, float]
    margin: float
    active: tuple[str, ...]
    feasible: bool
    limiting: str
    status: str
    iterations: int
    solve_time_s: float
    r_min: float
    r_max: float
    advice: str | None = None
    gap: float | None = None
    certified: dict | None = field(default=None, compare=False)
    condition: str | None = None
    cuts: tuple = ()
    #: the :class:`~cagegrasp.kinematics.exact.ExactResult` behind ``certified`` (not in the JSON)
    exact: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "margins", MappingProxyType(dict(self.margins)))

    def to_json(self) -> dict:
        """The JSON contract of ``optimize`` / ``optimize2d``."""
        out: dict = {}
        if self.distance is None:
            out.update(q1=self.q1, q2=self.q2)
        else:
            out["distance"] = self.distance
        out.update(foam=self.foam, margin=self.margin, margins=dict(self.margins),
                   active=list(self.active), feasible=self.feasible, limiting=self.limiting,
                   status=self.status, iterations=self.iterations,
                   solve_time_s=self.solve_time_s)
        if not self.feasible and self.advice is not None:
            out["advice"] = self.advice
        if self.gap is not None:
            out["gap"] = self.gap
        if self.condition is not None:
            out["condition"] = self.condition
        if self.cuts:
            out["cuts"] = [dict(c) for c in self.cuts]
        if self.certified is not None:
            out["certified"] = self.certified
        return out


def summarise(margins: Mapping[str, float], order: tuple[str, ...]) -> tuple[float, str, tuple[str, ...]]:
    """``(margin, limiting, active)`` of a margins mapping; ties go to the first in ``order``."""
    limiting = min(order, key=lambda k: (margins[k], order.index(k)))
    m = margins[limiting]
    active = tuple(k for k in order if margins[k] <= m + ACTIVE_TOL)
    return m, limiting, active
