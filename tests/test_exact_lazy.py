"""Lazily evaluated neck boxes: the same answers as the whole field, at every level asked.

The composite graph of the exact check evaluates a neck box's tiles only where
the weights could reach the levels asked (kinematics/exact/composite.py,
``Composite.prepare``). These tests compare it with the plain composite, whose
boxes are evaluated whole, and the tiles with the pointwise field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.exact.composite import Composite
from cagegrasp.kinematics.exact.core import _LazyCoarse
from cagegrasp.kinematics.exact.distance import TILE, hand_bodies, tile_length
from cagegrasp.kinematics.exact.escape import escape_value, line_level, neck_boxes
from cagegrasp.kinematics.exact.grid import Grid
from cagegrasp.kinematics.exact.hand import hand_problem
from cagegrasp.tolerances import FP_SLACK


def test_tile_length_is_the_fewest_tiles_of_equal_length():
    """At most TILE nodes a tile, as few tiles as that allows, padding under one node a tile."""
    for n in range(1, 200):
        t = tile_length(n)
        tiles = math.ceil(n / t)
        assert 1 <= t <= TILE and tiles == math.ceil(n / TILE)
        assert 0 <= tiles * t - n < tiles


@pytest.mark.parametrize("counts, t", [((43, 30, 37), [8, 8, 8]), ((17, 30, 41), [6, 8, 7])])
def test_tiles_left_out_then_filled_are_the_pointwise_field(counts, t):
    """Tiling.values with tiles skipped is -inf there and the field elsewhere; fill completes it.

    Tiles of at most TILE nodes per axis, as even as possible: 43 nodes -> 6 tiles of 8,
    17 -> 3 of 6 (18 nodes, one padded), 41 -> 6 of 7 (42).
    """
    bodies = hand_bodies(load_design("maeda2012"), 0.0, 45.0, 20.0)
    rng = np.random.default_rng(5)
    axes = [-55.0 + 0.37 * np.arange(counts[0]), 0.37 * np.arange(counts[1]),
            25.0 + 0.37 * np.arange(counts[2])]
    shape = tuple(len(a) for a in axes)
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    want = bodies.rigid.at_points(pts, np.float32).reshape(shape)  # unculled, pointwise
    tiles = bodies.rigid.tiling(axes, np.float32)
    assert tiles.t == t and tiles.nb == [math.ceil(n / m) for n, m in zip(counts, t)]
    # every node's value lies below its tile's bound (the bound before rounding)
    node_tile = np.ravel_multi_index(np.meshgrid(*[np.arange(n) // t for n, t in zip(shape, tiles.t)],
                                                 indexing="ij"), tiles.nb)
    assert np.all(want <= tiles.upper[node_tile] + FP_SLACK["float32"])
    skip = rng.random(tiles.count) < 0.5
    got = tiles.values(skip=skip)
    assert got.flags.c_contiguous and got.shape == shape
    assert np.array_equal(np.isneginf(got), skip[node_tile])
    assert np.array_equal(got[~skip[node_tile]], want[~skip[node_tile]])
    first = np.flatnonzero(skip)[::2]
    tiles.fill(got, first)
    skip[first] = False
    assert np.array_equal(np.isneginf(got), skip[node_tile])
    tiles.fill(got, np.flatnonzero(skip))
    assert np.array_equal(got, want)
    some = rng.choice(got.size, 200, replace=False)
    assert np.array_equal(tiles.at_nodes(np.sort(some)), want.ravel()[np.sort(some)])


@pytest.fixture(scope="module")
def cage():
    """A hand cage's coarse grid, field, seeds, anchor, e* and a neck box laid at k = 4."""
    p = hand_problem(load_design("maeda2012"), 0.0, 45.0, 20.0)
    H = 3.0
    lower = np.asarray(p.lower) - H * np.asarray(p.margin_low)
    upper = np.asarray(p.upper) + H * np.asarray(p.margin_high)
    coarse = Grid.aligned(p.anchor, lower, upper, H)
    a = tuple(int(i) for i in np.rint((np.asarray(p.anchor) - coarse.origin) / H))
    f_c = p.rigid.evaluate(coarse.axes(), np.float32)
    seeds_c = p.seeds(coarse, f_c)
    e = escape_value(f_c, seeds_c, a)
    raw = neck_boxes(f_c, seeds_c, a, e - 2.0 * H, e + 0.6 * H, margin=2)
    boxes = [(lo, hi, 4) for lo, hi, _ in raw[:1]]
    return p, coarse, f_c, seeds_c, a, e, boxes


def _tight(tiles):
    """A Tiling whose bounds are its tiles' own largest values: the worst case for the guards."""
    t = tiles.t
    full = np.full([b * m for b, m in zip(tiles.nb, t)], -np.inf)
    n0, n1, n2 = tiles.n
    full[:n0, :n1, :n2] = tiles.values()
    nb = tiles.nb
    tiles.upper = full.reshape(nb[0], t[0], nb[1], t[1], nb[2], t[2]).max(axis=(1, 3, 5)).ravel()
    return tiles


