"""``optimize``: the global design optimum over the box (docs/geometry.md section 5).

1. The coarse grid (:mod:`~cagegrasp.optimize.global_search`, cached per design)
   gives the best cell of every structure (mode) and the best cells overall.
2. IPOPT solves the smooth NLP (:mod:`~cagegrasp.optimize.nlp`, built once per
   hand structure, the design a parameter vector; a solve keeps the rows of its
   mode, :func:`~cagegrasp.optimize.nlp.row_solver`) from each, in that cell's
   mode. A converged solution is re-evaluated by the piece formulas; if its
   structure changed (the NLP's ``m`` and the evaluated margin disagree) it is
   solved again in the mode found there.
3. Among the best solutions (within :data:`TIE` of the best ``m``) the
   lexicographic tie-break (:func:`~cagegrasp.optimize.local.lexicographic`)
   refines each, and the lexicographically best sorted margins win.
   *Capped shortcut* (:func:`_capped_search`): when a grid cell already attains
   the side cap (:func:`side_cap`, an upper bound of the design margin at every
   pose), the optimum value is known and step 2 is skipped: the tie-break
   starts at its second stage from the best cells of every base-face mode.
4. The winner is re-evaluated by the reference path
   (:func:`cagegrasp.kinematics.quantities.batch_quantities`, two candidates a
   call); the reported margins are the reference's, and they must agree with
   the NLP's ``m`` to :data:`AGREE` mm, else the next candidate is taken. No
   converged, agreeing solve: :class:`~cagegrasp.exceptions.NotConvergedError`.

Steps 1-3 are :func:`search`, shared with ``select_pose``'s exact path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION, base_side_gap, margins, slots
from cagegrasp.design.hand import HandDesign
from cagegrasp.design.validate import entry
from cagegrasp.exceptions import InvalidParameterError, NotConvergedError
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize.certify import certified_optimum
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.global_search import best_cells, grid_table, mode_of
from cagegrasp.optimize.local import LEX_SLACK, LocalSolution, lexicographic, solve_mode, start_point
from cagegrasp.optimize.nlp import NLP, build_nlp, params
from cagegrasp.optimize.problem import Request, make_request
from cagegrasp.optimize.result import Result, summarise
from cagegrasp.tolerances import AGREE, EXACT_TOLERANCE, LEX_KEY_MM, TIE

if TYPE_CHECKING:
    from cagegrasp.optimize.evaluate import FastQuantities
    from cagegrasp.optimize.objects import ObjectResult, ObjectSpec

SQRT3 = math.sqrt(3.0)
MAX_SOLVES = 14


def all_margins_of(q: FastQuantities, req: Request, j: int = 0) -> dict:
    """Every margin (mm) of pose ``j`` of a quantities object (docs/geometry.md section 4).

    ``soft_sound`` includes the request's cuts: ``R_min - max(S_axis, cut distances)``.
    """
    pick = lambda v: float(np.ravel(v)[j])  # noqa: E731
    s_axis = max(pick(q.S_axis), pick(q.cut_clear)) if req.cuts else pick(q.S_axis)
    return margins(req.r_min, req.r_max, pick(q.d_tip), pick(q.L), pick(q.D), pick(q.a),
                   pick(q.R_fit), s_axis)


def margins_of(q: FastQuantities, req: Request, j: int = 0) -> dict:
    """The four margin slots (mm) of pose ``j``: tip, side, the condition's soft, fit."""
    return slots(all_margins_of(q, req, j), req.condition)


def side_cap(req: Request) -> float:
    """``R_min - L_base / 2`` (mm): an upper bound on the design margin at every pose.

    The base face ``B`` is a candidate of ``L`` in every region
    (:data:`~cagegrasp.optimize.pieces.REGIONS`), so ``L >= L_base =
    sqrt(3) r(B) - w/2`` and ``side <= R_min - L_base / 2``. In the NLP a mode
    whose peak is not ``B`` has ``r(B) <= u - STRICT``, so its ``m`` is at most
    ``cap - sqrt(3) STRICT / 2``, more than :data:`TIE` below the cap: once a
    solution reaches the cap (a flat, side-capped optimum) such a start could
    never join the tie-break, and :func:`local_search` skips it.
    """
    return req.r_min - 0.5 * base_side_gap(req.design)


