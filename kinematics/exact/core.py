"""The exact check on grids, dimension-free: escape, fit and soft ends with bounds (mm).

This is docs/geometry.md section 6 (the paper's formulation (10)) for one cage,
in 2-D or 3-D. The object is a ball of radius ``R``; with ``f`` the distance to
the escape bodies, the ball at ``c`` is free iff ``f(c) >= R`` and
``esc(c)`` is its bottleneck value. The cage is given by an *anchor* ``c*``,
a point where the object is placed (condition (6)); with ``E = esc(c*)``:

* the cage pocket ``Q`` is the component of ``{f > E}`` that holds ``c*`` (on it
  ``esc = E``); it counts only if ``f(c*) > U``, the upper bound of ``E``, i.e. if
  it is deeper at the anchor than the bound of ``E``; and ``Q`` is evaluated as
  the anchor's component of ``{f >= U}`` (sub-pockets joined to it only through
  levels within the bound of ``E`` are not included);
* rigid-part caging (5)-(6) holds for ``R`` in ``(E, F]``, ``F = sup_Q f_fit``: the
  largest ball in the pocket clear of the fit bodies (the effective rigid bodies);
* the soft-part deformation condition holds for ``R > S``, ``S = sup_Q f_soft``
  (rigid plus soft bodies): for ``c`` in ``Q``, ``esc'(c) <= esc(c) = E``, so where
  ``f_soft(c) > E`` the point is in a soft pocket and radii in ``(E, f_soft(c)]``
  violate (7); where ``f_soft <= E`` the radius is already not caged. So
  ``max(E, S)`` is exactly the lower end of (10) for an object in ``Q``; it is the
  paper's (14) with ``C_closed = Q``. Soft pockets outside ``Q`` cannot hold the
  object, which is placed in ``Q`` (6), and are not searched for.
* the grasp range is ``(max(E, S), F]``.

Numerics: a coarse grid of spacing ``H`` (a fixed number of nodes over the
domain), the escape field at the anchor (:func:`escape_value`), fine boxes
of spacing ``h`` at the necks (:func:`neck_boxes`) and the two-sided bottleneck
bounds ``L <= E <= U`` of the composite graph (:mod:`cagegrasp.kinematics.exact.composite`),
then :func:`pocket_sup` for ``F`` and ``S``. With ``h`` chosen so that
``h (1 + sqrt(d)) / 4`` (half the width of ``[L, U]``) and ``h sqrt(d) / 4``
(half the width of a supremum's bracket) meet the tolerance, every figure is
reported as the midpoint of its bracket and its bound is half the bracket's
width. ``method="full"`` is the plain baseline: one uniform grid of spacing
``h`` over the whole domain, no refinement.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.exact.budget import Budget, Tracker
from cagegrasp.kinematics.exact.composite import LAZY_SLACK, Composite
from cagegrasp.kinematics.exact.escape import escape_value, line_level, neck_boxes, pocket_sup
from cagegrasp.kinematics.exact.grid import Grid, bounding_box, subtract_box, unique
from cagegrasp.tolerances import (
    BISECT_EPS,
    BOUND_RTOL,
    FP_SLACK,
    INDEX_ROUND,
    OPEN_END,
    SAFETY,
)

COARSE_NODES = 90_000   #: coarse grid size (3-D); 2-D uses COARSE_NODES_2D
COARSE_NODES_2D = 120_000
MAX_FINE_NODES = 6_000_000   #: fine nodes of the neck boxes (their subdivision is lowered)
POCKET_NODES = 2_000_000     #: fine nodes of the pocket boxes of one supremum
MAX_COARSE_NODES = 1_500_000  #: no coarse halving beyond this
GUESS_SPREAD = 0.1     #: half-width (fine spacings) of the first levels tried by the bisections
LAZY_BELOW = 4          #: box tiles are evaluated at first down to this many spreads below a guess
COARSE_WEIGHT = 2       #: a coarse node costs as much memory as this many fine nodes (graphs)
MAX_TOLERANCE_FRACTION = 0.1  #: the tolerance is at most this fraction of the domain's size


@dataclass(frozen=True)
class CageProblem:
    """One cage to check (mm).

    Attributes:
        dim: 2 or 3.
        rigid, fit, soft: the fields of the escape bodies, the fit bodies and the
            rigid-plus-soft bodies (objects with ``evaluate(axes)`` and ``at_points``).
        seeds: ``seeds(grid, f) -> bool mask`` of the distant nodes, where the
            escape value equals the field (a rule on coordinates, valid on any grid).
        anchor: the anchor ``c*`` (a node of every grid).
        lower, upper: the box that holds the bodies' convex hull.
        margin_low, margin_high: extra coarse spacings added below / above, per axis
            (0 on a mirror plane of a symmetric domain).
        seeds_level: ``seeds`` reads the field only by comparing it with levels at
            most this (the hand's: ``f > 0``); None if it may read any value. Then the
            neck boxes' tiles above every level asked are not evaluated (the
            composite's ``ceilings``).
    """

    dim: int
    rigid: Any
    fit: Any
    soft: Any
    seeds: Callable
    anchor: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    margin_low: tuple
    margin_high: tuple
    dtype: Any = np.float32
    seeds_level: float | None = None


@dataclass
class CageFigures:
    """Brackets of the figures of one cage (mm) and how they were computed."""

    escape: tuple[float, float]
    anchor_value: float
    pocket: bool
    fit: tuple[float, float] | None = None
    soft: tuple[float, float] | None = None
    info: dict = field(default_factory=dict)


def spacings(dim: int, tolerance: float) -> tuple[float, float]:
    """``(h_E, h_S)``: spacings whose escape and supremum half-brackets meet ``tolerance``."""
    return (SAFETY * 4.0 * tolerance / (1.0 + math.sqrt(dim)),
            SAFETY * 4.0 * tolerance / math.sqrt(dim))


def solve(problem: CageProblem, tolerance: float, method: str = "refined",
          budget: Budget | None = None) -> CageFigures:
    """The brackets of ``E``, ``F`` and ``S`` (module docstring) within ``tolerance`` if possible.

    ``method="refined"`` (coarse-to-fine); if the half-bracket of a figure that
    decides the range (``E``, ``F``, and ``S`` where it may exceed ``E``) still
    exceeds the tolerance (a pocket shallow for the coarse spacing, a neck the
    boxes did not resolve), the coarse spacing is halved, at most twice and while
    the coarse grid stays below MAX_COARSE_NODES; the bound reported is then the
    one reached. ``method="full"``: one uniform grid at the fine spacing.

    ``budget`` (default :class:`~cagegrasp.kinematics.exact.budget.Budget`: 2 GiB,
    60 s) bounds the fine nodes before they are laid; a tolerance it cannot meet
    is refused with :class:`~cagegrasp.exceptions.ResourceLimitError` naming the
    smallest tolerance estimated to fit (:mod:`cagegrasp.kinematics.exact.budget`).

    Raises:
        InvalidParameterError: ``tolerance`` above MAX_TOLERANCE_FRACTION of the
            domain's size (the grids would have a node or two per axis).
        ResourceLimitError: the tolerance does not fit the budget.
        BudgetExceededError: the clock passed the time budget all the same.
    """
    t0 = time.perf_counter()
    size = float(np.max(np.asarray(problem.upper) - np.asarray(problem.lower)))
    if tolerance > MAX_TOLERANCE_FRACTION * size:
        raise InvalidParameterError("tolerance", tolerance, "must be at most "
                                    f"{MAX_TOLERANCE_FRACTION * size:.4g} mm, a tenth of the size of "
                                    f"the checked domain ({size:.4g} mm)")
    hE, hS = spacings(problem.dim, tolerance)
    tracker = Tracker(budget or Budget(), tolerance, problem.dim, hE / tolerance)
    if method == "full":
        out = _solve_at(problem, hE, hE, hS, "full", tolerance, tracker)
    elif method == "refined":
        nodes = COARSE_NODES if problem.dim == 3 else COARSE_NODES_2D
        volume = float(np.prod(np.asarray(problem.upper) - np.asarray(problem.lower)))
        H = max((volume / nodes) ** (1.0 / problem.dim), hE)
        for attempt in range(3):
            out = _solve_at(problem, H, hE, hS, "refined", tolerance, tracker)
            worst = _worst(out)
            if tracker.blocked and worst > tolerance * (1 + BOUND_RTOL):
                raise tracker.refuse()
            if (worst <= tolerance * (1 + BOUND_RTOL) or H <= hE * 1.0001 or attempt == 2
                    or out.info["coarse_nodes"] * 2 ** problem.dim > MAX_COARSE_NODES):
                break
            tracker.clock()
            H = max(0.5 * H, hE)
    else:
        raise ValueError(f"unknown method {method!r}: 'refined' or 'full'")
    out.info.update(tracker.info(), seconds=time.perf_counter() - t0)
    return out


def _worst(fig: CageFigures) -> float:
    """The widest half-bracket among the figures that decide the grasp range.

    ``S`` decides it only if it may exceed ``E`` (the range starts at ``max(E, S)``).
    """
    brackets = [fig.escape]
    if fig.pocket:
        brackets.append(fig.fit)
        if fig.soft[1] > fig.escape[0]:
            brackets.append(fig.soft)
    return max(0.5 * (b[1] - b[0]) for b in brackets)


def _solve_at(p: CageProblem, H: float, hE: float, hS: float, method: str,
              tol: float, tracker: Tracker) -> CageFigures:
    d, fp = p.dim, FP_SLACK[np.dtype(p.dtype).name]
    lower = np.asarray(p.lower, float) - H * np.asarray(p.margin_low, float)
    upper = np.asarray(p.upper, float) + H * np.asarray(p.margin_high, float)
    coarse = Grid.aligned(p.anchor, lower, upper, H)  # no allocation yet
    base = COARSE_WEIGHT * coarse.size
    if method == "full" and not tracker.fits(base, coarse.size):
        tracker.needed_live, tracker.needed_laid = base, coarse.size
        # nodes scale as tolerance^-d: the tolerance at which the grid fits
        over = max(base / tracker.budget.live_nodes, coarse.size / tracker.budget.laid_nodes)
        tracker.block(H * over ** (1.0 / d), 1)
        raise tracker.refuse()
    tracker.lay(base, coarse.size)
    a = tuple(int(i) for i in np.rint((np.asarray(p.anchor) - coarse.origin) / H))
    aH, bH = coarse.edge_loss, coarse.cover
    tiles = p.rigid.tiling(coarse.axes(), p.dtype) if method == "refined" and hasattr(p.rigid, "tiling") else None
    if tiles is None:
        f_c, lazy_c = p.rigid.evaluate(coarse.axes(), p.dtype), None
        seeds_c = p.seeds(coarse, f_c)
    else:  # the levels asked are at least the line level less aH + bH + H (_LazyCoarse)
        lazy_c = _LazyCoarse(tiles, coarse, p.seeds, a, aH + bH + H)
        f_c, seeds_c = lazy_c.f, lazy_c.seeds
    e_star = escape_value(f_c, seeds_c, a)  # the escape field at the anchor
    kmax = max(1, math.ceil(H / hE - INDEX_ROUND))
    comp, L, U = None, -math.inf, math.inf
    bands = [(aH + 0.1 * H, 1), (aH + bH + 0.25 * H, 2)]  # above e*, and the boxes' margin
    t_lo = e_star - aH - bH - 0.25 * H
    first = None  # the first band's neck boxes, if the preflight found them
    if kmax > 1 and method == "refined":  # the first band's boxes at kmax: refuse now if too many
        first = neck_boxes(f_c, seeds_c, a, t_lo, e_star + bands[0][0], margin=bands[0][1])
        spans = [hi - lo for lo, hi, _ in _disjoint([(lo, hi, 1) for lo, hi, _ in first])]
        tracker.preflight(lambda k: _box_nodes(spans, k), kmax, base, H, coarse.size)
    # bands above e*: tight first (small boxes); wide if the route's ends limited L
    for i, (up, margin) in enumerate(bands):
        held = base + (comp.n_fine if comp is not None else 0)
        c2, L2, U2 = _escape_bracket(p, coarse, f_c, seeds_c, a, e_star, hE, kmax, tol, fp,
                                     t_lo, e_star + up, margin, tracker, held,
                                     first if i == 0 else None, lazy_c)
        if U2 - L2 < U - L:
            comp, L, U = c2, L2, U2
        if kmax == 1 or 0.5 * (U - L) <= SAFETY * tol:
            break
    f_anchor = float(f_c[a])
    info = {"method": method, "H": H, "h_escape": H / max([1] + [b["k"] for b in comp.boxes]),
            "coarse_nodes": coarse.size, "neck_boxes": len(comp.boxes), "neck_nodes": comp.n_fine}
    fig = CageFigures((L, U), f_anchor, f_anchor > U, info=info)
    if not fig.pocket:
        return fig
    # the zone from the upper bisection's band graph where it covers U (the same component)
    zone_c, zone_f = comp.component(comp.bisected("upper") or comp.weights("upper"), U)
    # {w- > U} lies in {w+ >= U} (w- <= w+): the anchor's component of it lies in the zone
    certain, certain_f = comp.component(comp.weights("lower"), U, strict=True, within=(zone_c, zone_f))
    necks = list(zip(comp.fine, comp.f_f, zone_f, certain_f, comp.tilings))
    kS = max(1, math.ceil(2.0 * H / hS - INDEX_ROUND))  # half the needed spacing: boxes are small
    boxes_seen = {}  # the last pocket box's f, shared by the two suprema
    if zone_c.any():
        boxes_seen["zone_box"] = bounding_box(zone_c)
    for name, body in (("fit", p.fit), ("soft", p.soft)):
        tracker.clock()
        g_field = _Typed(body, p.dtype, p.rigid)
        g_c = _over_zone(g_field, f_c, coarse.axes(), zone_c, boxes_seen.get("zone_box"))
        alive = base + comp.n_fine
        room = max(0, min(tracker.budget.live_nodes - alive,
                          tracker.budget.laid_nodes - tracker.laid))
        r = pocket_sup(coarse, g_c, zone_c, certain, necks, g_field, _Typed(p.rigid, p.dtype),
                       kS, U, fp, max_nodes=min(POCKET_NODES, room), cache=boxes_seen)
        tracker.lay(alive + r["nodes"], r["nodes"])
        if r["k"] < kS and room < POCKET_NODES:  # the budget, not POCKET_NODES, lowered k
            tracker.need(2.0 * H / r["k"] * math.sqrt(d) / (4.0 * SAFETY))  # kS(t) <= k
        setattr(fig, name, (r["lo"], r["hi"]))
        info[f"{name}_boxes"], info[f"{name}_nodes"] = r["boxes"], r["nodes"]
        info[f"h_{name}"] = H / r["k"]
        info[f"{name}_witness"] = r["witness"]  # the centre in Q where g reaches the lower end
    return fig


def _escape_bracket(p, coarse, f_c, seeds_c, a, e_star, hE, kmax, tol, fp, t_lo, t_hi, margin,
                    tracker: Tracker, held: int, raw=None, lazy_c=None):
    """``(composite, L, U)`` with neck boxes for the band ``[t_lo, t_hi)`` (``L <= E <= U``).

    ``held``: nodes alive besides this composite's boxes (the budget's share);
    ``raw``: :func:`neck_boxes` of the band with ``margin``, if already found;
    ``lazy_c``: the coarse field's :class:`_LazyCoarse`, if it is one.
    """
    d, H = coarse.dim, coarse.h
    aH, bH = coarse.edge_loss, coarse.cover
    boxes = []
    if kmax > 1:
        if raw is None:
            raw = neck_boxes(f_c, seeds_c, a, t_lo, t_hi, margin=margin)
        room = min(MAX_FINE_NODES, tracker.budget.live_nodes - held,
                   tracker.budget.laid_nodes - tracker.laid)
        boxes = _fit_budget(_disjoint([(lo, hi, _subdivision(e_star - sigma, H, hE, d, kmax))
                                       for lo, hi, sigma in raw]), max(room, 0))
    tracker.clock()
    # where the brackets are expected (only which levels are labelled depends on it):
    # the saddle on a fine node, E near e*, L = E - h/2 and U = L + h (1 + sqrt(d)) / 2;
    # the boxes' tiles that cannot reach the levels tried first are evaluated only if
    # a lower level is asked (Composite.prepare: the answers are the same)
    h = H / max([1] + [k for _, _, k in boxes])
    s = GUESS_SPREAD * h
    tiling = (lambda ax: p.rigid.tiling(ax, p.dtype)) if hasattr(p.rigid, "tiling") else None
    # the highest levels expected: U (the upper bisection's guess, then the lower weights'
    # strict component there), a spread above it on the upper side; tiles whose weights
    # lie above them are held, not evaluated, unless a higher level is asked
    u_guess = e_star + 0.5 * h * math.sqrt(d) + 2.0 * fp + BISECT_EPS
    ceilings = {"lower": u_guess + LAZY_BELOW * s, "upper": u_guess + (1 + LAZY_BELOW) * s}
    if p.seeds_level is None or min(ceilings.values()) < p.seeds_level:
        ceilings = None
    comp = Composite(coarse, f_c, seeds_c, boxes, lambda ax: p.rigid.evaluate(ax, p.dtype),
                     p.seeds, a, fp, tiling=tiling,
                     floors={"lower": e_star - 0.5 * h - LAZY_BELOW * s, "upper": math.inf},
                     coarse_tiles=lazy_c, ceilings=ceilings)
    tracker.lay(held + comp.n_fine, comp.n_fine)
    if not boxes:  # one grid: BN(w-) = e* - H/2, BN(w+) = e* + b; U just above it
        return comp, e_star - aH - fp, e_star + bH + fp + OPEN_END
    L = comp.bottleneck("lower", e_star - aH - bH - H, e_star + aH + H, BISECT_EPS,
                        guess=(e_star - 0.5 * h, s))[0]
    guess_up = L + 0.5 * h * (1.0 + math.sqrt(d)) + 2.0 * fp + BISECT_EPS
    comp.prepare("upper", guess_up - LAZY_BELOW * s)
    w_up = comp.weights("upper")
    t_conn, U = comp.bottleneck("upper", L, L + 2.0 * (aH + bH) + H, BISECT_EPS, w_up,
                                guess=(guess_up, s))
    for _ in range(3):  # refine the boxes that carry the upper bound's connection
        if 0.5 * (U - L) <= SAFETY * tol or all(b["k"] >= kmax for b in comp.boxes):
            break
        tracker.clock()
        lim = [b for b in comp.limiting_boxes(w_up, t_conn) if comp.boxes[b]["k"] < kmax]
        lim = lim or [b for b, box in enumerate(comp.boxes) if box["k"] < kmax]
        refined = False
        for b in lim:
            box = comp.boxes[b]
            at = lambda k, span=box["hi"] - box["lo"]: _box_nodes([span], k)  # noqa: E731
            other = held + comp.n_fine  # the old box lives until the new one is laid
            k = tracker.subdivision(at, box["k"], kmax, other, H)
            if k > box["k"]:  # the budget may allow less than kmax (Tracker.subdivision)
                comp.refine_box(b, k)
                tracker.lay(held + comp.n_fine, at(k))
                refined = True
        if not refined:
            break
        w_up = comp.weights("upper")
        t_conn, U = comp.bottleneck("upper", L, U, BISECT_EPS, w_up)
    return comp, L, U


class _LazyCoarse:
    """The coarse field evaluated by tiles, first where the anchor's grid lines run (mm).

    :func:`escape_value` starts from the line level ``l`` (its :func:`line_level`:
    the anchor reaches a seed along a grid line at that level, so ``e* >= l``) and
    asks only levels at or above it; the later questions (the neck boxes from
    ``e* - a_H - b_H - H/4``; the composite's ``w- = f - a_H`` from at least
    ``e* - a_H - b_H - H``, its ``w+ = f + b_H`` near ``e*``) ask levels that only nodes
    with ``f >= l - margin`` reach, for ``margin = a_H + b_H + H``. So the nodes of
    the anchor's grid lines are evaluated first, one by one, and ``l`` found from
    them (it is that of the whole field: the nodes of its line and their seeds are
    all known, and elsewhere a node left out only lowers a line's level), then every
    tile whose bound reaches ``l - margin``. A tile left out holds ``-inf``: its
    nodes are in no set asked, as with their values. A lower question evaluates what
    it needs first (:meth:`Composite.prepare`), so every answer is the whole field's.
    """

    def __init__(self, tiles, grid: Grid, seeds_rule: Callable, anchor: tuple[int, ...], margin: float):
        self.tiles, self.grid, self.rule = tiles, grid, seeds_rule
        self.bound = tiles.upper + LAZY_SLACK * FP_SLACK["float32"]  # every float32 value of a tile is below
        lines = _on_lines(grid.shape, anchor)  # the field and its seeds there, -inf elsewhere
        f_lines = np.full(grid.shape, -np.inf, tiles.dtype)
        f_lines.ravel()[lines] = tiles.at_nodes(lines)
        line = line_level(f_lines, np.asarray(seeds_rule(grid, f_lines)), anchor)
        self.todo = self.bound < (-math.inf if line is None else float(line) - margin)
        self.f = tiles.values(skip=self.todo)
        self.seeds = np.array(seeds_rule(grid, self.f))

    def floor(self) -> float:
        """A bound of the field at every node not yet evaluated (``-inf`` if none)."""
        return float(self.bound[self.todo].max()) if self.todo.any() else -math.inf

    def prepare(self, level: float) -> bool:
        """Evaluate every tile whose bound reaches ``level``; whether any was."""
        need = self.todo & (self.bound >= level)
        if not need.any():
            return False
        self.tiles.fill(self.f, np.flatnonzero(need))
        self.todo &= ~need
        self.seeds[...] = self.rule(self.grid, self.f)
        return True


def _on_lines(shape: tuple[int, ...], index: tuple[int, ...]) -> np.ndarray:
    """The nodes (flat) of the grid lines through the node ``index``, one per axis."""
    out = []
    for ax in range(len(shape)):
        at = [np.full(shape[ax], i) for i in index]
        at[ax] = np.arange(shape[ax])
        out.append(np.ravel_multi_index(at, shape))
    return unique(np.concatenate(out))


def _over_zone(g_field, f_c: np.ndarray, axes, zone: np.ndarray, box=None) -> np.ndarray:
    """``g`` on the coarse nodes of the bounding box of ``zone`` (``box``, if known), ``f`` (``>= g``) elsewhere.

    :func:`pocket_sup` reads the coarse ``g`` only on the zone (the certain nodes
    lie in it: ``w- <= w+``). A field's value at a node does not depend on the
    other nodes evaluated with it, so on the box the values are those of the
    whole grid's evaluation.
    """
    if not zone.any():
        return f_c
    box = bounding_box(zone) if box is None else box
    g_c = f_c.copy()
    g_c[box] = g_field.evaluate_over(f_c[box], [a[s] for a, s in zip(axes, box)])
    return g_c


def _subdivision(drop: float, H: float, hE: float, d: int, kmax: int) -> int:
    """Subdivision of a neck box whose route's saddle lies ``drop`` below the best one.

    A route's upper-bound weight exceeds its saddle by at most ``a + b`` of its grid,
    so it cannot raise the upper bound of ``E`` above ``E + b_fine`` if
    ``h (1 + sqrt(d)) / 2 <= drop + b_fine`` (``drop`` estimated on the coarse grid;
    :func:`_solve_at` refines further where the estimate was too optimistic).
    """
    allow = max(drop, 0.0) + 0.5 * hE * math.sqrt(d)
    h = min(H, max(hE, 2.0 * allow / (1.0 + math.sqrt(d))))
    return min(kmax, max(1, math.ceil(H / h - INDEX_ROUND)))


def _disjoint(boxes):
    """Make box interiors disjoint: finer boxes first, coarser ones lose their overlaps."""
    out = []
    for lo, hi, k in sorted(boxes, key=lambda b: -b[2]):
        pieces = [(lo, hi)]
        for alo, ahi, _ in out:
            pieces = [q for piece in pieces for q in subtract_box(piece, (alo, ahi))]
        out += [(plo, phi, k) for plo, phi in pieces]
    return out


def _box_nodes(spans, k: int) -> int:
    """Nodes of boxes of ``spans`` coarse cells per axis at subdivision ``k``."""
    return sum(int(np.prod(np.asarray(span, np.int64) * k + 1)) for span in spans)


def _fit_budget(boxes, max_nodes: int = MAX_FINE_NODES):
    """Lower the subdivisions until the fine nodes fit ``max_nodes`` (at least one per box).

    The largest subdivision is lowered first: by one when it is close to fitting,
    else in proportion to the excess (so that a subdivision of thousands takes a
    few steps).
    """
    boxes = list(boxes)
    nodes = lambda bs: sum(int(np.prod((hi - lo).astype(np.int64) * k + 1)) for lo, hi, k in bs)  # noqa: E731
    while (total := nodes(boxes)) > max_nodes:
        kk = max(k for _, _, k in boxes)
        if kk <= 1:
            break
        step = max(1, int(kk * (1.0 - (max_nodes / total) ** (1.0 / len(boxes[0][0])))) // 2)
        boxes = [(lo, hi, max(1, k - step) if k == kk else k) for lo, hi, k in boxes]
    return boxes


class _Typed:
    """A field evaluated in a fixed dtype, reusing the values of a ``base`` field it contains.

    If the bodies are ``base`` itself, or ``base`` plus more (a union:
    ``field = min(field_base, field_rest)``), :meth:`evaluate_over` takes the base
    field's values on the same grid and evaluates only the rest.
    """

    def __init__(self, body, dtype, base=None):
        self.body, self.dtype = body, dtype
        self.same = base is not None and body is base
        self.rest = body.beyond(base) if base is not None and hasattr(body, "beyond") else None

    def evaluate(self, axes):
        return self.body.evaluate(axes, self.dtype)

    def evaluate_over(self, base_values, axes):
        """The field on ``axes`` given the base field's values there (the same nodes)."""
        if self.same:
            return base_values
        if self.rest is None:
            return self.evaluate(axes)
        return np.minimum(base_values, self.rest.evaluate(axes, self.dtype))

    def at_points(self, pts):
        return self.body.at_points(pts)

    def at_nodes(self, axes, mask):
        """The field (float64) at the masked nodes of a grid (``body.at_nodes``)."""
        return self.body.at_nodes(axes, mask)

    def max_at_nodes(self, axes, mask, floor=-math.inf):
        """The largest float64 value at the masked nodes if above ``floor`` (``body.max_at_nodes``)."""
        return self.body.max_at_nodes(axes, mask, floor)

    def tile_upper(self, tiles, which: np.ndarray | None = None) -> np.ndarray:
        """Per tile of ``tiles`` (the base field's :class:`~cagegrasp.kinematics.exact.distance.Tiling`
        of a grid): a bound of this field over the tile (``min_i sd_i(m) + rho``; the base
        field's members through its own bound, as the field is their minimum with the rest).
        ``which``: only those tiles (a mask or indices), in their order."""
        pick = slice(None) if which is None else which
        if self.same:
            return tiles.upper[pick]
        body = self.body if self.rest is None else self.rest
        own = body.distances_at_many(tiles.centres[pick]).min(axis=1) + tiles.radii[pick]
        return own if self.rest is None else np.minimum(tiles.upper[pick], own)