def _near_seeds(rule):
    """A seed rule that also depends on the field near the bodies (0 < f < 3 mm)."""
    return lambda grid, f: rule(grid, f) | ((f > 0.0) & (f < 3.0))


def _composite(cage, lazy: bool, floors=None, lazy_boxes: bool = True, tight: bool = False, ceilings=None):
    """The cage's composite: boxes and coarse field whole, or lazy (the coarse field
    first down to a_H + b_H + H below its line level, as the check lays it). ``tight``:
    exact tile bounds and seeds near the bodies (where tiles are left out)."""
    p, coarse, f_c, seeds_c, a, e, boxes = cage
    rule = _near_seeds(p.seeds) if tight else p.seeds
    seeds_c = rule(coarse, f_c)
    tiling, lazy_c = None, None
    if lazy:
        make = _tight if tight else (lambda t: t)
        if lazy_boxes:
            tiling = lambda ax: make(p.rigid.tiling(ax, np.float32))  # noqa: E731
        lazy_c = _LazyCoarse(make(p.rigid.tiling(coarse.axes(), np.float32)), coarse, rule, a,
                             coarse.edge_loss + coarse.cover + coarse.h)
        assert lazy_c.todo.mean() > 0.3
        assert not tight or not np.array_equal(lazy_c.seeds, seeds_c)  # seeds among the tiles left out
        f_c, seeds_c = lazy_c.f, lazy_c.seeds
    return Composite(coarse, f_c, seeds_c, boxes, lambda ax: p.rigid.evaluate(ax, np.float32),
                     rule, a, FP_SLACK["float32"], tiling=tiling, floors=floors, coarse_tiles=lazy_c,
                     ceilings=ceilings)


def test_lazy_coarse_field_is_the_field_where_asked(cage):
    """_LazyCoarse: the field on the evaluated tiles, -inf only where it lies below the level
    prepared; the same line level and seeds there; prepare(-inf) gives the whole field."""
    p, coarse, f_c, seeds_c, a, e, _ = cage
    line = line_level(f_c, seeds_c, a)
    assert line is not None and line <= e
    for margin in (0.5, 4.0):
        lazy = _LazyCoarse(p.rigid.tiling(coarse.axes(), np.float32), coarse, p.seeds, a, margin)
        out = np.isneginf(lazy.f)
        assert 0.2 < out.mean() < 0.9
        assert np.array_equal(lazy.f[~out], f_c[~out]) and np.all(f_c[out] < line - margin)
        assert np.all(f_c[out] <= lazy.floor()) and lazy.floor() < line - margin
        assert np.array_equal(lazy.seeds[~out], seeds_c[~out])
        assert line_level(lazy.f, lazy.seeds, a) == line
        assert escape_value(lazy.f, lazy.seeds, a) == e
        assert lazy.prepare(-math.inf) and not lazy.prepare(-math.inf)
        assert np.array_equal(lazy.f, f_c) and np.array_equal(lazy.seeds, seeds_c)


def _same_answers(lazy, w_lazy, whole, w_whole, t):
    """``connected`` and both ``component``s of two composites agree at level ``t``."""
    assert lazy.connected(w_lazy, t) == whole.connected(w_whole, t), (w_lazy.side, t)
    for strict in (False, True):
        got = lazy.component(w_lazy, t, strict=strict)
        want = whole.component(w_whole, t, strict=strict)
        assert np.array_equal(got[0], want[0])
        assert all(np.array_equal(x, y) for x, y in zip(got[1], want[1]))


