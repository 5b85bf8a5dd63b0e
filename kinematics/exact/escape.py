"""Escape values, necks and pocket suprema on grids, with error bounds (mm).

The three numerical steps of the exact checker (docs/geometry.md section 6):

* :func:`escape_field`: the bottleneck value of every node of one grid by
  grayscale morphological reconstruction (``skimage.morphology.reconstruction``,
  ``method="dilation"``): the seed is the field on the distant nodes and the
  lowest value elsewhere, the mask is the field, the footprint the
  6-neighbourhood. Reconstruction by dilation is the largest function below the
  mask that agrees with the seed where the seed is set and has no regional
  maximum elsewhere, i.e. at node ``p`` the largest ``t`` such that ``p`` reaches
  a distant node through nodes with field ``>= t``: the bottleneck value.
  :func:`escape_value` gives it at one node (the cage's anchor) by a bisection
  over the field's values, each step one labelling.
* :func:`neck_boxes`: where the escape routes of the anchor cross the band of
  levels that the coarse grid cannot resolve (the saddles), so that only there
  a fine grid is laid (:class:`cagegrasp.kinematics.exact.composite.Composite`).
* :func:`pocket_sup`: the supremum of a field over the cage pocket, coarse, then
  on fine boxes around the candidates for the maximum. If every point of the
  pocket lies within ``b`` of a node that is kept as a candidate, the supremum
  lies within ``[max over nodes known to be in the pocket, max over candidates + b]``
  (1-Lipschitz field), with ``b = h sqrt(d)/2`` for fine and ``H sqrt(d)/2`` for
  coarse nodes.
"""

from __future__ import annotations

import math
from typing import Protocol, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from skimage.morphology import reconstruction

from cagegrasp.kinematics.exact.composite import Composite
from cagegrasp.kinematics.exact.grid import Grid, bounding_box, cross, dilate, in_labels, label, open_faces, unique
from cagegrasp.tolerances import FP_SLACK


class Field(Protocol):
    """A distance field (mm): on the grid of ``axes`` and at points ``(n, 3)``."""

    def evaluate(self, axes: Sequence[np.ndarray]) -> np.ndarray: ...

    def at_points(self, points: np.ndarray) -> np.ndarray: ...

    def at_nodes(self, axes: Sequence[np.ndarray], mask: np.ndarray) -> np.ndarray: ...

    def max_at_nodes(self, axes: Sequence[np.ndarray], mask: np.ndarray, floor: float
                     ) -> tuple[float, tuple[int, ...] | None]: ...

    def evaluate_over(self, base_values: np.ndarray, axes: Sequence[np.ndarray]) -> np.ndarray: ...

#: Neck detection: a node is on a route if its route length (coarse steps) is
#: within NECK_SLACK of the route length at the nearest bisector node.
NECK_SLACK = 4

#: :func:`escape_value` finishes on the band graph once this many values are left.
ESCAPE_BAND = 1024


