"""Grasp pose selection for robot code: ``select_pose``, the foam fixed, in about a millisecond.

The same problem as :func:`~cagegrasp.optimize.optimizer.optimize` with the foam
fixed (docs/geometry.md section 5).

**One parameter.** With the foam fixed every margin is affine in the radii with
the same sign pattern (section 4): ``tip, side, soft = R_min - t(q), R_min -
s(q), R_min - o(q)`` and ``fit = F(q) - R_max``. With ``c = R_min + R_max``::

    margin(q) = R_min + min(g(q), F(q) - c),    g = -max(t, s, o)

so the ordering of poses by their margins (and by the lexicographic
tie-break) depends on ``c`` only: the optimum pose is ``q*(c)`` and the optimum
design margin is ``R_min + phi(c)`` with ``phi(c) = max_q min(g(q), F(q) - c)``.
Every ``min(g(q), F(q) - c)`` is nonincreasing in ``c`` with slope in
``[-1, 0]``, so ``phi`` is nonincreasing and 1-Lipschitz.

**The pose table** (:class:`PoseTable`, built once per design, foam and
``max_strain``): nodes ``c_k`` spanning the sums the hand can be feasible for,
``2 min_q (-g) - 1`` to ``2 max_q F + 1`` mm over the valid cells of the coarse
grid. At *exact* nodes, 1 mm apart, ``q*(c_k)`` and ``phi(c_k)`` come from the
exact path (:func:`~cagegrasp.optimize.optimizer.search`: the multistart from
the grid's best cells, the last node's optimum added as a start, then the
lexicographic tie-break). Between
them the table is refined where the certificate below would exceed half the
tolerance, by bisection down to :data:`H_MIN` mm; a refined node is the optimum
*continued* from its two neighbours (IPOPT warm-started with their multipliers,
:func:`~cagegrasp.optimize.nlp.build_warm_nlp`; the better of the two; the
multistart if neither converges), without the tie-break stages (refinement
happens where ``phi`` slopes, i.e. two or more margins trade off and the
optimum is a vertex, not flat). Build time: several seconds per design and foam
(``PoseTable.build_s``; the benchmark prints it): 10.5 s for maeda2012 (1,047
nodes) and 7.6 s for compact_gripper (551 nodes) in one run on a 2-core machine
with one other process busy; earlier runs gave 5-7 s and 3.5-4.2 s.

**Online** (no IPOPT): for ``c`` in ``[c_k, c_k+1]`` the candidates are the two
nodes' poses and their linear interpolation; the nodes' quantities were
evaluated once when the table was built (:attr:`PoseTable.rows`: a pose's
quantities do not depend on ``c``), the interpolation by ONE evaluation of the
compiled one-pose Function (:mod:`cagegrasp.optimize.pose_function`: the numpy
path of :func:`~cagegrasp.optimize.evaluate.fast_quantities` unrolled into one
CasADi graph, equal to it within 1e-9 mm; ``fast_quantities`` itself for the rare
pose whose on-axis envelope has more crossings than the Function locates); the
valid candidate with the best lexicographic key (optimize's) is returned with its
margins. An answer costs 0.17-0.3 ms, about 0.1 ms of it the Function (20-36
speed units on a 2-core Xeon, docs/benchmarks.md).

**Certificate.** Each ``min(g(q), F(q) - c)`` is nonincreasing with slope
``>= -1``, hence so is ``phi``, and::

    phi(c) <= U(c) = min(phi(c_k), phi(c_k+1) + (c_k+1 - c))

(the tightest bound the two node values give). The achieved margin ``A`` is
exact at the returned pose; ``gap = max(0, R_min + U(c) - A)`` is reported
(:attr:`Result.gap`, JSON ``"gap"``, status ``"certified"``). If ``gap > tol``
(default :data:`TOL` = 0.01 mm, the issue's global tolerance) the call falls
back to the exact path. The bound is relative to the node values, which are
the optimiser's global optima (multistart, as ``optimize``; continued from
both sides at refined nodes): an optimum branch that appears and vanishes
strictly between two nodes without being found at either is not covered, the
same limitation as ``optimize``'s multistart. The certificate concerns the
design margin; between nodes the tie-break among equal margins is that of the
candidates only.

**Fallbacks** (the exact path: status ``"optimal"``, ``gap`` ``None``): ``c``
outside the table's span, a foam or ``max_strain`` with no table, a gap above
``tol``, or ``exact=True``. The exact path is the former ``select_pose`` without its warm start from the
previous call (an answer depends on its input only): IPOPT from the grid's best
cells, exactly the starts ``optimize`` uses with the foam fixed, and the same
tie-break; so both agree.

No file I/O, no printing, and no building in a call once a table exists: the
nominal foam's table is built with the :class:`Selector` (the first call for a
design); other foams only by :func:`prepare`, never silently in a call. A lock
serialises the exact path; the fast path reads immutable arrays.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence, Union

import numpy as np

from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION, margins, slots
from cagegrasp.design.hand import HandDesign
from cagegrasp.design.validate import entry
from cagegrasp.exceptions import CagegraspError, InvalidParameterError
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.global_search import grid_table
from cagegrasp.optimize.local import LocalSolution, solve_mode
from cagegrasp.optimize.nlp import build_nlp, build_warm_nlp, params
from cagegrasp.optimize.optimizer import AGREE, all_margins_of, lex_key, search
from cagegrasp.optimize.pose_function import MarginRow, PoseEvaluator
from cagegrasp.optimize.problem import Request, make_request
from cagegrasp.optimize.result import Result, summarise
from cagegrasp.tolerances import SELECT_SAME_BRANCH_DEG, SELECT_TOL

if TYPE_CHECKING:
    from cagegrasp.design.objects.model import ObjectModel
    from cagegrasp.optimize.objects import ObjectResult

#: An object of any shape (a spec string, a file or an ObjectModel) or a list of them
#: (docs/objects.md section 4).
ObjectLike = Union[str, "ObjectModel", Sequence[Union[str, "ObjectModel"]]]

SQRT3 = math.sqrt(3.0)
TOL = SELECT_TOL  #: mm, default certified suboptimality of the fast path
H_EXACT = 1.0     #: mm of c between exact (multistart) nodes
#: mm of c, the finest refinement of the table (a resolution of the build, not a rounding)
H_MIN = 0.004  # tol-ok: the table's finest node spacing, a build parameter (module docstring)
PAD = 1.0         #: mm of c beyond the grid's feasible span
#: refine until the test gaps are below this fraction of TOL
BUILD_TOL = 0.7  # tol-ok: a fraction of TOL (the build's safety factor), not an absolute tolerance


@dataclass(frozen=True)
class PoseTable:
    """``q*(c)`` and ``phi(c)`` at nodes ``c`` (mm, deg): see the module docstring.

    Attributes:
        c: ``(n,)`` increasing sums ``R_min + R_max`` (mm).
        phi: ``(n,)`` optimum ``min(g, F - c)`` at the nodes (mm): the design margin minus ``R_min``.
        q1, q2: ``(n,)`` the optimum poses (deg).
        exact: ``(n,)`` True at the multistart nodes.
        foam, max_strain: what the table is for (mm, -).
        build_s: wall time of the build (s).
        rows: the nodes' quantities, one :class:`~cagegrasp.optimize.pose_function.MarginRow`
            per node (the poses' quantities do not depend on ``c``: an answer reuses them
            and evaluates only the interpolation).
    """

    c: np.ndarray
    phi: np.ndarray
    q1: np.ndarray
    q2: np.ndarray
    exact: np.ndarray
    foam: float
    max_strain: float
    build_s: float
    rows: tuple[MarginRow, ...] = ()

    def bound(self, c: np.ndarray, k: np.ndarray) -> np.ndarray:
        """``U(c) = min(phi_k, phi_k+1 + c_k+1 - c)`` for ``c`` in ``[c_k, c_k+1]`` (mm)."""
        return np.minimum(self.phi[k], self.phi[k + 1] + self.c[k + 1] - c)


def _candidates(tab_q1, tab_q2, k, c, c_nodes):
    """Poses ``(q1, q2)`` (deg) of the candidates for ``c`` in interval ``k``: nodes, interpolation."""
    t = (c - c_nodes[k]) / (c_nodes[k + 1] - c_nodes[k])
    q1 = (tab_q1[k], tab_q1[k + 1], tab_q1[k] + t * (tab_q1[k + 1] - tab_q1[k]))
    q2 = (tab_q2[k], tab_q2[k + 1], tab_q2[k] + t * (tab_q2[k + 1] - tab_q2[k]))
    return q1, q2


def _row_margins(p: MarginRow, req: Request) -> dict:
    """Every margin (mm) of one pose's quantities: :func:`~cagegrasp.optimize.optimizer.all_margins_of`
    on floats (the same arithmetic, ``soft_sound`` with the request's cuts)."""
    s_axis = max(p.S_axis, p.cut_clear) if req.cuts else p.S_axis
    return margins(req.r_min, req.r_max, p.d_tip, p.L, p.D, p.a, p.R_fit, s_axis)


def _lower_ends(fq, condition: str):
    """``g = -max(t, s, o)`` (mm): the lower-end margins of each pose minus ``R_min``."""
    m = slots(margins(0.0, 0.0, fq.d_tip, fq.L, fq.D, fq.a, fq.R_fit, fq.S_axis), condition)
    return np.minimum(np.minimum(m["tip"], m["side"]), m["soft"])


def _phi_of(fq, c, condition: str):
    """``min(g, F - c)`` of each pose of ``fq`` at sums ``c`` (mm); ``-inf`` where invalid."""
    v = np.minimum(_lower_ends(fq, condition), fq.R_fit - c)
    return np.where(fq.applicable & fq.collision_free, v, -np.inf)


class Selector:
    """The cached solver state and pose tables of one design (see the module docstring)."""

    def __init__(self, design: HandDesign, max_strain: float, condition: str = DEFAULT_CONDITION):
        self.design, self.max_strain, self.condition = design, max_strain, condition
        self.nlp = build_nlp(design)
        self.table = grid_table(design, max_strain, (design.foam,))
        self.lock = threading.Lock()
        self.tables: dict[float, PoseTable] = {}
        self.evaluate = PoseEvaluator(design)  # the fast path's compiled evaluation (built now)
        self.prepare(design.foam)

    # ------------------------------------------------------------ exact path
    def _exact(self, req: Request, first=None):
        """``(chosen, margins, stage-1 best, iterations)`` of the exact path (under the lock):
        :func:`~cagegrasp.optimize.optimizer.search`, as ``optimize``."""
        found = search(req, first=first)
        chosen, m = found.ranked[0]
        return chosen, m, found.top, found.iterations

    def select_exact(self, req: Request) -> Result:
        """The exact path: a function of the request only (no warm start from an earlier
        call), so the same input gives the same answer in any order and thread."""
        t0 = time.perf_counter()
        with self.lock:
            chosen, _, _, its = self._exact(req)
        fq = fast_quantities(self.design, [chosen.q1], [chosen.q2], chosen.foam, req.max_strain)
        return _make_result(req, chosen.q1, chosen.q2, chosen.foam, all_margins_of(fq, req, 0),
                            "optimal", its, time.perf_counter() - t0)

    # ------------------------------------------------------------ the table
    def prepare(self, foam: float) -> PoseTable:
        """Build (once) the pose table of a foam thickness (mm); see the module docstring."""
        foam = float(foam)
        with self.lock:
            if foam not in self.tables:
                self.tables[foam] = self._build(foam)
            return self.tables[foam]

    def _node_request(self, c: float, foam: float) -> Request:
        return Request(self.design, 0.5 * c, 0.5 * c, (foam, foam), self.max_strain, self.condition)

    def _build(self, foam: float) -> PoseTable:
        t0 = time.perf_counter()
        d, ms = self.design, self.max_strain
        grid = grid_table(d, ms, (foam,))
        ok = grid.valid((foam, foam))
        if not ok.any():
            return PoseTable(*(np.empty(0),) * 4, np.empty(0, bool), foam, ms, 0.0)
        f = grid.fq
        g = _lower_ends(f, self.condition)
        lo, hi = 2.0 * float(np.min(-g[ok])) - PAD, 2.0 * float(np.max(f.R_fit[ok])) + PAD
        n = max(2, int(math.ceil((hi - lo) / H_EXACT)) + 1)
        nodes: dict[float, tuple[float, float, float, bool, LocalSolution]] = {}
        prev = None
        for c in np.linspace(lo, hi, n):  # exact nodes, each warm-started from the last
            req = self._node_request(float(c), foam)
            first = [(prev.mode, prev.x)] if prev is not None else []
            try:
                chosen, _, top, _ = self._exact(req, first)
            except CagegraspError:
                continue
            nodes[float(c)] = (top.m - req.r_min, chosen.q1, chosen.q2, True, top)
            prev = top
        warm = build_warm_nlp(d)
        cs = sorted(nodes)
        queue = list(zip(cs[:-1], cs[1:]))
        while queue:  # refine the intervals whose test gaps exceed BUILD_TOL * TOL
            a, b = (np.array(v) for v in zip(*queue))
            phi_a, phi_b = (np.array([nodes[x][0] for x in v]) for v in (a, b))
            t = np.array([0.25, 0.5, 0.75])[:, None]
            ct = a + t * (b - a)                                   # (3, n) test sums
            q1 = [np.array([nodes[x][j] for x in v]) for j in (1, 2) for v in (a, b)]
            Q1 = np.stack([np.broadcast_to(q1[0], ct.shape), np.broadcast_to(q1[1], ct.shape),
                           q1[0] + t * (q1[1] - q1[0])])
            Q2 = np.stack([np.broadcast_to(q1[2], ct.shape), np.broadcast_to(q1[3], ct.shape),
                           q1[2] + t * (q1[3] - q1[2])])
            fq = fast_quantities(d, Q1.ravel(), Q2.ravel(), foam, ms)
            A = _phi_of(fq, np.tile(ct.ravel(), 3), self.condition).reshape(3, *ct.shape).max(axis=0)
            G = (np.minimum(phi_a, phi_b + b - ct) - A).max(axis=0)
            nxt = []
            for i in np.flatnonzero((G > BUILD_TOL * TOL) & (b - a > 2.0 * H_MIN)):
                lo_c, hi_c = float(a[i]), float(b[i])
                parts = int(min(max(2, math.ceil(G[i] / (BUILD_TOL * TOL))),
                                (hi_c - lo_c) / H_MIN))
                chain, prev = [], nodes[lo_c][4]
                for c in np.linspace(lo_c, hi_c, parts + 1)[1:-1]:  # left to right
                    sols = self._continue(float(c), foam, prev, nodes[hi_c][4], warm)
                    if sols:
                        chain.append((float(c), sols))
                        prev = max(sols, key=lambda s: s.m)
                added = self._accept(chain, foam, nodes[lo_c][4], nodes[hi_c][4])
                for c, node in added:
                    nodes[c] = node
                    nxt.append((left_of(nodes, c), c))
                if added:  # an interval that gained no node is left as it is (else: no end)
                    nxt.append((max(x for x in nodes if x < hi_c), hi_c))
            queue = nxt
        cs = np.array(sorted(nodes))
        arr = lambda j: np.array([nodes[c][j] for c in cs])  # noqa: E731
        q1, q2 = arr(1), arr(2)
        # the nodes' quantities, once (each pose is evaluated alone: the same numbers as
        # in any batch of fast_quantities)
        nq = fast_quantities(d, q1, q2, foam, ms)
        rows = tuple(MarginRow.at(nq, j) for j in range(cs.size))
        return PoseTable(cs, arr(0), q1, q2, arr(3).astype(bool), foam, ms,
                         time.perf_counter() - t0, rows)

    def _continue(self, c: float, foam: float, left: LocalSolution, right: LocalSolution, warm):
        """The converged solves at ``c`` continued from the neighbours (warm IPOPT)."""
        req = self._node_request(c, foam)
        p = params(req.r_min, req.r_max, self.max_strain)
        same = (left.mode == right.mode
                and np.max(np.abs(left.x[:2] - right.x[:2])) < SELECT_SAME_BRANCH_DEG)
        out = []
        for nb in (left,) if same else (left, right):  # one branch: continue it from the left
            sol = solve_mode(warm, nb.mode, nb.x, p, req.foam_bounds, warm=nb)
            if sol.converged:
                out.append(sol)
        return out

    def _accept(self, chain, foam: float, left: LocalSolution, right: LocalSolution):
        """Refined nodes ``(c, node)`` of a chain: each solve checked by ONE piece evaluation.

        A node's value is its best solve whose NLP margin agrees with the
        evaluated margin (:data:`~cagegrasp.optimize.optimizer.AGREE`); a node
        with none is solved by the multistart (the exact path).
        """
        flat = [(c, s) for c, sols in chain for s in sols]
        if not flat:
            return []
        fq = fast_quantities(self.design, [s.q1 for _, s in flat], [s.q2 for _, s in flat],
                             foam, self.max_strain)
        value = _phi_of(fq, np.array([c for c, _ in flat]), self.condition)
        best: dict = {}
        for j, (c, s) in enumerate(flat):
            phi = s.m - 0.5 * c
            if abs(value[j] - phi) <= AGREE and (c not in best or phi > best[c][0]):
                best[c] = (phi, s.q1, s.q2, False, s)
        out = []
        for c, _ in chain:
            if c in best:
                out.append((c, best[c]))
                continue
            req = self._node_request(c, foam)
            try:
                chosen, _, top, _ = self._exact(req, [(left.mode, left.x), (right.mode, right.x)])
            except CagegraspError:
                continue
            out.append((c, (top.m - req.r_min, chosen.q1, chosen.q2, True, top)))
        return out

    # ------------------------------------------------------------ fast path
    def select_fast(self, req: Request, tol: float = TOL) -> Result:
        """The table's answer with its certified gap, or the exact path (module docstring)."""
        t0 = time.perf_counter()
        tab = self.tables.get(req.foam_bounds[0])
        c = req.r_min + req.r_max
        if tab is None or tab.c.size < 2 or not tab.c[0] <= c <= tab.c[-1]:
            return self.select_exact(req)
        k = min(int(np.searchsorted(tab.c, c, side="right")) - 1, tab.c.size - 2)
        q1, q2 = _candidates(tab.q1, tab.q2, k, c, tab.c)
        # the nodes' quantities are the table's: only the interpolation is evaluated, by the
        # compiled Function (pose_function; the numpy path where it overflows)
        one = self.evaluate(q1[2], q2[2], req.foam_bounds[0], req.max_strain)
        if one is None:
            one = MarginRow.at(fast_quantities(self.design, q1[2:], q2[2:],
                                                    req.foam_bounds[0], req.max_strain), 0)
        best, key, m = -1, None, None
        for j, row in enumerate((tab.rows[k], tab.rows[k + 1], one)):
            if not (row.applicable and row.collision_free):
                continue
            mj = _row_margins(row, req)
            kj = lex_key(slots(mj, req.condition))
            if key is None or kj > key:
                best, key, m = j, kj, mj
        if best < 0:
            return self.select_exact(req)
        upper = req.r_min + float(tab.bound(np.float64(c), k))
        gap = max(0.0, upper - min(slots(m, req.condition).values()))
        if not gap <= tol:
            return self.select_exact(req)
        return _make_result(req, float(q1[best]), float(q2[best]), req.foam_bounds[0], m,
                            "certified", 0, time.perf_counter() - t0, gap)


def left_of(nodes: dict, c: float) -> float:
    """The node just below ``c``."""
    return max(x for x in nodes if x < c)


def _make_result(req: Request, q1, q2, foam, m: dict, status: str, its: int, dt: float,
                 gap: float | None = None) -> Result:
    margin, limiting, active = summarise(m, CONDITIONS[req.condition])
    feasible = margin > 0.0
    text = None
    if not feasible:
        from cagegrasp.optimize.advice import advice
        text = advice(req, m, limiting)
    return Result(q1, q2, None, foam, m, margin, active, feasible, limiting, status, its, dt,
                  req.r_min, req.r_max, text, gap, condition=req.condition)


def selector(design: HandDesign, max_strain: float, condition: str = DEFAULT_CONDITION) -> Selector:
    """The cached :class:`Selector` of a design (builds the nominal foam's table).

    One cache entry per ``(design, max_strain, condition)`` however the arguments are
    passed (``selector(d, s)`` is ``selector(d, s, DEFAULT_CONDITION)``, the one
    ``select_pose`` uses); ``selector.cache_clear()`` empties it.
    """
    return _cached_selector(design, max_strain, condition)


@functools.lru_cache(maxsize=16)
def _cached_selector(design: HandDesign, max_strain: float, condition: str) -> Selector:
    return Selector(design, max_strain, condition)


selector.cache_clear = _cached_selector.cache_clear

_SELECTOR_LOCK = threading.Lock()


def _selector(design: HandDesign, max_strain: float, condition: str) -> Selector:
    """:func:`selector` under a lock: two threads asking first build one table, not two."""
    with _SELECTOR_LOCK:
        return selector(design, max_strain, condition)


def prepare(design: HandDesign, foam: float | None = None, max_strain: float | None = None,
            condition: str = DEFAULT_CONDITION, object: ObjectLike | None = None) -> PoseTable:
    """Build ahead of time the pose table of a foam (mm; default the design's): no call builds one.

    ``object``: an object of any shape or a list of them (prepared with
    :func:`~cagegrasp.optimize.objects.prepare_object` for the cheapest calls): their
    placement searches for this foam run now too, so that ``select_pose(design,
    object=...)`` costs the look-up and a re-check (docs/objects.md section 4).

    Returns:
        The :class:`PoseTable` (its ``build_s`` is the build time, s).
    """
    req = make_request(design, radius=1.0, foam=design.foam if foam is None else foam,
                       max_strain=max_strain, condition=condition)
    table = _selector(design, req.max_strain, req.condition).prepare(req.foam_bounds[0])
    if object is not None:
        select_pose(design, foam=foam, max_strain=max_strain, condition=condition, object=object)
    return table


def select_pose(design: HandDesign, radius: float | None = None, r_min: float | None = None,
                r_max: float | None = None, foam: float | None = None,
                max_strain: float | None = None, *, exact: bool = False, tol: float = TOL,
                condition: str = DEFAULT_CONDITION,
                object: ObjectLike | None = None) -> Result | ObjectResult:
    """The grasp pose for an object radius (or range), the foam fixed (default: the design's).

    Args:
        design: the hand.
        radius: the object radius (mm), or ``r_min`` and ``r_max``.
        foam: the foam thickness (mm); default ``design.foam``. A foam other than
            the nominal one uses the fast path only after :func:`prepare`.
        max_strain: override the design's compressible fraction.
        exact: the exact path (multistart IPOPT and tie-break, as ``optimize``).
        tol: the largest certified gap (mm) the fast path may return; above it
            the exact path answers.
        condition: ``"sound"`` (default: the soft part by ``soft_sound``) or
            ``"paper"`` ((24) at ``h_star``). No exact check runs in a call: the
            returned pose's margins are the smooth condition's (docs/library.md).
        object: an object of any shape or a list of them, in place of the radii: the answer
            is an :class:`~cagegrasp.optimize.objects.ObjectResult` with the placements
            (docs/objects.md section 4; prepare it once with
            :func:`~cagegrasp.optimize.objects.prepare_object`).

    Returns:
        A :class:`~cagegrasp.optimize.result.Result` (the same type as
        ``optimize``): status ``"certified"`` with ``gap`` (mm) from the table,
        ``"optimal"`` from the exact path.
    """
    if object is not None:
        from cagegrasp.optimize.objects import select_objects
        if radius is not None or r_min is not None or r_max is not None:
            raise InvalidParameterError("object", "with a radius", "give an object or radii, not both")
        return select_objects(design, object, foam, max_strain, exact=exact, tol=tol,
                              condition=condition, solve=select_pose)
    design, radius, r_min, r_max, foam, max_strain, tol = entry(design, radius=radius, r_min=r_min, r_max=r_max, foam=foam, max_strain=max_strain, tol=tol)  # noqa: E501
    req = make_request(design, radius, r_min, r_max, design.foam if foam is None else foam,
                       None, max_strain, condition)
    if not (isinstance(tol, (int, float)) and tol >= 0.0):
        raise InvalidParameterError("tol", tol, "must be a number >= 0 (mm)")
    from cagegrasp.design.validate import boolean

    exact = boolean("exact", exact)
    sel = _selector(design, req.max_strain, req.condition)
    return sel.select_exact(req) if exact else sel.select_fast(req, tol)