@pytest.mark.parametrize("lazy_boxes, tight", [(True, False), (True, True), (False, True)])
def test_lazy_boxes_answer_as_whole_boxes(cage, lazy_boxes, tight):
    """Connectivity, components and both bottlenecks of a lazy composite equal the whole one's.

    Levels at and above the first floors (answered without evaluating more), then
    lower ones (each evaluates the tiles it needs first), both sides, in an order
    that goes down and up again; lazy boxes and coarse field, or the coarse field alone;
    the tiles' own bounds, or their exact largest values with seeds where tiles are left out.
    """
    e = cage[5]
    whole = _composite(cage, lazy=False, tight=tight)
    assert whole.boxes and whole.boxes[0]["grid"].size > 20_000
    floors = {"lower": e - 0.3, "upper": e + 0.2}
    lazy = _composite(cage, lazy=True, floors=floors, lazy_boxes=lazy_boxes, tight=tight)
    assert (lazy.boxes[0]["lazy"] is not None) == lazy_boxes
    todo0 = lazy.boxes[0]["lazy"]["todo"].copy() if lazy_boxes else None
    todo_c0 = lazy.coarse_tiles.todo.sum()
    assert not lazy_boxes or 0.2 < todo0.mean() < 0.95  # tiles left out and tiles evaluated
    w_whole = {side: whole.weights(side) for side in ("lower", "upper")}
    w_lazy = {side: lazy.weights(side) for side in ("lower", "upper")}
    for side in ("lower", "upper"):
        assert w_lazy[side].floor < floors[side]  # every tile that could reach the floor is evaluated
    levels = [e + 0.8, e + 0.2, e - 0.3, e + 0.05, e - 1.0, e + 0.4, e - 2.5, e - 0.6, e - 6.0, e + 0.1,
              e - 12.0, e - 30.0]
    for t in levels:
        for side in ("lower", "upper"):
            _same_answers(lazy, w_lazy[side], whole, w_whole[side], t)
    assert not lazy_boxes or lazy.boxes[0]["lazy"]["todo"].sum() < todo0.sum()  # the low levels evaluated more
    assert lazy.coarse_tiles.todo.sum() < todo_c0  # (the coarse field too)
    assert w_lazy["lower"].floor < e - 30.0 and w_lazy["upper"].floor < e - 30.0
    known = ~np.isneginf(lazy.f_c.ravel())  # the seeds of the tiles added, none elsewhere
    assert np.array_equal(lazy._seed_flat_c, whole._seed_flat_c[known[whole._seed_flat_c]])
    # the weights made at first are exact above the floor they carry (rewritten when a
    # lower level was asked), and absent (-inf) or exact below it
    for side in ("lower", "upper"):
        got, want = w_lazy[side][1][0], w_whole[side][1][0]
        above = want > w_lazy[side].floor
        assert above.mean() > 0.2 and np.array_equal(got[above], want[above])
        assert np.all(np.isneginf(got[~above]) | (got[~above] == want[~above]))
    # fresh bisections (with guesses) give the same brackets; then the whole field
    lazy2 = _composite(cage, lazy=True, floors=floors, lazy_boxes=lazy_boxes, tight=tight)
    for side in ("lower", "upper"):
        got = lazy2.bottleneck(side, e - 6.0, e + 6.0, 1e-3, guess=(e - 0.1, 0.05))
        assert got == whole.bottleneck(side, e - 6.0, e + 6.0, 1e-3, guess=(e - 0.1, 0.05))
    lazy2.prepare("lower", -math.inf)
    assert not (lazy_boxes and lazy2.boxes[0]["lazy"]["todo"].any()) and not np.isneginf(lazy2.f_c).any()
    assert np.array_equal(lazy2.f_c, whole.f_c) and np.array_equal(lazy2.seeds_c, whole.seeds_c)
    assert np.array_equal(lazy2.boxes[0]["f"], whole.boxes[0]["f"])
    assert np.array_equal(lazy2.boxes[0]["seed_flat"], whole.boxes[0]["seed_flat"])
    assert lazy2.floor("upper") == -math.inf


def test_held_tiles_answer_as_whole_boxes(cage):
    """Tiles above the ceilings are held at their bound (at least the field), not evaluated;
    every answer equals the whole composite's, below the ceilings and above them (where
    the tiles asked for are evaluated first), on both sides."""
    e = cage[5]
    whole = _composite(cage, lazy=False)
    floors, ceilings = {"lower": e - 0.3, "upper": e + 0.2}, {"lower": e + 0.3, "upper": e + 0.6}
    lazy = _composite(cage, lazy=True, floors=floors, ceilings=ceilings)
    box, want_f = lazy.boxes[0], whole.boxes[0]["f"]
    held0 = box["lazy"]["held"].copy()
    assert 0.05 < held0.mean() < 0.8 and not (held0 & box["lazy"]["todo"]).any()
    up = (box["f"] != want_f) & ~np.isneginf(box["f"])  # held nodes: above the field, and it above the ceilings
    assert up.any() and np.all(box["f"][up] > want_f[up]) and np.all(want_f[up] > ceilings["lower"])
    w_whole = {side: whole.weights(side) for side in ("lower", "upper")}
    w_lazy = {side: lazy.weights(side) for side in ("lower", "upper")}
    for side in ("lower", "upper"):
        assert w_lazy[side].ceiling > ceilings[side]  # held tiles lie above every level expected
    levels = [e + 0.25, e - 0.2, e + 0.1, e + 0.28, e - 0.6, e + 0.9, e + 0.5, e + 2.0, e + 0.3, e + 6.0]
    for t in levels:
        for side in ("lower", "upper"):
            _same_answers(lazy, w_lazy[side], whole, w_whole[side], t)
        if t == e + 0.28:
            assert np.array_equal(box["lazy"]["held"], held0)  # no level above the ceilings yet
    assert box["lazy"]["held"].sum() < held0.sum()  # the high levels evaluated held tiles
    # bisections with guesses on fresh composites: the same brackets
    for side in ("lower", "upper"):
        lazy2 = _composite(cage, lazy=True, floors=floors, ceilings=ceilings)
        got = lazy2.bottleneck(side, e - 6.0, e + 6.0, 1e-3, guess=(e - 0.1, 0.05))
        assert got == whole.bottleneck(side, e - 6.0, e + 6.0, 1e-3, guess=(e - 0.1, 0.05))
    lazy2.release("lower", math.inf)
    lazy2.prepare("lower", -math.inf)
    assert np.array_equal(lazy2.boxes[0]["f"], want_f)
    assert np.array_equal(lazy2.boxes[0]["seed_flat"], whole.boxes[0]["seed_flat"])
    assert lazy2.ceiling("upper") == math.inf