def _evaluate_many(req: Request, sols: list, memo: dict | None = None) -> list:
    """``(margin, margins, mode, z_fit)`` of solutions by ONE piece evaluation
    (:func:`~cagegrasp.optimize.evaluate.fast_quantities`); margin ``-inf`` where the
    pose collides or is outside the domain.

    ``memo``: the request's evaluations so far, by pose and foam (``x[:3]``): a
    solution evaluated before is not evaluated again (the evaluation of a pose does
    not depend on the others evaluated with it: every step is elementwise over poses).
    """
    memo = {} if memo is None else memo
    keys = [s.x[:3].tobytes() for s in sols]
    new = [s for k, s in dict(zip(keys, sols)).items() if k not in memo]
    if new:
        fq = fast_quantities(req.design, np.array([s.q1 for s in new]), np.array([s.q2 for s in new]),
                             np.array([s.foam for s in new]), req.max_strain,
                             chains=req.condition == "sound", cuts=req.cuts)
        for j, s in enumerate(new):
            ok = bool(fq.applicable[j] and fq.collision_free[j])
            m = margins_of(fq, req, j)
            memo[s.x[:3].tobytes()] = ((min(m.values()) if ok else -math.inf), m,
                                       mode_of(fq, j, req.condition), float(fq.z_fit[j]))
    return [memo[k] for k in keys]


def _cell_starts(req: Request, nlp: NLP, table, cells: list, m0) -> list:
    """``(mode, x0)`` starts at grid cells, ``m0[j]`` the start value of ``m`` (mm; an array
    over the cells or a mapping); the foam clipped to the request's bounds (then the
    fit height is recomputed)."""
    out = []
    foams = [min(max(table.foam[j], req.foam_bounds[0]), req.foam_bounds[1]) for j in cells]
    chains = [None] * len(cells)
    if req.condition == "sound" and cells:  # the chain of each start (its mode)
        fq = fast_quantities(req.design, table.q1[cells], table.q2[cells], np.array(foams),
                             req.max_strain, chains=True, fit=False)
        modes = [mode_of(fq, i, "sound") for i in range(len(cells))]
        chains = fq.chain
    else:
        modes = [table.modes[j] for j in cells]
    for j, foam, mode, chain in zip(cells, foams, modes, chains):
        z = float(table.fq.z_fit[j]) if foam == table.foam[j] else None
        out.append((mode, start_point(nlp, mode, table.q1[j], table.q2[j],
                                      foam, req.max_strain, float(m0[j]), z, chain)))
    return out


def _setup(req: Request, max_iter: int):
    """``(nlp, grid table, grid margins)`` of a request (all cached but the margins)."""
    nlp = build_nlp(req.design, max_iter)
    foams = (req.foam_bounds[0],) if req.foam_fixed else None
    table = grid_table(req.design, req.max_strain, foams)
    return nlp, table, table.margins(req.r_min, req.r_max, req.condition)


def _solve_new(nlp: NLP, req: Request, p, mode, x0, tried: set, log: list):
    """Solve a start unless an equal one (mode, pose to 1e-3) was tried; every solve goes
    to ``log``; returns the solution if it converged, else ``None``."""
    key = (mode, tuple(np.round(x0[:3], 3)))
    if key in tried:
        return None
    tried.add(key)
    sol = solve_mode(nlp, mode, x0, p, req.foam_bounds)
    log.append(sol)
    return sol if sol.converged else None


def local_search(req: Request, max_iter: int = 150, first: list | None = None,
                 memo: dict | None = None) -> tuple[NLP, list[LocalSolution], int, list[str]]:
    """Steps 1-2: the converged, agreeing local optima, best first, and the iterations.

    ``first``: extra ``(mode, x0)`` starts tried before the grid's (warm starts);
    ``memo``: filled with the solutions' evaluations (:func:`_evaluate_many`).

    The starts are solved in rounds: every queued start, then one piece
    evaluation of the round's converged solutions (agreement and mode), then a
    round of the re-solves in the modes found there. A start whose peak is not
    ``B`` is put aside once a solution reaches :func:`side_cap` (it could not
    join the tie-break); if no solution that agrees with its evaluation reaches
    the cap, the starts put aside are solved after all.
    """
    nlp, table, M = _setup(req, max_iter)
    p = params(req.r_min, req.r_max, req.max_strain, cuts=req.cuts)
    queue = list(first or []) + _cell_starts(req, nlp, table, best_cells(
        table, req.r_min, req.r_max, req.foam_bounds, condition=req.condition), M.min(axis=0))
    cap = side_cap(req)
    found, tried, log = [], set(), []
    capped = False   # an agreeing solution reached the cap
    while queue and len(tried) < MAX_SOLVES:
        batch, aside = [], []
        while queue and len(tried) < MAX_SOLVES:
            mode, x0 = queue.pop(0)
            if mode.peak != "B" and (capped or any(s.m >= cap - TIE for s in batch)):
                aside.append((mode, x0))  # below the cap by STRICT (side_cap)
                continue
            sol = _solve_new(nlp, req, p, mode, x0, tried, log)
            if sol is not None:
                batch.append(sol)
        for sol, (value, _, actual, z) in zip(batch, _evaluate_many(req, batch, memo)):
            if abs(value - sol.m) <= AGREE:
                found.append((sol.m, sol))
                capped = capped or sol.m >= cap - TIE
            elif actual != sol.mode and math.isfinite(value):
                queue.append((actual, start_point(nlp, actual, sol.q1, sol.q2, sol.foam,
                                                  req.max_strain, value, z)))
        if not capped:
            queue = aside + queue
    found.sort(key=lambda t: -t[0])
    unique, seen = [], set()
    for _, s in found:  # starts that reached the same optimum count once
        key = tuple(np.round(s.x[:3], 4))
        if key not in seen:
            seen.add(key)
            unique.append(s)
    return nlp, unique, sum(s.iterations for s in log), [s.status for s in log]


