"""Grasp pose selection for robot code: ``select_pose``, the foam fixed, in milliseconds.

The same problem as :func:`~cagegrasp.optimize.optimizer.optimize` with the foam
fixed (hand-geometry.md section 5). Per design (and ``max_strain``) a
:class:`Selector` is built once and kept: the NLP (radii, weights and floors
are CasADi parameters; the foam is a fixed variable bound, so nothing is
rebuilt), the grid table of the quantities at the design's foam, and the last
answer. A call starts IPOPT from the last answer first (a warm start in its
mode), then from the table's best cells, exactly the starts ``optimize`` uses
with the foam fixed, and applies the same lexicographic tie-break; so both
agree.

No file I/O, no printing, no building after the first call; a lock makes the
cached solver safe to call from several threads (calls are serialised). The
margins reported are the piece formulas' (:mod:`~cagegrasp.optimize.evaluate`,
equal to the reference path to ~1e-6 mm, see the tests), not a second
reference evaluation, whose fixed ~90 ms cost would dominate the call.
"""

from __future__ import annotations

import functools
import threading
import time

from cagegrasp.design.conditions import MARGIN_NAMES
from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import NotConvergedError
from cagegrasp.optimize.global_search import grid_table
from cagegrasp.optimize.local import LocalSolution, lexicographic
from cagegrasp.optimize.nlp import build_nlp
from cagegrasp.optimize.optimizer import AGREE, TIE, _evaluate, _lex_key, local_search
from cagegrasp.optimize.problem import Request, make_request
from cagegrasp.optimize.result import Result, summarise


class Selector:
    """The cached solver state of one design (see the module docstring)."""

    def __init__(self, design: HandDesign, max_strain: float):
        self.design, self.max_strain = design, max_strain
        self.nlp = build_nlp(design)
        self.table = grid_table(design, max_strain, (design.foam,))
        self.last: tuple[float, LocalSolution] | None = None   # (foam, stage-1 solution)
        self.lock = threading.Lock()

    def select(self, req: Request) -> Result:
        t0 = time.perf_counter()
        with self.lock:
            first = []
            if self.last is not None and self.last[0] == req.foam_bounds[0]:
                first = [(self.last[1].mode, self.last[1].x)]
            _, sols, its, statuses = local_search(req, first=first)
            if not sols:
                raise NotConvergedError(statuses[-1] if statuses else "no start", its)
            self.last = (req.foam_bounds[0], sols[0])
            best = []
            for s in [s for s in sols if s.m >= sols[0].m - TIE][:2]:
                lex, n = lexicographic(self.nlp, s, req.r_min, req.r_max, req.max_strain,
                                       req.foam_bounds)
                its += n
                value, m, _ = _evaluate(req, lex)
                if value < s.m - AGREE:
                    lex, (value, m, _) = s, _evaluate(req, s)
                best.append((lex, m))
            best.sort(key=lambda t: _lex_key(t[1]), reverse=True)
            chosen, m = best[0]
        margin, limiting, active = summarise(m, MARGIN_NAMES)
        feasible = margin > 0.0
        text = None
        if not feasible:
            from cagegrasp.optimize.advice import advice
            text = advice(req, m, limiting)
        return Result(chosen.q1, chosen.q2, None, chosen.foam, m, margin, active, feasible,
                      limiting, "optimal", its, time.perf_counter() - t0, req.r_min, req.r_max, text)


@functools.lru_cache(maxsize=16)
def selector(design: HandDesign, max_strain: float) -> Selector:
    """The cached :class:`Selector` of a design."""
    return Selector(design, max_strain)


def select_pose(design: HandDesign, radius=None, r_min=None, r_max=None, foam=None,
                max_strain=None) -> Result:
    """The grasp pose for an object radius (or range), the foam fixed (default: the design's).

    Args:
        design: the hand.
        radius: the object radius (mm), or ``r_min`` and ``r_max``.
        foam: the foam thickness (mm); default ``design.foam``.
        max_strain: override the design's compressible fraction.

    Returns:
        A :class:`~cagegrasp.optimize.result.Result` (the same type as ``optimize``).
    """
    req = make_request(design, radius, r_min, r_max, design.foam if foam is None else foam,
                       None, max_strain)
    return selector(design, req.max_strain).select(req)