def test_argmax_points_is_the_first_largest_value():
    """BodySet.argmax_points equals np.argmax of the unculled pointwise field (ties: the first)."""
    bodies = hand_bodies(load_design("maeda2012"), 5.0, 40.0, 12.0)
    rng = np.random.default_rng(9)
    z = np.linspace(0.0, 120.0, 6001)
    lines = [np.stack([0 * z, 0 * z, z], axis=1),  # the anchor's axis scan
             np.stack([0 * z - 20.0, 0 * z + 3.0, z], axis=1)]
    cloud = rng.uniform([-60.0, 0.0, -5.0], [0.0, 50.0, 120.0], (3000, 3))
    tie = cloud.copy()
    best = int(np.argmax(bodies.rigid.at_points(tie)))
    tie[2500] = tie[best]  # the same point twice: the first one wins
    tie[7] = tie[best]
    # a tie across runs: the first run is tight about the best point, the second (visited
    # first: its bound is higher) spread wide around the same point
    top = cloud[best]
    vals = bodies.rigid.at_points(cloud)
    tight = np.repeat(top[None], 64, axis=0)
    wide = np.concatenate([top[None], cloud[vals < vals[best] - 1.0][:63]])
    two = np.concatenate([tight, wide])
    assert int(np.argmax(bodies.rigid.at_points(two))) == 0
    for pts in lines + [cloud, tie, cloud[:1], cloud[:65], two]:
        for body in (bodies.rigid, bodies.soft):
            assert body.argmax_points(pts) == int(np.argmax(body.at_points(pts)))


def test_escape_value_at_and_above_the_line_level():
    """escape_value equals the reconstruction (escape_field) at the node, both when the answer
    is the level reached along a grid line (one labelling decides it) and when it lies above."""
    from cagegrasp.kinematics.exact.escape import escape_field
    rng = np.random.default_rng(4)
    at_line = above = 0
    for trial in range(30):
        f = rng.normal(size=(12, 10, 8)).astype(np.float32)
        if trial % 2:
            f = np.round(f, 1)  # ties between values
        seeds = np.zeros(f.shape, bool)
        seeds[0] = True
        e = escape_field(f, seeds)
        for _ in range(6):
            idx = tuple(int(rng.integers(n)) for n in f.shape)
            line = line_level(f, seeds, idx)
            got = escape_value(f, seeds, idx)
            assert got == float(e[idx])
            at_line += line is not None and got == line
            above += line is not None and got > line
    assert at_line >= 10 and above >= 10


def test_hand_seeds_are_the_distant_nodes():
    """The hand's seed rule: beyond the bodies' horizontal radius, above their top, or below
    the lowest body outside the bodies (docs of kinematics/exact/hand.py), on grids across the floor."""
    d = load_design("maeda2012")
    p = hand_problem(d, 0.0, 45.0, 20.0)
    r_ext, z_min, z_top = p.rigid.extent()
    z_floor = min(0.0, z_min)
    rng = np.random.default_rng(2)
    floor_nodes, some = 0, 0
    for origin, h, shape in (((-130.0, 0.0, z_floor - 12.0), 3.1, (45, 40, 20)),
                             ((-40.0, 5.0, 20.0), 0.7, (30, 20, 25))):
        grid = Grid(np.array(origin), h, shape)
        f = rng.normal(0.0, 5.0, shape).astype(np.float32)
        x, y, z = grid.axes()
        r2 = x[:, None, None] ** 2 + y[None, :, None] ** 2
        want = (r2 >= r_ext ** 2) | (z[None, None, :] >= z_top) | ((z[None, None, :] <= z_floor) & (f > 0))
        got = p.seeds(grid, f)
        floor_nodes += int(np.sum(z <= z_floor))
        assert got.shape == shape and np.array_equal(got, want)
        assert not want.all()
        some += int(want.sum())
    assert floor_nodes > 0 and some > 0  # the rule's field-dependent part is exercised