def lex_key(m: dict) -> tuple:
    return tuple(round(v / LEX_KEY_MM) for v in sorted(m.values()))


@dataclass(frozen=True)
class Search:
    """Steps 1-3 of a request: the candidates, best first, and the solver's record.

    ``ranked``: ``(solution, fast margins)`` after the tie-break, best
    lexicographic key first, then the remaining converged local optima (lower
    ``m``); ``top``: the stage-1 optimum (a warm start for a neighbouring request).
    """

    nlp: NLP
    ranked: list
    top: LocalSolution
    iterations: int
    statuses: list


def _refine(req: Request, nlp: NLP, chains: list, best_m: float, its: int, memo: dict | None = None):
    """Tie-break chains ``[(solution, fixed)]``: ``[(chosen, fast margins)]`` sorted by the
    lexicographic key, and the iterations.

    A refined point whose evaluated margin falls below ``best_m - AGREE`` (its
    structure changed in a later stage) is replaced by the chain's start.
    """
    seen: set = set()
    lexes, starts = [], []
    for sol, fixed in chains:
        lex, n = lexicographic(nlp, sol, req.r_min, req.r_max, req.max_strain, req.foam_bounds,
                               fixed=fixed, m_star=best_m, seen=seen, cuts=req.cuts)
        its += n
        if lex is not None:
            lexes.append(lex)
            starts.append(sol)
    evals = _evaluate_many(req, lexes + starts, memo)
    out = []
    for j, (lex, sol) in enumerate(zip(lexes, starts)):
        value, m = evals[j][:2]
        out.append((lex, m) if value >= best_m - AGREE else (sol, evals[len(lexes) + j][1]))
    out.sort(key=lambda t: lex_key(t[1]), reverse=True)
    return out, its


