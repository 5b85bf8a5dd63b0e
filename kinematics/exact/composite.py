"""The composite graph of a coarse grid with fine boxes, and its two-sided bottlenecks (mm).

Grids and fine boxes are those of :mod:`cagegrasp.kinematics.exact.grid`. The
composite graph (:class:`Composite`) is the set of the coarse nodes that a box
does not replace, plus the nodes of every box; its edges join
6-neighbours (4-neighbours in 2-D) of one grid, and each fine node on a box's
open faces to the coarse nodes of that face within ``(H + h) / 2`` in every
coordinate (*interface edges*; a coarse node on an open face is also a fine
node, and the two are one vertex). A box replaces the coarse nodes in it but
those on its open faces; a face on the grid's boundary is a wall, not open.

Why this graph gives two-sided bounds (the basis of every escape figure).
Let ``f`` be 1-Lipschitz and give each vertex ``p`` two weights
``w-(p) = f(p) - a(p)`` and ``w+(p) = f(p) + b(p)``, where ``a(p)`` is half the
longest edge at ``p`` and ``b(p)`` bounds the distance from ``p`` to the points
that map to it below. For the bottleneck ``BN_w(p)`` of a graph (the largest
``t`` such that ``p`` reaches a seed through vertices with ``w >= t``) and the
continuum bottleneck ``esc(p)`` (the same over paths in space, with ``f``):

* ``esc >= BN_{w-}``: a graph path is a polyline; a point of an edge of length
  ``l`` is within ``l/2`` of an end, so ``f`` on it is at least the smaller end
  value minus ``l/2``, and ``w-`` charges exactly that.
* ``esc <= BN_{w+}``: map every point of a continuous path to its nearest node
  (nearest coarse node outside the boxes, nearest fine node inside); where the
  image changes, insert the nodes that share the crossing point (lattice
  neighbours in one grid; at a box face the coarse and fine nodes nearest the
  crossing point, which an interface edge joins). Every node used lies within
  ``h sqrt(d) / 2`` (fine) or ``H sqrt(d) / 2`` (coarse) of a point of the path,
  so its ``w+`` is at least the path's smallest ``f``.

So ``a = H/2``, ``b = H sqrt(d)/2`` on coarse vertices, ``a = h/2``,
``b = h sqrt(d)/2`` on fine ones, and ``a = (H + h) sqrt(d - 1) / 4`` on fine
nodes of open faces (their longest interface edge). On a single grid this is the
classical ``BN - h/2 <= esc <= BN + h sqrt(d)/2``.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree

from cagegrasp.kinematics.exact.grid import Grid, interface_flat, label, open_faces, unique
from cagegrasp.tolerances import ANCHOR_ABOVE, FP_SLACK

#: The weights of the composite graph: the coarse grid's and each neck box's (mm).
Weights = tuple[np.ndarray, list[np.ndarray]]

#: A bisection of :meth:`Composite.bottleneck` moves to the band graph (:class:`_Band`)
#: once its bracket is this many times narrower than at the start (the band then
#: holds a small share of the nodes; before, labelling the grids is cheaper).
BAND_NARROWING = 32

#: The two sides of the weights (:meth:`Composite.weights`).
SIDES = ("lower", "upper")

#: A tile's weight bound (:meth:`Composite._tile_bound`) carries this many FP_SLACK
#: allowances: the float32 field's own error and the rounding of a weight.
LAZY_SLACK = 3


class _Weights(tuple):
    """``(coarse weights, [box weights])`` of one side, exact above ``floor`` and below
    ``ceiling`` (:meth:`Composite.weights`)."""

    def __new__(cls, parts, side: str, floor: float, ceiling: float = math.inf):
        self = super().__new__(cls, parts)
        self.side, self.floor, self.ceiling = side, floor, ceiling
        return self


class Composite:
    """A coarse grid with nested fine boxes, vertex weights and threshold connectivity.

    Args:
        coarse: the coarse grid; f_c the field on it; seeds_c its seed mask
            (nodes whose escape value is their own field value: distant nodes).
        boxes: fine boxes as ``(lo, hi, k)``: coarse node indices of two opposite
            corners and the subdivision (fine spacing ``H / k``). Interiors must be
            disjoint; boxes may share faces (a crossing then passes a coarse node).
        field: evaluates the field on a grid's axes; seeds: the seed mask of a
            grid from its field (same rule as ``seeds_c``).
        anchor: coarse node index of the query point.
        fp: floating-point allowance added to every weight's loss.
        tiling: ``tiling(axes)``, the field's
            :class:`~cagegrasp.kinematics.exact.distance.Tiling` of a box's grid
            (or None for that grid): the box is then evaluated by tiles, lazily
            (:meth:`prepare`); None: every box is evaluated whole by ``field``.
        floors: ``{side: level}``: the levels of each side's weights below which
            no question is expected (only the tiles that could reach them are
            evaluated at first; a lower question evaluates more, see :meth:`prepare`).
        coarse_tiles: the coarse field's lazy evaluation, if ``f_c`` is one (an
            object with ``floor()``, a bound of the field at every node not yet
            evaluated, and ``prepare(level)``, which evaluates every tile that could
            reach ``level`` and updates ``f_c`` and ``seeds_c`` in place).
        ceilings: ``{side: level}``, with ``tiling``: the levels of each side's weights
            above which no question is expected; a box's tile whose weights all lie
            above them (on both sides) is *held*: not evaluated, its nodes set to its
            upper bound, until a higher question evaluates it (:meth:`_ready`). Every
            node's value is then at least its field's, as the neck boxes' readers ask
            (:func:`~cagegrasp.kinematics.exact.escape.pocket_sup` selects nodes by it).
            The seed rule must read the field only below those levels (the hand's
            reads ``f > 0``).
    """

    def __init__(self, coarse: Grid, f_c: np.ndarray, seeds_c: np.ndarray, boxes,
                 field: Callable, seeds: Callable, anchor, fp: float,
                 tiling: Callable | None = None, floors: dict | None = None, coarse_tiles=None,
                 ceilings: dict | None = None):
        self.coarse, self.f_c, self.seeds_c, self.fp = coarse, f_c, seeds_c, fp
        self.coarse_tiles = coarse_tiles
        self.field, self.seeds_rule = field, seeds
        self.tiling = tiling
        self.floors = dict(floors or {})
        self.ceilings = dict(ceilings) if ceilings else None
        self._weights = {}  # side -> the weights made (the same for every caller until a box changes)
        self.anchor = tuple(int(i) for i in anchor)
        self.boxes = []
        self.last_probe = None  # the last bisection's probe (its band graph: :meth:`component`)
        for lo, hi, k in boxes:
            self.boxes.append(self._make_box(np.asarray(lo, int), np.asarray(hi, int), int(k)))
        self._update()

    def _make_box(self, lo, hi, k) -> dict:
        g = self.coarse.box(lo, hi, k)
        faces = open_faces(lo, hi, self.coarse.shape)
        tiles = self.tiling(g.axes()) if self.tiling is not None else None
        lazy = None
        if tiles is None:
            f = self.field(g.axes())
        else:  # the tiles that could reach a level expected on either side; the anchor's
            bounds = {side: self._tile_bound(tiles.upper, side, g.h) for side in SIDES}
            todo = np.ones(tiles.count, bool)
            for side in SIDES:
                todo &= bounds[side] < self.floors.get(side, -math.inf)
            held = np.zeros(tiles.count, bool)
            if self.ceilings is not None:  # the tiles above every level expected on both sides
                tops = self._tile_floors(tiles, faces, g.h)
                held = ~todo
                for side in SIDES:
                    held &= tops[side] > self.ceilings[side]
            a = np.asarray(self.anchor)
            if np.all(a >= lo) and np.all(a <= hi):
                at = tiles.tile_of((a - lo) * k)
                todo[at] = held[at] = False
            f = tiles.values(skip=todo | held)
            lazy = {"tiles": tiles, "todo": todo, "bounds": bounds, "held": held}
            if held.any():
                which = np.flatnonzero(held)
                tiles.hold(f, which, tiles.upper[which] + LAZY_SLACK * FP_SLACK["float32"])
                lazy["tops"] = tops
        # (a node on two open faces appears once per face: every use is a set of edges)
        cflat, fflat, at_coarse = interface_flat(g.shape, k, lo, faces, self.coarse.shape)
        # kinds: 0 interior or wall, 1 on an open face, 2 a coarse position on an open face
        kind = np.zeros(g.size, np.int8)
        kind[fflat] = 1
        kind[fflat[at_coarse]] = 2
        # coarse nodes replaced by the box: all its nodes but those on open faces
        inner = np.ones(tuple(hi - lo + 1), bool)
        for ax, side in faces:
            sl = [slice(None)] * len(lo)
            sl[ax] = 0 if side == 0 else -1
            inner[tuple(sl)] = False
        # the interface pairs whose fine end is a coarse position (one vertex: coarse weights)
        shared = kind[fflat] == 2
        if lazy is not None:  # such a node takes coarse weights: its seed flag needs its f
            at = np.flatnonzero(kind == 2)
            at = at[np.isneginf(f.ravel()[at])]
            if at.size:
                f.ravel()[at] = tiles.at_nodes(at)
        box = {"lo": lo, "hi": hi, "k": k, "grid": g, "f": f, "lazy": lazy,
               "pairs": (cflat, fflat), "kind": kind.reshape(g.shape), "inner": inner,
               "face_flat": np.flatnonzero(kind == 1), "shared": (cflat[shared], fflat[shared])}
        self._seed(box)
        return box

    def _seed(self, box: dict) -> None:
        """The box's seeds as flat indices (int32 where they fit: at most 4 bytes a node,
        less than the per-query masks they replace, so BYTES_PER_NODE still holds)."""
        g = box["grid"]
        seed_flat = np.flatnonzero(self.seeds_rule(g, box["f"]))
        if g.size < np.iinfo(np.int32).max:
            seed_flat = seed_flat.astype(np.int32)
        box["seed_flat"] = seed_flat

    def _tile_bound(self, upper: np.ndarray, side: str, h: float) -> np.ndarray:
        """Per tile of a box of spacing ``h``: a bound of every weight of side ``side`` there.

        ``upper`` bounds the field over each tile (:class:`~cagegrasp.kinematics.exact.distance.Tiling`);
        the float32 value is within FP_SLACK of the field, and each weight is that
        value minus at least ``h/2`` (``w-``; face nodes lose more) or plus
        ``h sqrt(d)/2 + fp`` (``w+``), rounded once more. Nodes at a coarse position
        on an open face take coarse weights and are always evaluated (:meth:`_make_box`).
        """
        slack = LAZY_SLACK * FP_SLACK["float32"]
        if side == "lower":
            return upper + slack - 0.5 * h
        return upper + slack + 0.5 * h * math.sqrt(self.coarse.dim) + self.fp

    def _tile_floors(self, tiles, faces, h: float) -> dict:
        """Per tile of a box of spacing ``h``: ``{side: a level below every weight of side there}``.

        From the tile's lower field bound (:class:`~cagegrasp.kinematics.exact.distance.Tiling`),
        less the float32 allowances (:meth:`_tile_bound`) and each side's offset:
        ``w-`` loses ``h/2``, or on the tiles holding open-face nodes the longest
        interface edge's half (:meth:`_box_weights`); ``w+`` gains ``h sqrt(d)/2 + fp``.
        Nodes at a coarse position on an open face take coarse weights: they do
        not depend on the box's field.
        """
        H, d, fp = self.coarse.h, self.coarse.dim, self.fp
        slack = LAZY_SLACK * FP_SLACK["float32"]
        on_face = np.zeros(tiles.nb, bool)
        for ax, side in faces:
            sl = [slice(None)] * d
            sl[ax] = 0 if side == 0 else -1
            on_face[tuple(sl)] = True
        surf = max(0.5 * h, 0.25 * (H + h) * math.sqrt(d - 1))
        loss = np.where(on_face.ravel(), surf, 0.5 * h)
        return {"lower": tiles.lower - slack - loss - fp,
                "upper": tiles.lower - slack + 0.5 * h * math.sqrt(d) + fp}

    def ceiling(self, side: str) -> float:
        """The level below which every grid's weights of ``side`` are exact: the lowest
        weight bound (:meth:`_tile_floors`) of a tile held, ``inf`` if none."""
        return self._over_tiles("held", "tops", side, largest=False)

    def _over_tiles(self, marks: str, values: str, side: str, largest: bool) -> float:
        """The largest (or smallest) per-tile bound ``lazy[values][side]`` over the boxes'
        tiles ``lazy[marks]``; ``-inf`` (``inf``) if no tile is marked."""
        picked = [lazy[values][side][lazy[marks]] for lazy in (box["lazy"] for box in self.boxes)
                  if lazy is not None and lazy[marks].any()]
        if largest:
            return max((float(v.max()) for v in picked), default=-math.inf)
        return min((float(v.min()) for v in picked), default=math.inf)

    def release(self, side: str, t: float) -> None:
        """Evaluate every held tile whose weights of ``side`` could lie at or below ``t``."""
        self._evaluate("held", "tops", side, lambda tops: tops <= t)

    def _evaluate(self, marks: str, values: str, side: str, chosen: Callable) -> None:
        """In every box, evaluate the tiles ``lazy[marks]`` whose ``lazy[values][side]`` is
        ``chosen`` (a mask of it), unmark them and renew the box's seeds."""
        for box in self.boxes:
            lazy = box["lazy"]
            if lazy is None or not lazy[marks].any():
                continue
            need = lazy[marks] & chosen(lazy[values][side])
            if need.any():
                lazy["tiles"].fill(box["f"], np.flatnonzero(need))
                lazy[marks] &= ~need
                self._seed(box)

    def floor(self, side: str) -> float:
        """The level above which every grid's weights of ``side`` are exact: the largest
        bound (:meth:`_tile_bound`) of a tile not yet evaluated, ``-inf`` if none."""
        out = self._over_tiles("todo", "bounds", side, largest=True)
        if self.coarse_tiles is not None:
            out = max(out, self._coarse_bound(self.coarse_tiles.floor(), side))
        return out

    def _coarse_bound(self, bound: float, side: str) -> float:
        """A bound of the coarse weights of ``side`` where the field is at most ``bound``
        (``bound`` carries the float32 allowances, as :meth:`_tile_bound`'s)."""
        H = self.coarse.h
        if side == "lower":
            return bound - 0.5 * H
        return bound + 0.5 * H * math.sqrt(self.coarse.dim) + self.fp

    def prepare(self, side: str, t: float) -> None:
        """Evaluate every tile whose weights of ``side`` could reach ``t``.

        A tile not evaluated holds ``-inf``: all its nodes are absent from every
        set ``{w >= t}`` asked (:meth:`_ready`), as they are with their values,
        which lie below ``t``. So the answers are those of the whole field.
        """
        self.floors[side] = min(self.floors.get(side, math.inf), t)
        if self.coarse_tiles is not None:  # the coarse tiles with _coarse_bound(bound) >= t
            H = self.coarse.h
            level = (t + 0.5 * H if side == "lower"
                     else t - 0.5 * H * math.sqrt(self.coarse.dim) - self.fp)
            if self.coarse_tiles.prepare(level):
                self._seed_flat_c = np.flatnonzero(self.seeds_c & self._exterior)
        self._evaluate("todo", "bounds", side, lambda bounds: bounds >= t)

    def _ready(self, weights: Weights, t: float) -> None:
        """Make ``weights`` exact at the level ``t``: evaluate the tiles it needs, rewrite them."""
        floor = getattr(weights, "floor", None)
        if floor is None:
            if self.coarse_tiles is not None or any(
                    box["lazy"] is not None and (box["lazy"]["todo"].any() or box["lazy"]["held"].any())
                    for box in self.boxes):
                raise RuntimeError("the weights of a lazily evaluated composite come from Composite.weights")
            return
        if floor < t < weights.ceiling:
            return
        if t <= floor:
            self.prepare(weights.side, t)
        if t >= weights.ceiling:
            self.release(weights.side, t)
        H, d, fp = self.coarse.h, self.coarse.dim, self.fp
        wc = weights[0]
        if weights.side == "lower":  # as :meth:`weights` makes them
            np.subtract(self.f_c, np.float32(0.5 * H + fp), out=wc)
        else:
            np.add(self.f_c, np.float32(0.5 * H * math.sqrt(d) + fp), out=wc)
        for box, w in zip(self.boxes, weights[1]):
            self._box_weights(box, weights.side, wc, w)
        weights.floor, weights.ceiling = self.floor(weights.side), self.ceiling(weights.side)

    def refine_box(self, b: int, k: int) -> None:
        """Re-sample box ``b`` with subdivision ``k``."""
        box = self.boxes[b]
        self.last_probe = None
        self._weights.clear()
        self.boxes[b] = self._make_box(box["lo"], box["hi"], k)
        self._update()

    def _update(self):
        self.interior = np.zeros(self.coarse.shape, bool)
        self.anchor_box = None
        a = np.asarray(self.anchor)
        for b, box in enumerate(self.boxes):
            lo, hi, k = box["lo"], box["hi"], box["k"]
            sl = tuple(slice(x, z + 1) for x, z in zip(lo, hi))
            self.interior[sl] |= box["inner"]
            if np.all(a >= lo) and np.all(a <= hi) and box["inner"][tuple(a - lo)]:
                self.anchor_box = (b, tuple(int(v) for v in (a - lo) * k))
        self.n_fine = sum(box["grid"].size for box in self.boxes)
        self._exterior = ~self.interior
        self._seed_flat_c = np.flatnonzero(self.seeds_c & self._exterior)

    @property
    def fine(self) -> list[Grid]:
        return [box["grid"] for box in self.boxes]

    @property
    def f_f(self) -> list[np.ndarray]:
        return [box["f"] for box in self.boxes]

    @property
    def tilings(self) -> list:
        """Each box's :class:`~cagegrasp.kinematics.exact.distance.Tiling` (None where evaluated whole)."""
        return [box["lazy"]["tiles"] if box["lazy"] is not None else None for box in self.boxes]

    def weights(self, side: str) -> Weights:
        """``w-`` (``side="lower"``) or ``w+`` (``"upper"``) on every grid (module docstring).

        Exact above the level ``floor`` it carries (:meth:`floor`); questions at
        lower levels evaluate the tiles they need first (:meth:`_ready`). Made once
        per side (until :meth:`refine_box`): the callers only read them.
        """
        if side in self._weights:
            return self._weights[side]
        H, d, fp = self.coarse.h, self.coarse.dim, self.fp
        if side == "lower":
            wc = self.f_c - np.float32(0.5 * H + fp)
        else:
            wc = self.f_c + np.float32(0.5 * H * math.sqrt(d) + fp)
        w = _Weights((wc, [self._box_weights(box, side, wc) for box in self.boxes]), side,
                     self.floor(side), self.ceiling(side))
        self._weights[side] = w
        return w

    def _box_weights(self, box: dict, side: str, wc: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """A box's weights of ``side`` (into ``out`` if given); ``wc`` the coarse ones."""
        H, d, fp = self.coarse.h, self.coarse.dim, self.fp
        f, h = box["f"], box["grid"].h
        if side == "lower":  # the face nodes (kind 1) lose their longest interface edge
            surf = max(0.5 * h, 0.25 * (H + h) * math.sqrt(d - 1))
            w = np.subtract(f, f.dtype.type(0.5 * h + fp), out=out)
            face = box["face_flat"]
            w.ravel()[face] = f.ravel()[face] - f.dtype.type(surf + fp)
        else:
            w = np.add(f, np.float32(0.5 * h * math.sqrt(d) + fp), out=out)
        # a node at a coarse position on the surface is one vertex: coarse weights
        ci, fi = box["shared"]
        w.ravel()[fi] = np.take(wc.ravel(), ci)
        return w

    def _labels(self, weights, t: float, strict: bool, blocked=None, within=None):
        """Labels of ``{w >= t}`` (``{w > t}`` if ``strict``) on every grid, joined into components.

        Returns ``(lab_c, [(box labels, offset)], comp, start, is_seed)``: the coarse
        labels; each box's own labels (label ``l > 0`` of box ``b`` is the global
        label ``l + offset``); ``comp[global label]`` its component in the composite
        graph; the anchor's global label (0: not in the set); and ``is_seed[global
        label]``, whether the label holds a seed. ``within``: ``(coarse mask, [fine
        masks])``, the only nodes taken.
        """
        self._ready(weights, t)
        wc, wf = weights
        okc = np.greater(wc, t) if strict else np.greater_equal(wc, t)
        okc &= self._exterior
        if within is not None:
            okc &= within[0]
        lab_c, n = label(okc)
        n_c = n
        labs, rows, cols, seeds = [], [], [], [lab_c.ravel()[self._seed_flat_c]]
        for b, (w, box) in enumerate(zip(wf, self.boxes)):
            okf = np.greater(w, t) if strict else np.greater_equal(w, t)
            if b == blocked:
                okf[:] = False
            if within is not None:
                okf &= within[1][b]
            lab, m = label(okf)
            ci, fi = box["pairs"]
            a, c = _label_pairs(np.take(lab_c.ravel(), ci), np.take(lab.ravel(), fi), n_c, m)
            rows.append(a)
            cols.append(c + n)
            box_seeds = lab.ravel()[box["seed_flat"]]
            seeds.append(box_seeds[box_seeds > 0] + n)
            labs.append((lab, n))
            n += m
        if self.anchor_box is not None:
            b, idx = self.anchor_box
            start = labs[b][0][idx]
            start = start + labs[b][1] if start > 0 else 0
        else:
            start = lab_c[self.anchor]
        r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        c = np.concatenate(cols) if cols else np.zeros(0, np.int64)
        comp = components(n + 1, r, c)
        is_seed = np.zeros(n + 1, bool)
        is_seed[np.concatenate(seeds)] = True
        is_seed[0] = False
        return lab_c, labs, comp, int(start), is_seed

    def connected(self, weights: Weights, t: float, blocked: int | None = None) -> bool:
        """Whether the anchor reaches a seed through vertices with weight ``>= t``.

        ``blocked``: a box whose nodes are all taken as impassable (a diagnosis).
        """
        return self._connected(self._labels(weights, t, False, blocked))

    @staticmethod
    def _connected(labels) -> bool:
        """Whether the anchor's component holds a seed, from :meth:`_labels`'s answer."""
        _, _, comp, start, is_seed = labels
        return bool(start > 0 and np.any(is_seed & (comp == comp[start])))

    def component(self, weights: Weights, t: float, strict: bool = False,
                  within: tuple[np.ndarray, list[np.ndarray]] | None = None
                  ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The anchor's component of ``{w >= t}`` (``{w > t}`` if ``strict``).

        ``within``: ``(coarse mask, [fine masks])`` known to hold that component
        (only those nodes are labelled).
        Returns ``(coarse mask, [fine masks])``, all empty when the anchor is not in the set.
        If the last :meth:`bottleneck` ran on these ``weights`` (the same object) and
        its band graph covers ``t``, the component is read from the band graph (the
        same components, :class:`_Band`); that band is then released.
        """
        probe, self.last_probe = self.last_probe, None
        if (not strict and probe is not None and probe.w is weights and probe.band is not None
                and probe.band_lo <= t <= probe.band_hi):
            return probe.band.component(t)
        lab_c, labs, comp, start, _ = self._labels(weights, t, strict, within=within)
        if start == 0:
            return np.zeros(lab_c.shape, bool), [np.zeros(lab.shape, bool) for lab, _ in labs]
        good = comp == comp[start]
        good[0] = False
        return _local(good, lab_c, 0), [_local(good, lab, off) for lab, off in labs]

    def anchor_weight(self, w: Weights) -> float:
        """The anchor's value in ``w`` (:meth:`weights`: its box's node, else its coarse node)."""
        if self.anchor_box is not None:
            b, idx = self.anchor_box
            return float(w[1][b][idx])
        return float(w[0][self.anchor])

    def bottleneck(self, side: str, lo: float, hi: float, eps: float,
                   weights: Weights | None = None,
                   guess: tuple[float, float] | None = None) -> tuple[float, float]:
        """Bracket ``[lo, hi)`` of the anchor's bottleneck value for weights ``side``.

        ``lo`` is a level at which the anchor is connected to a seed, ``hi`` one at
        which it is not, ``hi - lo <= eps``; so ``lo <= BN < hi``.

        The bracket is the bisection's: from ``[lo, hi]`` (``hi`` lowered to just
        above the anchor's own weight, ``lo`` moved down until connected), halved
        until ``eps``. Its answer depends only on the connectivity at the levels it
        tries, which is monotone (``{w >= t}`` shrinks as ``t`` grows), so a
        :class:`_Probe` answers a level at or below one known connected, or at or
        above one known not connected, without labelling. ``guess = (p, s)``: the
        bottleneck is expected within ``s`` of ``p``; the levels ``p +- s`` are
        tried first (:meth:`_Probe.locate`), so that the bisection's first halvings
        are answered from them and the rest on the narrow band graph between them.
        The guess changes only which levels are labelled, never the bracket.
        """
        w = self.weights(side) if weights is None else weights
        hi = min(hi, self.anchor_weight(w) + ANCHOR_ABOVE)
        lo = min(lo, hi - eps)
        probe = _Probe(self, w, max(hi - lo, eps) / BAND_NARROWING)
        probe.side = side
        if guess is not None:
            probe.locate(*guess)
        step = max(hi - lo, eps)
        while not probe(lo):
            hi, lo = lo, lo - step
            step *= 2.0
            if lo < -1e6:
                raise RuntimeError("the anchor never reaches a seed")
        while hi - lo > eps:
            mid = 0.5 * (lo + hi)
            if probe(mid):
                lo = mid
            else:
                hi = mid
        probe.at_no = None
        self.last_probe = probe
        return lo, hi

    def band_bottleneck(self, weights: Weights, lo: float, hi: float, labels: tuple | None = None) -> float:
        """The anchor's bottleneck value for ``weights`` if it lies in ``[lo, hi)``.

        Exact (one of the weights) when the anchor is connected at ``lo`` and not at
        ``hi``: :meth:`_Band.bottleneck` on the band graph of ``[lo, hi]`` (one
        labelling, at ``hi``: ``labels``, :meth:`_labels` there, if already made);
        below ``lo`` if it is not connected at ``lo``.
        """
        return _Band(self, weights, lo, hi, labels).bottleneck()

    def bisected(self, side: str) -> Weights | None:
        """The weights of the last :meth:`bottleneck` if it ran on ``side``'s weights, else None."""
        probe = self.last_probe
        return probe.w if probe is not None and probe.side == side else None

    def limiting_boxes(self, weights: Weights, t: float) -> list[int]:
        """The boxes that every connection at level ``t`` passes through."""
        return [b for b in range(len(self.boxes)) if not self.connected(weights, t, blocked=b)]


def components(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The connected components of the undirected graph of ``n`` vertices and edges ``(rows, cols)``.

    ``scipy.sparse.csgraph.connected_components``' labels (components numbered in the
    order of their smallest vertex), for the label graphs of :meth:`Composite._labels` and
    the band graphs, without a sparse matrix (its set-up costs more than these small
    graphs' components): each edge hooks the larger of its ends' roots to the
    smaller (so a root is its component's smallest vertex), then the roots are followed
    to the end, until no edge joins two roots.
    """
    parent = np.arange(n)
    rows, cols = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
    while rows.size:
        a, b = parent[rows], parent[cols]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        apart = lo != hi
        if not apart.any():
            break
        np.minimum.at(parent, hi[apart], lo[apart])
        while True:  # every vertex to its root
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up
    roots = parent == np.arange(n)
    return (np.cumsum(roots) - 1)[parent]


#: :func:`_label_pairs` tabulates the label pairs while the table has at most this many cells.
PAIR_TABLE = 1 << 22


def _label_pairs(a: np.ndarray, c: np.ndarray, na: int, nc: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct pairs ``(a, c)`` with both labels in the sets (``> 0``; ``a <= na``, ``c <= nc``).

    An interface joins the same two components through many node pairs; the
    components of the label graph need each edge once. Tabulated (a flag per
    pair of labels) when the table is small, else every pair is kept.
    """
    keep = (a > 0) & (c > 0)
    a, c = a[keep], c[keep]
    if (na + 1) * (nc + 1) > PAIR_TABLE:
        return a, c
    seen = np.zeros((na + 1) * (nc + 1), bool)
    seen[a.astype(np.int64) * (nc + 1) + c] = True
    key = np.flatnonzero(seen)
    return key // (nc + 1), key % (nc + 1)


def _local(good: np.ndarray, lab: np.ndarray, offset: int) -> np.ndarray:
    """The mask of the nodes of one grid whose global label (``lab + offset``) is ``good``."""
    sub = good[offset:offset + int(lab.max(initial=0)) + 1].copy()
    sub[0] = False  # label 0: not in the set
    out = np.empty(lab.shape, bool)
    _select(sub, lab, out.ravel())
    return out


#: :func:`_select` compares the labels with each good one up to this many (a
#: comparison costs a tenth of a gather), else gathers.
FEW_LABELS = 4


def _select(good: np.ndarray, lab: np.ndarray, out: np.ndarray) -> None:
    """``out = good[lab]`` (bool, flat ``out``; ``good[0]`` is False): by comparisons if few are good."""
    keys = np.flatnonzero(good)
    if keys.size > FEW_LABELS:  # every label indexes good: "clip" only skips the bounds check
        np.take(good, lab.ravel(), out=out, mode="clip")
        return
    out[:] = False
    for key in keys:
        out |= lab.ravel() == key


class _Probe:
    """The anchor's connectivity at levels ``t`` of one weighting, memoised by monotonicity.

    ``{w >= t}`` shrinks as ``t`` grows, so a level at or below one known
    connected is connected and a level at or above one known not connected is
    not: such levels are answered without labelling. The others are labelled
    (:meth:`Composite._labels`), or answered on the band graph (:class:`_Band`,
    the same answers) once the levels left open, between the highest known
    connected and the lowest known not connected, are at most ``band_width``
    wide. Every answer is the one :meth:`Composite.connected` gives.
    """

    def __init__(self, comp: Composite, weights: Weights, band_width: float):
        self.comp, self.w, self.band_width = comp, weights, band_width
        self.yes, self.no = -math.inf, math.inf  # highest connected, lowest not connected
        self.at_no = None  # the labels at level ``no``, if it was labelled
        self.band = None
        self.side = None  # the weights' side, if known (:meth:`Composite.bisected`)
        self.labelled = 0  # full labellings (a diagnosis)

    def __call__(self, t: float) -> bool:
        if t <= self.yes:
            return True
        if t >= self.no:
            return False
        if self.band is None and self.no - self.yes <= self.band_width:
            self._band(self.yes)
        if self.band is not None and self.band_lo <= t <= self.band_hi:
            if self.band_bn is None:  # the band's bottleneck, once: then every level is a comparison
                self.band_bn = np.asarray(self.band.bottleneck(), self.band.values.dtype)
            ok = bool(np.greater_equal(self.band_bn, t))  # as the weights compare with t
        else:
            labels = self.comp._labels(self.w, t, False)
            self.labelled += 1
            ok = self.comp._connected(labels)
            if not ok:
                self.at_no = labels
        if ok:
            self.yes = t
        else:
            self.no = t
        return ok

    def _band(self, lo: float) -> None:
        """The band graph for the levels ``[lo, no]`` (``lo`` need not be known connected)."""
        self.band = _Band(self.comp, self.w, lo, self.no, self.at_no)
        self.band_lo, self.band_hi, self.band_bn = lo, self.no, None
        self.at_no = None

    def locate(self, p: float, s: float, tries: int = 3) -> None:
        """Try the levels ``p +- s``, moving out by doubling steps (at most ``tries`` each way).

        Where ``p + s`` is not connected, the levels down to ``p - 3 s`` (the first
        step down) are answered on the band graph below it.
        """
        s = max(s, 0.0)
        if self(p + s):
            up = p + s
            for _ in range(tries):
                s *= 2.0
                up += s
                if not self(up):
                    return
        else:
            if self.band is None and self.at_no is not None and s > 0.0:
                self._band(p - 3.0 * s)
            if self(p - s):
                return
            down = p - s
            for _ in range(tries):
                s *= 2.0
                down -= s
                if self(down):
                    return


class _Band:
    """The composite graph for the levels ``t`` in ``[lo, hi]``, reduced to its band.

    For such ``t`` the set ``{w >= t}`` holds every vertex of ``A = {w >= hi}`` and
    no vertex with ``w < lo``; so the components of ``{w >= t}`` are those of the
    graph whose vertices are the components of ``A`` (always present, each
    connected at every such level) and the band vertices ``lo <= w < hi`` (present
    where ``w >= t``), with the edges of the composite graph between them. A
    component of ``A`` is a seed if it holds one. :meth:`bottleneck` answers
    :meth:`Composite.connected` at every ``t`` in ``[lo, hi]`` exactly (connected iff
    ``t`` is at most it) and :meth:`component` gives :meth:`Composite.component`, at
    the cost of the band's vertices and edges instead of every node of every grid.
    """

    def __init__(self, comp: Composite, weights: Weights, lo: float, hi: float, labels=None):
        """``labels``: :meth:`Composite._labels` at level ``hi`` (computed if None)."""
        comp._ready(weights, lo)
        labels = labels if labels is not None else comp._labels(weights, hi, False)
        lab_c, labs, gcomp, start, is_seed = labels
        wc, wf = weights
        self.n_always = int(gcomp.max()) + 1
        grids = [(wc, lab_c, 0, comp._exterior, comp._seed_flat_c)]
        grids += [(w, lab, off, None, box["seed_flat"])
                  for w, (lab, off), box in zip(wf, labs, comp.boxes)]
        count, values, seeds, rows, cols = self.n_always, [], [], [], []
        # vertex ids: int32 where they fit (4 bytes a node while the band is built,
        # no more than the per-query masks of a labelling: BYTES_PER_NODE holds)
        total = count + wc.size + sum(w.size for w in wf)
        id_type = np.int32 if total < np.iinfo(np.int32).max else np.int64
        ends = [off for _, _, off, _, _ in grids[1:]] + [gcomp.size - 1]  # each grid's last label
        self.grids = []  # per grid: _Vertices, the vertex of any node
        for (w, lab, off, exterior, seed_flat), end in zip(grids, ends):
            flat = w.ravel()
            lut = np.empty(end - off + 1, id_type)  # local label -> vertex (0: not in A)
            lut[0] = -1
            lut[1:] = gcomp[off + 1:end + 1]
            band = np.greater_equal(flat, lo)
            band &= lab.ravel() == 0
            if exterior is not None:
                band &= exterior.ravel()
            at = np.flatnonzero(band)
            verts = _Vertices(lab.ravel(), lut, band, at, count, id_type)
            count += at.size
            values.append(flat[at])
            seeds.append(verts.of(seed_flat[band[seed_flat]]))
            for r, c in _lattice_edges(w.shape, at, verts):
                rows.append(r)
                cols.append(c)
            self.grids.append(verts)
        for box, verts in zip(comp.boxes, self.grids[1:]):  # interface edges with a band end
            ci, fi = box["pairs"]
            near = np.flatnonzero(np.take(self.grids[0].band, ci) | np.take(verts.band, fi))
            a, c = self.grids[0].of(ci[near]), verts.of(fi[near])
            keep = (a >= 0) & (c >= 0)
            rows.append(a[keep])
            cols.append(c[keep])
        seeds.append(gcomp[np.flatnonzero(is_seed)])
        if start > 0:
            self.anchor = int(gcomp[start])
        elif comp.anchor_box is not None:
            b, idx = comp.anchor_box
            at = np.ravel_multi_index(idx, comp.boxes[b]["grid"].shape)
            self.anchor = int(self.grids[1 + b].of(np.array([at]))[0])
        else:
            self.anchor = int(self.grids[0].of(np.array([np.ravel_multi_index(comp.anchor, comp.coarse.shape)]))[0])
        self.shapes = [comp.coarse.shape] + [box["grid"].shape for box in comp.boxes]
        self.n, self.values = count, np.concatenate(values)
        self.rows, self.cols = np.concatenate(rows), np.concatenate(cols)
        self.seeds = unique(np.concatenate(seeds))

    def _components(self, t: float):
        """``(active, lab)``: the vertices present at level ``t`` and their components."""
        active = np.ones(self.n, bool)
        active[self.n_always:] = np.greater_equal(self.values, t)
        keep = active[self.rows] & active[self.cols]
        return active, components(self.n, self.rows[keep], self.cols[keep])

    def bottleneck(self) -> float:
        """The anchor's bottleneck value on the band graph: the anchor is connected at ``t`` iff ``t <= it``.

        For the levels ``lo <= t <= hi``. A path's level is the smallest value of its
        vertices (the components of ``A`` have none: they are always present), so
        with each edge weighted by the smaller value of its ends and a sink joined
        to every seed by the seed's value, the anchor is connected at ``t`` iff a
        path from the anchor to the sink has all weights ``>= t``. The largest such
        level is the smallest weight on the anchor's path to the sink in a maximum
        spanning tree (``minimum_spanning_tree`` of the weights' ranks, reversed),
        the anchor's own value included. ``-inf`` if the anchor never reaches a seed.
        """
        if self.anchor < 0:
            return -math.inf
        n = self.n
        vals = np.full(n + 1, np.inf)
        vals[self.n_always:n] = self.values
        u = np.concatenate([np.minimum(self.rows, self.cols), self.seeds]).astype(np.int64)
        v = np.concatenate([np.maximum(self.rows, self.cols), np.full(self.seeds.size, n)]).astype(np.int64)
        key = unique((u * (n + 1) + v)[u != v])  # each edge once (a sum would change its weight)
        u, v = key // (n + 1), key % (n + 1)
        w = np.minimum(vals[u], vals[v])
        levels = unique(w)
        rank = levels.size - np.searchsorted(levels, w)  # 1 for the highest weight
        tree = minimum_spanning_tree(coo_matrix((rank.astype(np.float64), (u, v)), shape=(n + 1, n + 1)))
        _, pred = breadth_first_order(tree, n, directed=False, return_predecessors=True)
        if pred[self.anchor] < 0:
            return -math.inf
        level, x = vals[self.anchor], int(pred[self.anchor])
        while x != n:
            level = min(level, vals[x])
            x = int(pred[x])
        return float(level)

    def component(self, t: float) -> tuple[np.ndarray, list[np.ndarray]]:
        """:meth:`Composite.component` (not strict) at level ``t`` (``lo <= t <= hi``)."""
        masks = [np.zeros(shape, bool) for shape in self.shapes]
        if self.anchor < 0:
            return masks[0], masks[1:]
        active, lab = self._components(t)
        if not active[self.anchor]:
            return masks[0], masks[1:]
        good = active & (lab == lab[self.anchor])
        for mask, verts in zip(masks, self.grids):
            verts.mask(good, mask.ravel())
        return masks[0], masks[1:]


class _Vertices:
    """The band graph's vertex of every node of one grid, without a full-size array of them.

    A node in ``A`` (local label ``l > 0``) is the vertex ``lut[l]`` of its
    component; a band node (``band``, at ``at``: flat, increasing) is the vertex
    ``first + its rank in at``; any other node is absent (-1).
    """

    def __init__(self, lab: np.ndarray, lut: np.ndarray, band: np.ndarray, at: np.ndarray,
                 first: int, id_type):
        self.lab, self.lut, self.band, self.at, self.first, self.id_type = lab, lut, band, at, first, id_type

    def of(self, nodes: np.ndarray) -> np.ndarray:
        """The vertices of the nodes ``nodes`` (flat), -1 where absent."""
        v = np.take(self.lut, np.take(self.lab, nodes))
        b = np.flatnonzero(np.take(self.band, nodes))
        if b.size:
            v[b] = (self.first + np.searchsorted(self.at, nodes[b])).astype(self.id_type)
        return v

    def mask(self, good: np.ndarray, out: np.ndarray) -> None:
        """``out[node] = good[vertex of node]`` at every present node (flat ``out``)."""
        g = np.zeros(self.lut.size, bool)
        g[1:] = good[self.lut[1:]]
        _select(g, self.lab, out)
        out[self.at] = good[self.first:self.first + self.at.size]


def _lattice_edges(shape: tuple[int, ...], at: np.ndarray, verts: _Vertices):
    """The lattice edges from the nodes ``at`` (flat; band nodes) to their present neighbours.

    Every direction's neighbours are looked up at once (one :meth:`_Vertices.of`),
    the edges in the order of the directions; an edge between two band nodes once
    (from the smaller vertex: the graph is undirected).
    """
    coords = np.unravel_index(at, shape)
    own = verts.first + np.arange(at.size, dtype=verts.id_type)
    stride, src, dst = 1, [], []
    for ax in range(len(shape) - 1, -1, -1):
        for step, ok in ((stride, coords[ax] < shape[ax] - 1), (-stride, coords[ax] > 0)):
            src.append(own[ok])
            dst.append(at[ok] + step)
        stride *= shape[ax]
    if not src:
        return
    a, q = np.concatenate(src), verts.of(np.concatenate(dst))
    keep = (q >= 0) & ((q < verts.first) | (q > a))  # a component of A, or the other end once
    yield a[keep], q[keep]
