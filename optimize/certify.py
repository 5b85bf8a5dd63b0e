"""Certified optima: the exact check at the optimiser's answer, and the cut loop (mm).

docs/geometry.md section 5 ("Certification"). The smooth sound soft row
(``soft_sound``, :mod:`cagegrasp.kinematics.soft_sound`) looks at centres on the
hand axis; the exact check (:func:`cagegrasp.kinematics.exact.exact_grasp_range`)
looks at every centre of the cage pocket and is the guarantee. The loop:

1. solve the request (the sound condition with the cuts so far);
2. run the exact check at the answer (``tolerance``) and take its verdict for
   ``[R_min, R_max]``;
3. ``holds``: done, the answer is certified;
4. otherwise, if the soft end may be what fails (``R_min <= soft_sup +
   bound``) and the check's witness (the centre of the cage pocket where the
   soft clearance reaches ``soft_sup``) is clear of the bodies by more than the
   smooth row allows (by :data:`CUT_MIN`), the witness becomes a cut
   (:class:`~cagegrasp.kinematics.soft_sound.Cut`, at most
   :data:`~cagegrasp.optimize.nlp.N_CUTS`) and the request is solved again;
5. otherwise, if the verdict is ``undecided``, the check is repeated once at the
   tighter tolerance ``max(CERTIFY_FLOOR, tolerance / 2.5)``;
6. what is left is reported as it is.

Whatever the loop carries (the tolerance, whether it was tightened, the coarser
check kept in case the finer one does not fit the budget) belongs to one answer:
it is reset when a cut gives a new answer, so the certificate reported always
describes the pose reported.

What the answer says (docs/cli.md's table): ``feasible`` is true only when every
margin of the condition is positive AND the verdict is ``holds``; ``status``
stays the solver's (``"optimal"``), and ``certified`` carries the verdict, the
exact ranges and the tolerance used. A positive sound margin whose verdict is
``undecided`` (an end of the exact range within its error bound of the object
range) is not feasible: its ``advice`` says so and by how much the range would
have to shrink. A ``fails`` that the cuts could not remove (it should not
happen: the loop cuts it) is not feasible either, and its advice names the
soft condition and the pocket.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from cagegrasp.exceptions import ResourceLimitError
from cagegrasp.kinematics.exact import exact_grasp_range
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.soft_sound import nearest_cut
from cagegrasp.optimize.nlp import N_CUTS
from cagegrasp.optimize.problem import Request
from cagegrasp.optimize.result import Result
from cagegrasp.tolerances import CERTIFY_FLOOR, CUT_MIN
from cagegrasp.units import DEG


def _witness_cut(req: Request, res: Result, witness):
    """The cut at the witness and its clearance at the answer's pose (mm)."""
    d = req.design
    parts = hand_model(d).parts(np.array([res.q1 * DEG]), np.array([res.q2 * DEG]))
    soft = parts.soft(d.half_thickness + res.foam)
    return nearest_cut(witness, parts.rigid, soft, parts.knuckles, 0.5 * d.link_width)


def certified_optimum(req: Request, tolerance: float, solve: Callable[[Request], Result],
                      budget: dict | None = None) -> Result:
    """The certified answer of a request (module docstring); ``solve`` is the optimiser.

    ``budget``: the exact check's ``max_memory`` (bytes) and ``max_seconds`` (None: its
    defaults). ``solve_time_s`` of the answer is the whole loop's wall time (solves and checks).
    """
    budget = dict(budget or {})
    t0 = time.perf_counter()
    res = solve(req)
    tol = tolerance
    tightened = False
    coarser = None  # (tolerance, result) before the tightening
    while True:
        try:
            ex = exact_grasp_range(req.design, res.q1, res.q2, res.foam, req.max_strain, tolerance=tol,
                                   **budget)
        except ResourceLimitError:
            if coarser is None:  # the requested tolerance itself does not fit: bad input
                raise
            tol, ex = coarser  # the finer check does not fit the budget: the verdict stands
            verdict = ex.verdict(req.r_min, req.r_max)
            break
        verdict = ex.verdict(req.r_min, req.r_max)
        if verdict == "holds":
            break
        witness = ex.info.get("soft_witness")
        soft_may_fail = (ex.pocket and ex.soft_sup is not None
                         and req.r_min <= ex.soft_sup + ex.soft_bound)
        if (req.condition == "sound" and soft_may_fail and witness is not None
                and len(req.cuts) < N_CUTS):
            cut, clearance = _witness_cut(req, res, witness)
            if clearance > req.r_min - res.margins["soft_sound"] + CUT_MIN:
                req = dataclasses.replace(req, cuts=req.cuts + (cut,))
                res = solve(req)
                # a new answer (a new pose): nothing the loop carries belongs to it any more
                tol, tightened, coarser = tolerance, False, None
                continue
        if verdict == "undecided" and not tightened and tol > CERTIFY_FLOOR:
            coarser = (tol, ex)
            tol, tightened = max(CERTIFY_FLOOR, tol / 2.5), True
            continue
        break
    cert = ex.to_json(req.r_min, req.r_max)
    cert["tolerance"] = tol
    feasible = res.feasible and verdict == "holds"
    advice = res.advice
    if res.feasible and not feasible:
        advice = _uncertified_advice(req, ex, verdict)
    return dataclasses.replace(res, feasible=feasible, certified=cert, advice=advice,
                               solve_time_s=time.perf_counter() - t0, exact=ex)


def _uncertified_advice(req: Request, ex, verdict: str) -> str:
    """Why a positive sound margin is not a certified grasp, in the user's terms (mm)."""
    lo, hi = ex.lo, ex.hi
    if verdict == "undecided":
        return (f"not certified: the exact grasp range ({lo:.2f}, {hi:.2f}] +- {ex.bound:.2f} mm "
                f"cannot decide the object range [{req.r_min:g}, {req.r_max:g}] mm at the "
                f"check's finest tolerance; R_min above {lo + ex.lo_bound:.2f} mm and R_max "
                f"below {hi - (ex.fit_bound if ex.pocket else ex.escape_bound):.2f} mm are "
                "certified at this pose.")
    where = ex.info.get("soft_witness")
    at = "" if where is None else " at (" + ", ".join(f"{v:.1f}" for v in where) + ") mm"
    return (f"limited by soft_sound: the exact check finds a soft pocket of {ex.soft_sup:.2f} "
            f"+- {ex.soft_bound:.2f} mm{at} that the ball of {req.r_min:g} mm can sit in "
            "without touching the soft parts: allow thicker foam (foam_bounds) or move the "
            "fingers in.")