def _capped_search(req: Request, max_iter: int, first: list, tie_break: bool = True) -> Search | None:
    """The search when a grid cell attains :func:`side_cap`; ``None`` otherwise.

    ``side <= cap`` at every pose (:func:`side_cap`) and the grid's values are
    lower bounds of the margins (exact but ``R_fit``, an evaluated height), so a
    valid cell with design margin ``>= cap - TIE`` proves ``m* = cap`` (within
    :data:`TIE`): stage 1 (``max m``) could only return some point of the flat
    optimum, and the tie-break's first stage is solved directly instead: ``side``
    fixed at its floor ``cap - LEX_SLACK`` (``L = L_base``, the base face ``B``
    the peak), ``max m`` over ``tip, soft, fit`` from the best cells of the
    base-face modes at the cap, ranked by ``min(tip, soft, fit)`` (the best cell
    of each mode; ``first`` adds starts of base-face modes). This explores more
    than the tie-break of the full search (which refines the two best stage-1
    points): every mode at the cap gets a chain.
    The later stages follow (:func:`~cagegrasp.optimize.local.lexicographic`).
    A stage-2 solution counts only if its piece evaluation agrees (``side`` at
    the cap, its ``m`` the smallest of the other three to :data:`AGREE`); if none
    does, ``None``: the full search answers. Without ``tie_break`` the answer is
    the cell itself (optimal: its margin is the cap), the one with the largest
    ``min(tip, soft, fit)``; no solve.
    """
    if req.cuts:  # the grid knows no cuts: its values are no longer lower bounds
        return None
    nlp, table, M = _setup(req, max_iter)
    valid = table.valid(req.foam_bounds)
    cap = side_cap(req)
    mg = np.where(valid, M.min(axis=0), -np.inf)
    if not float(mg.max(initial=-np.inf)) >= cap - TIE:
        return None
    rest = M[[0, 2, 3]].min(axis=0)   # tip, soft, fit
    at_cap = (mg >= cap - TIE) & (table.fq.peak == "B")
    score = np.where(at_cap, rest, -np.inf)
    if not tie_break:
        j = int(np.argmax(score))
        (mode, x0), = _cell_starts(req, nlp, table, [j], {j: cap})
        sol = LocalSolution(x0, np.zeros_like(x0), np.zeros(nlp.n_g), cap, True,
                            "grid cell at the side cap", 0, mode)
        (_, m, _, _), = _evaluate_many(req, [sol])
        return Search(nlp, [(sol, m)], sol, 0, [sol.status])
    floor = cap - LEX_SLACK
    p2 = params(req.r_min, req.r_max, req.max_strain, (1, 0, 1, 1), (0.0, floor, 0.0, 0.0))
    queue = [(md, np.array(x0, float)) for md, x0 in first if md.peak == "B"]
    queue += _cell_starts(req, nlp, table, best_cells(table, req.r_min, req.r_max, req.foam_bounds,
                                                      n_extra=0, score=score, condition=req.condition),
                          score)
    tried, log, memo = set(), [], {}
    sols = [s for s in (_solve_new(nlp, req, p2, md, x0, tried, log) for md, x0 in queue) if s]
    its, statuses = sum(s.iterations for s in log), [s.status for s in log]
    chains = []
    for sol, (_value, m, actual, _) in zip(sols, _evaluate_many(req, sols, memo)):
        others = min(m["tip"], m["soft"], m["fit"])
        if actual == sol.mode and m["side"] >= cap - AGREE and abs(others - sol.m) <= AGREE:
            chains.append(sol)
    if not chains:
        return None
    chains.sort(key=lambda s: -s.m)
    ranked, its = _refine(req, nlp, [(s, {"side": floor}) for s in chains], cap, its, memo)
    best = chains[0]
    x_top = best.x.copy()
    x_top[3] = cap
    top = LocalSolution(x_top, best.lam_x, best.lam_g, cap, True, best.status, best.iterations,
                        best.mode)
    return Search(nlp, ranked, top, its, statuses)


def search(req: Request, max_iter: int = 150, first: list | None = None,
           tie_break: bool = True) -> Search:
    """Steps 1-3 (module docstring) for a validated request; shared by ``optimize`` and
    ``select_pose``'s exact path, so both give the same answer. Without ``tie_break``
    step 3 is skipped: the answer has the same design margin, at some optimal point.

    Raises:
        NotConvergedError: no start converged.
    """
    first = list(first or [])
    found = _capped_search(req, max_iter, first, tie_break)
    if found is not None:
        return found
    memo: dict = {}
    nlp, sols, its, statuses = local_search(req, max_iter, first, memo)
    if not sols:
        if not statuses:  # no start at all: no grid cell is collision-free and in the domain
            raise InvalidParameterError(
                "design", req.design.name, "has no collision-free pose inside the joint limits, "
                "the 80 deg domain and the foam bounds (every start collides): widen the joint "
                "limits or change the dimensions")
        raise NotConvergedError(statuses[-1], its)
    best_m = sols[0].m
    if tie_break:  # the two best tied solutions are refined; the others follow as they are
        top = [s for s in sols if s.m >= best_m - TIE][:2]
        ranked, its = _refine(req, nlp, [(s, None) for s in top], best_m, its, memo)
        rest = [s for s in sols if s.m < best_m - TIE]
    else:
        ranked, rest = [], sols
    ranked += [(s, m) for s, (_, m, _, _) in zip(rest, _evaluate_many(req, rest, memo))]
    return Search(nlp, ranked, sols[0], its, statuses)


def optimize_request(req: Request, max_iter: int = 150, tie_break: bool = True) -> Result:
    """The global optimum of a validated request (module docstring)."""
    t0 = time.perf_counter()
    found = search(req, max_iter, tie_break=tie_break)
    its = found.iterations
    cands = [s for s, _ in found.ranked]
    for lo in range(0, len(cands), 2):  # the reference path, two candidates at a time
        chunk = cands[lo:lo + 2]
        ref = batch_quantities(req.design, np.array([s.q1 for s in chunk]),
                               np.array([s.q2 for s in chunk]), np.array([s.foam for s in chunk]),
                               req.max_strain, req.cuts)
        for j, sol in enumerate(chunk):
            if not (ref.applicable.ravel()[j] and ref.collision_free.ravel()[j]):
                continue
            m = all_margins_of(ref, req, j)
            if min(slots(m, req.condition).values()) >= sol.m - AGREE:
                return _result(req, sol, m, its, time.perf_counter() - t0)
    raise NotConvergedError("no solution agreed with the reference quantities", its)