def escape_field(f: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Bottleneck value of every node: reconstruction by dilation of the seeded field."""
    low = f.min()
    seed = np.where(seeds, f, low)
    return reconstruction(seed, f, method="dilation", footprint=cross(f.ndim)).astype(f.dtype)


def escape_value(f: np.ndarray, seeds: np.ndarray, index: tuple[int, ...]) -> float:
    """The bottleneck value of one node: :func:`escape_field` at ``index``, without the field.

    The value is the largest ``t`` such that the node reaches a seed through nodes
    with ``f >= t``; it is one of the values of ``f`` (the path's lowest node), at
    most ``f`` at the node, and connectivity only shrinks as ``t`` grows, so a
    bisection over the sorted distinct values of ``f`` finds it exactly: about
    ``log2(nodes)`` labellings instead of sorting and flooding the whole grid.
    With no seed it is the lowest value, as the reconstruction gives. The search
    starts at a level known to be reached (:func:`line_level`); if the next value
    is not reached, that level is the answer, else the search moves up by
    doubling steps of ESCAPE_BAND values until one is not reached. Once the
    values left are at most ESCAPE_BAND, the largest one reached is found in one
    pass on the band graph of the nodes between them
    (:meth:`~cagegrasp.kinematics.exact.composite.Composite.band_bottleneck`: a
    value of ``f``, the one the bisection would end on).
    """
    top = f[tuple(index)]
    comp = Composite(Grid(np.zeros(f.ndim), 1.0, f.shape), f, seeds, [], None, None, index, 0.0)
    # the labels of the last level not reached: the band graph's at its top (``hi`` only
    # moves down, to the level just found not reached), so one labelling is kept, not all
    not_reached = {}

    def reaches(v) -> bool:
        labels = comp._labels((f, []), v, False)
        if comp._connected(labels):
            return True
        not_reached.clear()
        not_reached[float(v)] = labels
        return False

    line = line_level(f, seeds, index)
    if line is not None:  # reached (the nodes of that line); often the answer: the next value decides it
        above = f[(f > line) & (f <= top)]
        if not above.size:
            return float(line)
        nxt = above.min()
        if not reaches(nxt):
            return float(line)
        line = nxt  # reached
    values = unique(f[f <= top])
    lo, hi = 0, values.size  # reaches(values[lo]) unless there is no seed; not values[hi]
    step = 0  # > 0: moving up from a level reached along a grid line
    if line is not None:
        lo, step = int(np.searchsorted(values, line)), ESCAPE_BAND
    elif not reaches(values[0]):
        return float(values[0])
    while hi - lo > 1:
        if hi - lo <= ESCAPE_BAND and hi < values.size:  # the rest in one pass on the band
            return float(comp.band_bottleneck((f, []), values[lo], values[hi],
                                              not_reached.get(float(values[hi]))))
        mid = lo + step if 0 < step < hi - lo else (lo + hi) // 2
        if reaches(values[mid]):
            lo, step = mid, 2 * step
        else:
            hi, step = mid, 0
    return float(values[lo])


def line_level(f: np.ndarray, seeds: np.ndarray, index: tuple[int, ...]) -> float | None:
    """A level at which ``index`` reaches a seed along one grid line (the highest such), or None.

    Along each axis, both ways, the nodes from ``index`` to the first seed are a
    path: it reaches the seed at the level of its lowest node.
    """
    best = None
    for ax in range(f.ndim):
        for way in (slice(index[ax], None), slice(index[ax], None, -1)):
            at = tuple(way if i == ax else index[i] for i in range(f.ndim))
            hit = np.flatnonzero(seeds[at])
            if hit.size:
                level = f[at][:hit[0] + 1].min()
                best = level if best is None else max(best, level)
    return best


def component_of(mask: np.ndarray, index: tuple[int, ...], struct: np.ndarray | None = None) -> np.ndarray:
    """The 6-connected component of ``mask`` containing node ``index`` (empty if not in it)."""
    lab, _ = label(mask) if struct is None else ndi.label(mask, struct)
    key = lab[tuple(index)]
    return (lab == key) if key > 0 else np.zeros(mask.shape, bool)


def seeded(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The union of the 6-connected components of ``mask`` that contain a seed."""
    lab, n = label(mask)
    keys = unique(lab[seeds & mask])
    return in_labels(lab, keys[keys > 0], n)


def _lattice_graph(nodes: np.ndarray, inner: np.ndarray):
    """Unit-weight graph of the 6-neighbour edges between ``nodes`` with an end in ``inner``.

    Returns ``(csr graph, index map flat node -> graph node or -1)``.
    """
    shape = nodes.shape
    flat = np.flatnonzero(nodes)
    index = -np.ones(nodes.size, np.int64)
    index[flat] = np.arange(flat.size)
    coords = np.unravel_index(flat, shape)
    rows, cols = [], []
    for ax in range(len(shape)):
        ok = coords[ax] < shape[ax] - 1  # the neighbour one step up the axis is on the grid
        a = flat[ok]
        b = a + int(np.prod(shape[ax + 1:], dtype=np.int64))
        keep = nodes.ravel()[b] & (inner.ravel()[a] | inner.ravel()[b])
        rows.append(index[a[keep]])
        cols.append(index[b[keep]])
    r, c = np.concatenate(rows), np.concatenate(cols)
    g = coo_matrix((np.ones(r.size), (r, c)), shape=(flat.size, flat.size)).tocsr()
    return g, index


def _distance(g, index, sources: np.ndarray, owners: bool = False):
    """Steps from ``sources`` (inf where unreachable) and, if asked, the nearest source."""
    shape = sources.shape
    src = index[np.flatnonzero(sources)]
    src = src[src >= 0]  # sources off the graph reach nothing
    dist = np.full(sources.size, np.inf)
    owner = np.full(sources.size, -1, np.int64)
    flat = np.flatnonzero(index >= 0)
    if src.size:
        if owners:
            d, _, s = dijkstra(g, directed=False, indices=src, min_only=True,
                               return_predecessors=True)
            owner[flat] = np.where(s >= 0, flat[np.maximum(s, 0)], -1)
        else:
            d = dijkstra(g, directed=False, indices=src, min_only=True)
        dist[flat] = d
    return dist.reshape(shape), owner.reshape(shape)


def neck_boxes(f: np.ndarray, seeds: np.ndarray, anchor: tuple[int, ...], t_lo: float, t_hi: float,
               margin: int, max_boxes: int = 16) -> list[tuple[np.ndarray, np.ndarray]]:
    """Boxes (coarse node index ranges) around the anchor's escape routes in a band.

    ``K`` is the anchor's component of ``{f >= t_hi}`` (the pocket above the band;
    it reaches no seed), ``O`` the seeded components of ``{f >= t_hi}`` and the
    seeds in the band, ``M`` the other nodes with ``f >= t_lo``. A route is a path
    from ``K`` to ``O`` through ``M``. With ``dK``, ``dO`` the step distances to
    ``K`` and ``O`` through ``M``, a route's middle lies on the *bisector*
    ``|dK - dO| <= 1``, which meets ``M`` only across the necks (the shells of ``M``
    along ``K`` or along ``O`` are far from the other side). A node belongs to a
    route if ``dK + dO`` exceeds its value at the nearest bisector node by at most
    NECK_SLACK steps. The boxes are the bounding boxes of those nodes' 26-connected
    groups, grown by ``margin`` nodes and merged where they touch. Only the
    efficiency of the refinement depends on this choice: the bounds of
    :class:`~cagegrasp.kinematics.exact.composite.Composite` hold for any boxes.

    Returns:
        ``[(lo, hi, sigma)]``, highest first: ``sigma`` is the largest field value
        on the group's bisector nodes, the coarse estimate of its route's saddle.
    """
    shape = np.array(f.shape)
    hi_set = f >= t_hi
    lab, n = label(hi_set)  # component_of and seeded, from one labelling
    key = lab[tuple(anchor)]
    K = (lab == key) if key > 0 else np.zeros(f.shape, bool)
    if not K.any():
        K[tuple(anchor)] = True
    keys = unique(lab[seeds & hi_set])
    outer = (in_labels(lab, keys[keys > 0], n) | (seeds & (f >= t_lo))) & ~K
    M = (f >= t_lo) & ~K & ~outer
    if not M.any():
        return []
    # the graph's edges have an end in M: its vertices are M and the nodes next to M,
    # all in M's bounding box grown by one node (``crop``; the same graph, renumbered
    # in the same order)
    crop = bounding_box(M, 1)
    start = np.array([c.start for c in crop])
    M, K, outer, fc = M[crop], K[crop], outer[crop], f[crop]
    near = dilate(M) & (K | outer)
    g, index = _lattice_graph(M | near, M)
    dK, _ = _distance(g, index, K)
    dO, _ = _distance(g, index, outer)
    D = np.where(M, dK + dO, np.inf)
    route = np.isfinite(D)
    bis = route.copy()
    bis[route] = np.abs(dK[route] - dO[route]) <= 1.0
    if not bis.any():
        return []
    gm, im = _lattice_graph(route, route)
    _, owner = _distance(gm, im, bis, owners=True)
    has = route & (owner >= 0)
    ref = np.full(M.shape, np.inf)
    ref[has] = D.ravel()[owner[has]]
    N = has & (D <= ref + NECK_SLACK)
    lab, _ = ndi.label(N, np.ones((3,) * f.ndim, bool))
    boxes = []
    for i, sl in enumerate(ndi.find_objects(lab)):
        lo = start + np.array([s.start for s in sl]) - margin
        hi = start + np.array([s.stop - 1 for s in sl]) + margin
        part = (lab[sl] == i + 1) & bis[sl]
        sigma = float(fc[sl][part].max()) if part.any() else float(fc[sl][lab[sl] == i + 1].max())
        boxes.append((np.maximum(lo, 0), np.minimum(hi, shape - 1), sigma))
    boxes.sort(key=lambda b: -b[2])
    return boxes[:max_boxes]


def merge_boxes(boxes: Sequence[tuple[ArrayLike, ArrayLike]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Merge boxes (inclusive node ranges) that overlap or touch, until none do."""
    boxes = [(np.array(a), np.array(b)) for a, b in boxes]
    changed = True
    while changed:
        changed = False
        out = []
        while boxes:
            lo, hi = boxes.pop()
            i = 0
            while i < len(boxes):
                lo2, hi2 = boxes[i]
                if np.all(lo <= hi2 + 1) and np.all(lo2 <= hi + 1):
                    lo, hi = np.minimum(lo, lo2), np.maximum(hi, hi2)
                    boxes.pop(i)
                    changed = True
                else:
                    i += 1
            out.append((lo, hi))
        boxes = out
    # degenerate boxes (a single node along an axis) get one cell
    fixed = []
    for lo, hi in boxes:
        hi = np.where(hi == lo, hi + 1, hi)
        fixed.append((lo, hi))
    return fixed


def _known_in_pocket(ff: np.ndarray, g: Grid, certain: np.ndarray, blo, bhi, k: int,
                     escape_hi: float, fp: float) -> np.ndarray | None:
    """The nodes of a pocket box joined to a certain coarse node through ``f - h/2 > U``.

    None when there are none.
    """
    ok = ff - np.float32(0.5 * g.h + fp) > escape_hi
    flab, n = label(ok)
    sub = certain[tuple(slice(a, z + 1) for a, z in zip(blo, bhi))]
    keys = unique(flab[tuple(slice(None, None, k) for _ in range(ff.ndim))][sub])
    keys = keys[keys > 0]
    return in_labels(flab, keys, n) if keys.size else None


def _masked_max(values: np.ndarray, mask: np.ndarray) -> np.float32 | float:
    """The largest value at the masked nodes (their own dtype), ``-inf`` if none."""
    if not mask.any():
        return -math.inf
    return np.max(values, where=mask, initial=-np.inf)


def _neck_g_tops(necks: list, g_field: Field, cache: dict) -> list[float]:
    """Per neck: a bound of ``g`` at every zone node (its tiles' bounds, plus twice FP_SLACK's
    float32 allowance, far above the float64 rounding of a value), ``inf`` without a tiling.

    The zone holds the certain nodes, so no neck node selected can exceed it: a neck
    whose bound lies below the level asked is not searched, as
    :meth:`~cagegrasp.kinematics.exact.distance.BodySet.max_at_nodes` would find no
    value above that level there.
    """
    if "zone_tiles" not in cache:  # the tiles holding zone nodes, shared by the fields of one pocket
        cache["zone_tiles"] = [None if tiles is None else tiles.tiles_of(z_n) for _, _, z_n, _, tiles in necks]
    out = []
    for (_, _, _, _, tiles), held in zip(necks, cache["zone_tiles"]):
        if tiles is None or not hasattr(g_field, "tile_upper"):
            out.append(math.inf)
        elif not held.any():  # no zone node there: nothing is selected
            out.append(-math.inf)
        else:
            out.append(float(g_field.tile_upper(tiles, held).max()) + 2.0 * FP_SLACK["float32"])
    return out


def pocket_sup(coarse: Grid, g_c: np.ndarray, zone: np.ndarray, certain: np.ndarray,
               necks: list, g_field: Field, f_field: Field, k: int, escape_hi: float, fp: float,
               max_nodes: int = 2_000_000, cache: dict | None = None) -> dict:
    """Bounds of ``sup g`` over the cage pocket ``Q``, refined on fine boxes.

    Args:
        coarse: the coarse grid; g_c the field ``g`` (``g <= f``) on it.
        zone: coarse nodes of the anchor's component of ``{w+ >= U}`` in the
            composite graph; together with the fine nodes of that component in
            the neck boxes (``necks``) they hold the nearest node of every point of
            ``Q`` (a path inside ``Q`` maps to a path of such nodes).
        certain: coarse nodes known to lie in ``Q``.
        necks: ``[(grid, f on it, zone mask, certain mask, tiling)]`` for the neck boxes
            (``tiling``: the field's tiling of the grid, or None).
        g_field, f_field: ``g`` and the pocket's own field ``f`` (``.evaluate(axes)``,
            ``.at_points(points)``, ``.at_nodes(axes, mask)``: at the masked nodes
            of a grid, float64); ``g_field.evaluate_over(f_values, axes)`` gives ``g``
            from ``f``'s values on the same nodes (``g``'s bodies contain ``f``'s).
        k: subdivision of the boxes laid around the candidates for the maximum.
        escape_hi: ``U``; a fine node joined to a certain node through fine nodes with
            ``f - h/2 > U`` lies in ``Q``.
        cache: a dict shared by the calls for the fields of one pocket (the same
            ``zone``, ``certain``, ``f_field`` and ``escape_hi``): ``f`` on a pocket
            box and its nodes known in ``Q`` are kept for the next call, which
            often lays the same box (the last box only); ``f``'s largest value on
            each neck's certain and zone nodes; the zone's bounding box.

    Returns:
        ``{"lo", "hi", "boxes", "nodes", "k", "witness"}`` with ``lo <= sup_Q g <= hi``:
        ``lo`` is ``g`` at a node known to be in ``Q`` (``witness``, its coordinates,
        mm); ``hi`` the largest ``g + b`` over the fine nodes of the boxes and the
        zone nodes outside them.
    """
    bH = coarse.cover
    cache = {} if cache is None else cache
    if not zone.any() and not any(z.any() for _, _, z, _, _ in necks):
        return {"lo": -math.inf, "hi": -math.inf, "boxes": 0, "nodes": 0, "k": k, "witness": None}
    witness = None
    if certain.any():
        at = np.flatnonzero(certain)  # the first largest in C order, as argmax over the mask
        idx = np.unravel_index(int(at[np.argmax(g_c.ravel()[at])]), g_c.shape)
        lo = float(g_c[idx]) - fp  # fp: float32 values
        witness = coarse.point(idx)
    else:
        lo = -math.inf
    if "necks" not in cache:  # f's largest value on each neck's certain and zone nodes
        cache["necks"] = [(_masked_max(f_n, c_n), _masked_max(f_n, z_n)) for _, f_n, z_n, c_n, _ in necks]
    tops = cache["necks"]
    g_tops = _neck_g_tops(necks, g_field, cache)
    # the certain neck nodes where g (<= f) could raise lo
    for (grid, f_n, _, c_n, _), (c_top, _), g_top in zip(necks, tops, g_tops):
        if not c_top > lo or g_top < lo:  # no node with f > lo (the comparison of the nodes' own), or g
            continue
        sel = c_n & (f_n > lo)
        if sel.any():
            m, j = g_field.max_at_nodes(grid.axes(), sel, lo)
            if m > lo:
                lo, witness = m, np.array([a[i] for a, i in zip(grid.axes(), j)])
    cand = zone & (g_c + bH + fp > lo)
    top = np.array(g_c.shape) - 1
    boxes = []
    if cand.any():  # labelled on the zone's bounding box (the same groups, in the same order)
        if "zone_box" not in cache:
            cache["zone_box"] = bounding_box(zone)
        crop = cache["zone_box"]
        start = np.array([c.start for c in crop])
        lab, _ = ndi.label(cand[crop], np.ones((3,) * g_c.ndim, bool))
        boxes = merge_boxes([(np.maximum(start + np.array([s.start for s in sl]) - 1, 0),
                              np.minimum(start + np.array([s.stop for s in sl]), top))
                             for sl in ndi.find_objects(lab)])
    size = lambda k: sum(int(np.prod((b[1] - b[0]).astype(np.int64) * k + 1)) for b in boxes)  # noqa: E731
    if k > 1 and size(k) > max_nodes:  # the largest k that fits (bisection; size grows with k)
        lo, hi = 1, k
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if size(mid) <= max_nodes else (lo, mid)
        k = lo
    inside = np.zeros(g_c.shape, bool)
    hi, nodes = -math.inf, 0
    for blo, bhi in boxes:
        g = coarse.box(blo, bhi, k)
        axes = g.axes()
        key = (tuple(int(v) for v in blo), tuple(int(v) for v in bhi), k)
        if cache.get("box", (None,))[0] != key:  # f and the nodes known in Q depend only on the box
            ff = f_field.evaluate(axes)  # one box kept: the last one evaluated
            cache["box"] = (key, ff, _known_in_pocket(ff, g, certain, blo, bhi, k, escape_hi, fp))
        _, ff, in_q = cache["box"]
        gf = g_field.evaluate_over(ff, axes)  # g's bodies contain f's
        nodes += g.size
        inner = np.ones(tuple(bhi - blo + 1), bool)  # coarse nodes the box covers
        for axis, side in open_faces(blo, bhi, g_c.shape):
            sl = [slice(None)] * g_c.ndim
            sl[axis] = 0 if side == 0 else -1
            inner[tuple(sl)] = False
        inside[tuple(slice(a, z + 1) for a, z in zip(blo, bhi))] |= inner
        hi = max(hi, float(gf.max()) + g.cover + fp)
        if in_q is not None:
            masked = np.where(in_q, gf, -np.inf)
            j = np.unravel_index(int(np.argmax(masked)), masked.shape)
            if float(masked[j]) - fp > lo:
                lo, witness = float(masked[j]) - fp, g.point(j)
    rest = zone & ~inside
    if rest.any():
        hi = max(hi, float(g_c[rest].max()) + bH + fp)
    for (grid, f_n, z_n, _, _), (_, z_top), g_top in zip(necks, tops, g_tops):  # g <= f; only where f could raise hi
        if not z_top + np.float32(grid.cover + fp) > hi:  # float32 sums are monotone: none would
            continue
        if g_top < hi - grid.cover - fp:  # nor could g
            continue
        sel = z_n & (f_n + np.float32(grid.cover + fp) > hi)
        if sel.any():  # the maximum matters only if it raises hi
            m, _ = g_field.max_at_nodes(grid.axes(), sel, hi - grid.cover - fp)
            hi = max(hi, m + grid.cover + fp)
    return {"lo": lo, "hi": hi, "boxes": len(boxes), "nodes": nodes, "k": k,
            "witness": None if witness is None else tuple(float(v) for v in np.ravel(witness))}
