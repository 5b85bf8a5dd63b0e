"""The exact check's faster routines against their plain definitions, value for value.

* ``grid.label`` (connected-components-3d) against ``scipy.ndimage.label`` with the
  cross structure: the same labels, numbered alike (the check's figures read which
  nodes share a component, and some read the numbering's order); ``grid.dilate``
  against ``scipy.ndimage.binary_dilation``, ``grid.in_labels`` against ``np.isin``;
* ``composite.components`` against ``scipy.sparse.csgraph.connected_components``: the
  same component numbers (the band graphs' vertices are numbered by them);
* ``Tiling.tiles_of`` against each node's tile, and ``_Typed.tile_upper`` (the pocket
  suprema's neck bound) against the field at every node of each tile;
* ``BodySet._members`` (all kept members in one pass) against each member's own
  signed distance, bit for bit;
* a tile's kernel for members known to lie outside (``Tiling.outside``: no inner term)
  against the formula written out, bit for bit, and each such claim against the terms at
  every node (float64);
* the candidate heights of ``geometry.quantities``, computed on stacked edges,
  against each pair's own crossing, bit for bit, on numpy and on CasADi.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.exact.composite import components
from cagegrasp.kinematics.exact.core import _Typed
from cagegrasp.kinematics.exact.distance import OUTSIDE_MARGIN, BodySet, Primitive, Tiling, cylinder, hand_bodies
from cagegrasp.kinematics.exact.grid import cross, dilate, in_labels, label
from cagegrasp.kinematics.hand_model import hand_model


@pytest.mark.parametrize("dim", [2, 3])
def test_label_is_scipys_labelling(dim):
    """Random smooth masks, whole and as strided views: the same int32 labels and count."""
    rng = np.random.default_rng(dim)
    for _ in range(60):
        shape = tuple(int(n) for n in rng.integers(1, 28 if dim == 3 else 90, dim))
        f = ndi.gaussian_filter(rng.random(shape), rng.uniform(0.3, 3.0))
        mask = f > np.quantile(f, rng.uniform(0.05, 0.95))
        if rng.random() < 0.4:  # a view, as the crops of the composite's labellings
            mask = mask[tuple(slice(int(rng.integers(0, 2)), None) for _ in range(dim))]
        want, n = ndi.label(mask, cross(dim))
        got, m = label(mask)
        assert m == n and got.dtype == np.int32 and got.shape == mask.shape
        assert np.array_equal(got, want)
    assert label(np.zeros((3,) * dim, bool))[1] == 0


@pytest.mark.parametrize("dim", [2, 3])
def test_dilate_and_in_labels_are_scipys_and_numpys(dim):
    """Random masks (edges included, degenerate axes too): the same dilation; the same members."""
    rng = np.random.default_rng(10 + dim)
    for _ in range(40):
        shape = tuple(int(n) for n in rng.integers(1, 20, dim))
        mask = rng.random(shape) < rng.uniform(0.02, 0.6)
        assert np.array_equal(dilate(mask), ndi.binary_dilation(mask, cross(dim)))
        lab, n = label(mask)
        keys = np.unique(rng.integers(0, n + 1, int(rng.integers(0, 5))))
        assert np.array_equal(in_labels(lab, keys, n), np.isin(lab, keys))


def test_components_are_scipys():
    """Random graphs (duplicate edges, loops, isolated vertices) and long chains: the same labels."""
    rng = np.random.default_rng(4)
    for trial in range(400):
        n = int(rng.integers(1, 150))
        if trial % 4 == 0:  # a chain in a random order: the longest paths
            perm = rng.permutation(n)
            rows, cols = perm[:-1], perm[1:]
        else:
            m = int(rng.integers(0, 3 * n))
            rows, cols = rng.integers(0, n, m), rng.integers(0, n, m)
        graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(n, n))
        assert np.array_equal(components(n, rows, cols), connected_components(graph, directed=False)[1])


def test_tile_bounds_of_the_suprema_fields_hold_at_every_node():
    """For the rigid, fit and soft fields on a grid tiled by the rigid field: every node's
    value lies below its tile's bound; ``tiles_of`` marks exactly the tiles of the marked nodes."""
    bodies = hand_bodies(load_design("maeda2012"), 0.0, 50.0, 20.0)
    axes = [-40.0 + 0.29 * np.arange(45), 0.29 * np.arange(23), 20.0 + 0.29 * np.arange(61)]
    shape = tuple(len(a) for a in axes)
    tiles = bodies.rigid.tiling(axes, np.float32)
    node_tile = np.ravel_multi_index(np.meshgrid(*[np.arange(n) // t for n, t in zip(shape, tiles.t)],
                                                 indexing="ij"), tiles.nb)
    mask = np.random.default_rng(2).random(shape) < 0.01
    want = np.zeros(tiles.count, bool)
    want[node_tile[mask]] = True
    assert np.array_equal(tiles.tiles_of(mask), want)
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    for body in (bodies.rigid, bodies.effective, bodies.soft):
        field = _Typed(body, np.float32, bodies.rigid)
        bound = field.tile_upper(tiles)
        values = body.at_points(pts).reshape(shape)  # float64, unculled
        assert np.all(values <= bound[node_tile] + 1e-9)  # tol-ok: float64 rounding of the bound
        assert np.mean(values > bound[node_tile] - 2.0) > 0.05  # and not vacuous: within 2 mm somewhere
        picked = field.tile_upper(tiles, want)  # some tiles only: the same bounds (float64 rounding)
        np.testing.assert_allclose(picked, bound[want], rtol=0, atol=1e-9)  # tol-ok: float64 rounding


def _pair_by_pair(rects, discs, h_open, ops):
    """The rigid candidate heights as before the stacking: one call per pair."""
    hs = [0.0 * h_open, h_open]
    for rc in rects:
        hs += [z for _, z in rc.corners()]
    for dc in discs:
        hs += [dc.cz - dc.radius, dc.cz + dc.radius]
    for r1, r2 in itertools.combinations(rects, 2):
        for e1 in r1.inner_edges():
            for e2 in r2.inner_edges():
                hs.append(geo._line_cross(e1, e2, ops))
    for rc in rects:
        for e in rc.inner_edges():
            for dc in discs:
                hs += geo._line_arc_cross(e, dc, ops)
    for d1, d2 in itertools.combinations(discs, 2):
        hs += geo._arc_arc_cross(d1, d2, ops)
    return hs


def test_stacked_candidate_heights_are_each_pairs_own():
    """numpy over 300 poses and at one pose: the stacked candidates equal the per-pair ones bitwise."""
    design = load_design("maeda2012")
    rng = np.random.default_rng(3)
    for n in (300, 1):
        q1, q2 = np.radians(rng.uniform(-40, 40, n)), np.radians(rng.uniform(-10, 90, n))
        parts = hand_model(design).parts(q1, q2)
        soft = parts.soft(design.half_thickness + rng.uniform(0, 25, n))
        _, h_open = geo.tip_opening(parts.rigid[2], geo.NP)
        got = geo.rigid_candidate_heights(parts.rigid, parts.knuckles, h_open, geo.NP)
        want = _pair_by_pair(parts.rigid, parts.knuckles, h_open, geo.NP)
        assert len(got) == len(want)
        for a, b in zip(got, want):
            assert np.array_equal(np.broadcast_to(a, (n,)), np.broadcast_to(b, (n,)))
        got_s = geo.soft_candidate_heights(soft, geo.NP)
        want_s = [z for rc in soft for _, z in rc.corners()] + [
            geo._line_cross(e1, e2, geo.NP) for r1, r2 in itertools.combinations(soft, 2)
            for e1 in r1.inner_edges() for e2 in r2.inner_edges()]
        assert all(np.array_equal(a, b) for a, b in zip(got_s, want_s)) and len(got_s) == len(want_s)


def test_stacked_candidate_heights_on_casadi():
    """The symbolic candidates, evaluated, equal the per-pair symbolic ones and the numpy ones."""
    design = load_design("maeda2012")
    q = ca.SX.sym("q", 2)
    parts = hand_model(design).symbolic_parts(q[0], q[1])
    _, h_open = geo.tip_opening(parts.rigid[2], geo.CA)
    stacked = geo.rigid_candidate_heights(parts.rigid, parts.knuckles, h_open, geo.CA)
    got = ca.Function("got", [q], [ca.vertcat(*stacked)])
    want = ca.Function("want", [q], [ca.vertcat(*_pair_by_pair(parts.rigid, parts.knuckles, h_open, geo.CA))])
    for q1, q2 in ((0.0, 45.0), (-12.0, 30.0), (20.0, 70.0)):
        x = np.radians([q1, q2])
        g, w = np.asarray(got(x)).ravel(), np.asarray(want(x)).ravel()
        assert np.array_equal(g, w)
        num = hand_model(design).parts(np.array([x[0]]), np.array([x[1]]))
        _, h_num = geo.tip_opening(num.rigid[2], geo.NP)
        ref = np.concatenate([np.broadcast_to(v, (1,)) for v in
                              geo.rigid_candidate_heights(num.rigid, num.knuckles, h_num, geo.NP)])
        assert np.allclose(g, ref, rtol=0, atol=1e-9)  # two backends: the same heights (mm)


def _random_prims(rng, count: int, halves: tuple[float, float], spread: float) -> list[Primitive]:
    """Boxes and cylinders at random poses, centres within ``spread`` mm of the origin; every
    third axis-aligned with rounding zeros in its rotation (which signed_distance skips)."""
    prims = []
    for i in range(count):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        if i % 3 == 0:
            q = np.eye(3)[rng.permutation(3)] + rng.choice([0.0, 1e-13, -1e-13], (3, 3))
        kind = "box" if i % 2 else "cylinder"
        half = rng.uniform(*halves, 3)
        if kind == "cylinder":
            half[1] = half[0]
        prims.append(Primitive(kind, rng.uniform(-spread, spread, 3), q, half))
    return prims


def _random_members(rng) -> BodySet:
    """Ten random members (:func:`_random_prims`) and a flat palm below them."""
    prims = _random_prims(rng, 10, (1.0, 8.0), 12.0)
    prims.append(Primitive("cylinder", np.array([0.0, 0.0, -14.0]), np.eye(3), np.array([25.0, 25.0, 1.0])))
    return BodySet(tuple(prims))


def test_members_in_one_pass_are_each_members_signed_distance():
    """BodySet._members (all kept members at once) equals the minimum of each member's own
    signed_distance, bit for bit, also with rotation entries that are rounding zeros."""
    rng = np.random.default_rng(3)
    prims = _random_prims(rng, 8, (2.0, 9.0), 10.0)
    prims.append(cylinder([1.0, 2.0, -3.0], [0.0, 0.0, 1.0], 30.0, 1.5, "palm"))
    body = BodySet(tuple(prims))
    for dtype in (np.float32, np.float64):
        for shape in ((7, 5, 9), (1, 12, 3), (24, 24, 24)):
            axes = [rng.uniform(-20.0, 0.0) + rng.uniform(0.2, 1.5) * np.arange(n) for n in shape]
            coords = [a.reshape([-1 if k == i else 1 for k in range(3)]) for i, a in enumerate(axes)]
            for keep in (np.arange(len(prims)), np.sort(rng.choice(len(prims), 4, replace=False))):
                want = np.min([prims[i].signed_distance(coords, dtype) for i in keep], axis=0)
                got = body._members(keep, coords, dtype)
                assert got.dtype == dtype and np.array_equal(got, want)
                # at nodes given one by one (index arrays), as max_at_nodes asks
                idx = np.nonzero(rng.random(shape) < 0.3)
                pts = [a[i] for a, i in zip(axes, idx)]
                assert np.array_equal(body._members(keep, pts, dtype), want[idx])
    # a small grid by blocks: large blocks one member at a time, small ones all at once
    hand = hand_bodies(load_design("maeda2012"), 0.0, 45.0, 20.0).soft
    axes = [-40.0 + 0.3 * np.arange(30), 0.3 * np.arange(20), 30.0 + 0.3 * np.arange(27)]
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    for dtype in (np.float32, np.float64):
        want = hand.at_points(pts, dtype).reshape(30, 20, 27)
        assert np.array_equal(hand._evaluate_blocks(axes, dtype), want)



def _terms(prim: Primitive, pts: np.ndarray) -> np.ndarray:
    """The terms ``q_i`` of the member's formula at points ``(n, 3)``, float64: ``(n, 3)`` or ``(n, 2)``."""
    u = (pts - prim.centre) @ prim.rotation
    if prim.kind == "box":
        return np.abs(u) - prim.half
    return np.stack([np.hypot(u[:, 0], u[:, 1]) - prim.half[0], np.abs(u[:, 2]) - prim.half[2]], axis=1)


def _formula(prim: Primitive, coords, dtype) -> np.ndarray:
    """The signed distance of distance.py's formula written out term by term, in the order
    the kernel computes it (``u = R^T (p - c)`` summed over the nonzero rotation entries)."""
    d = [np.asarray(x, dtype) - dtype(c) for x, c in zip(coords, prim.centre)]
    u = []
    for i in range(3):
        terms = [dtype(prim.rotation[j, i]) * d[j] for j in range(3) if abs(prim.rotation[j, i]) > 1e-12]
        acc = terms[0]
        for t in terms[1:]:
            acc = acc + t
        u.append(acc)
    if prim.kind == "box":
        q = [np.abs(u[i]) - dtype(prim.half[i]) for i in range(3)]
    else:
        q = [np.sqrt(u[0] * u[0] + u[1] * u[1]) - dtype(prim.half[0]), np.abs(u[2]) - dtype(prim.half[2])]
    out2 = np.maximum(q[0], dtype(0)) ** 2
    for qi in q[1:]:
        out2 = out2 + np.maximum(qi, dtype(0)) ** 2
    inner = q[0]
    for qi in q[1:]:
        inner = np.maximum(inner, qi)
    return np.sqrt(out2) + np.minimum(inner, dtype(0))


def test_members_outside_give_the_same_values_and_are_outside_at_every_node():
    """Per tile and kept member: where the tiling says the member lies outside, some term is
    positive at every node (float64, with margin), and the kernel without the inner term
    returns the formula's float32 values bit for bit (as does the whole formula everywhere);
    the tiled field is the unculled minimum of the formula's values."""
    rng = np.random.default_rng(7)
    body = _random_members(rng)
    claims = [0, 0]  # (outside, not outside) pairs checked
    for spacing in (0.3, 0.9, 2.5):
        axes = [rng.uniform(-30.0, -20.0) + spacing * np.arange(int(48 / spacing)) for _ in range(3)]
        tiles = Tiling(body, axes, np.float32)
        grids = [t.reshape(t.shape[0], -1) for t in tiles.tiles]
        idx = np.unravel_index(np.arange(tiles.count), tiles.nb)
        for i, prim in enumerate(body.primitives):
            kept = np.flatnonzero(tiles.keep[:, i])
            for t in rng.choice(kept, min(40, kept.size), replace=False):
                x, y, z = (grids[a][idx[a][t]] for a in range(3))
                coords = [x[:, None, None], y[None, :, None], z[None, None, :]]
                pts = np.stack([g.ravel() for g in np.meshgrid(x, y, z, indexing="ij")], axis=1)
                want = np.broadcast_to(_formula(prim, coords, np.float32), (len(x), len(y), len(z)))
                assert np.array_equal(np.broadcast_to(prim.signed_distance(coords, np.float32), want.shape), want)
                outside = bool(tiles.outside[t, i])
                claims[0 if outside else 1] += 1
                if outside:
                    assert np.all(_terms(prim, pts).max(axis=1) > 0.5 * OUTSIDE_MARGIN)
                    got = prim.signed_distance(coords, np.float32, True)
                    assert np.array_equal(np.broadcast_to(got, want.shape), want)
        grid = [a.reshape([-1 if k == j else 1 for k in range(3)]) for j, a in enumerate(axes)]
        plain = np.min(np.broadcast_arrays(*[_formula(p, grid, np.float32) for p in body.primitives]), axis=0)
        assert np.array_equal(tiles.values(), plain)
    assert min(claims) > 50  # both kernels are checked many times