def _result(req: Request, sol: LocalSolution, m: dict, its: int, dt: float) -> Result:
    from cagegrasp.optimize.advice import advice

    margin, limiting, active = summarise(m, CONDITIONS[req.condition])
    feasible = margin > 0.0
    text = None if feasible else advice(req, m, limiting)
    return Result(sol.q1, sol.q2, None, sol.foam, m, margin, active, feasible, limiting,
                  "optimal", its, dt, req.r_min, req.r_max, text, condition=req.condition,
                  cuts=tuple(c.to_json() for c in req.cuts))


MAX_ITER = 10_000  #: the largest IPOPT iteration limit ``optimize`` accepts


def optimize(design: HandDesign, radius: float | None = None, r_min: float | None = None,
             r_max: float | None = None, foam: float | None = None,
             foam_bounds: tuple[float, float] | None = None, max_strain: float | None = None, *, max_iter: int = 150,
             tie_break: bool = True, condition: str = DEFAULT_CONDITION,
             certify: bool | None = None, tolerance: float = EXACT_TOLERANCE,
             max_memory: float | None = None, max_seconds: float | None = None,
             object: ObjectSpec | None = None) -> Result | ObjectResult:
    """The pose and foam that maximise the design margin over the joint limits and foam bounds.

    Args:
        design: the hand.
        radius: a single object radius (mm), or ``r_min`` and ``r_max``.
        foam: fix the foam thickness (mm); or ``foam_bounds`` (mm) to narrow it.
        max_strain: override the design's compressible fraction.
        max_iter: IPOPT's iteration limit per solve (a whole number, 1 to :data:`MAX_ITER`).
        tie_break: refine among the optimal points lexicographically (docs/library.md,
            docs/geometry.md section 5). ``False``: the same design margin at some
            optimal point, faster (no tie-break solves; none at all when a grid
            cell attains the side cap), for callers that need only the margin.
        condition: ``"sound"`` (default: tip, side, ``soft_sound``, fit) or
            ``"paper"`` (tip, side, (24) at ``h_star``, fit: today's condition (25)).
        certify: run the exact check at the answer (:mod:`cagegrasp.optimize.certify`:
            tighten once where undecided, cut and solve again where it refutes);
            default True for ``"sound"``, False for ``"paper"``.
        tolerance: the exact check's tolerance (mm).
        max_memory, max_seconds: the exact check's budget (bytes, s; None: its defaults,
            2 GiB and 60 s, docs/limits.md).
        object: an object of any shape, or a list of them (a spec, a bundled name, a mesh or
            object file, an :class:`~cagegrasp.design.objects.ObjectModel`), in place of the
            radii: the answer is an :class:`~cagegrasp.optimize.objects.ObjectResult`
            (docs/objects.md section 4).

    Returns:
        A :class:`~cagegrasp.optimize.result.Result` whose margins are the
        reference path's at the returned pose; with certification ``feasible``
        means the exact check says ``holds``.

    Raises:
        InvalidParameterError: malformed input.
        NotConvergedError: no solve converged to an optimum the reference confirms.
    """
    if object is not None:
        from cagegrasp.optimize.objects import optimize_objects
        if radius is not None or r_min is not None or r_max is not None:
            raise InvalidParameterError("object", "with a radius", "give an object or radii, not both")
        return optimize_objects(design, object, foam, foam_bounds, max_strain, max_iter=max_iter,
                                tie_break=tie_break, condition=condition, certify=certify,
                                tolerance=tolerance, max_memory=max_memory,
                                max_seconds=max_seconds, solve=optimize)
    design, radius, r_min, r_max, foam, foam_bounds, max_strain = entry(
        design, radius=radius, r_min=r_min, r_max=r_max, foam=foam, foam_bounds=foam_bounds,
        max_strain=max_strain)
    req = make_request(design, radius, r_min, r_max, foam, foam_bounds, max_strain, condition)
    from cagegrasp.design.validate import integer

    max_iter = integer("max_iter", max_iter, 1, MAX_ITER)
    if not isinstance(tie_break, bool):
        raise InvalidParameterError("tie_break", tie_break, "must be True or False")
    if certify is None:
        certify = req.condition == "sound"
    if not isinstance(certify, bool):
        raise InvalidParameterError("certify", certify, "must be True or False")
    if not certify:
        return optimize_request(req, max_iter, tie_break)
    return certified_optimum(req, tolerance, lambda r: optimize_request(r, max_iter, tie_break),
                             {"max_memory": max_memory, "max_seconds": max_seconds})
