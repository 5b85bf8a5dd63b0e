"""The largest sphere inscribed in an object, with an error bound (docs/objects.md section 2).

The conditions of docs/geometry.md apply to the object through its inscribed
sphere (the paper's Section V). Every answer is a bracket ``[lo, hi]`` of the
largest inscribed radius, reported as ``radius = (lo + hi) / 2`` and
``bound = (hi - lo) / 2`` (the exact check's convention, docs/geometry.md
section 6); the sphere of radius ``radius - bound = lo`` about ``center``
certainly lies in the object, so the conditions use ``radius - bound``.

* **Primitives** (closed form, ``bound = 0``): sphere ``R``; box ``min(X, Y, Z)/2``;
  cylinder ``min(R, H/2)``; capsule ``R``; ellipsoid ``min(A, B, C)`` (the ball of
  the smallest semi-axis lies inside, and the ellipsoid's width along that axis is
  twice it). Each is centred at the origin.
* **Convex meshes** (the Chebyshev centre, exact up to the LP's tolerance):
  ``max r`` subject to ``n_f . x + r <= n_f . v_f`` for every face ``f`` with outward
  unit normal ``n_f`` (scipy's ``linprog``, HiGHS). The radius is then re-evaluated
  as ``min_f (n_f . v_f - n_f . x)`` at the LP's centre, so ``lo`` is exact at that
  centre; ``hi - lo`` is the LP's optimality tolerance, taken as :data:`LP_BOUND` mm.
* **Non-convex meshes** (branch and bound on the signed distance ``s(x)``, positive
  inside): ``s`` is 1-Lipschitz, so on a cube of half side ``a`` about ``c``,
  ``s <= s(c) + a sqrt(3)``. Cubes of a grid over the bounding box are split in
  eight while their upper bound can beat the best centre found; ``lo`` is the best
  centre's ``s`` (exact: the distance to the triangles by coal), ``hi`` the largest
  upper bound left. The inside test is the generalised winding number (exact for a
  closed oriented surface; no ray casting), computed only where the sign is not
  inherited from a cube wholly inside (``s(c) > a sqrt(3)``). The grid's local
  maxima other than the best are refined the same way in their own neighbourhood
  and kept (``others``): a dumbbell has two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.objects.model import ObjectModel
from cagegrasp.tolerances import DEGENERATE_FACE_REL, GRID_TOLERANCE, LP_BOUND

#: Cells along the bounding box's longest side in the first grid.
GRID_CELLS = 16
#: The most signed-distance evaluations one branch and bound may spend.
MAX_EVALUATIONS = 60_000
#: Local maxima below this fraction of the largest inscribed radius are not kept (nor signed).
OTHERS_FRACTION = 0.1
#: Points x faces per chunk of the winding-number evaluation: small enough that a chunk's
#: arrays stay in the processor's cache (measured 5x faster than 2e6 on the dumbbell).
WINDING_CHUNK = 65_536


@dataclass(frozen=True)
class Sphere:
    """An inscribed sphere: centre (mm, object frame), radius and its bound (mm)."""

    center: tuple[float, float, float]
    radius: float
    bound: float

    @property
    def certain(self) -> float:
        """``radius - bound``: the radius that certainly fits (what the conditions use)."""
        return self.radius - self.bound

    def to_json(self) -> dict:
        return {"center": [float(c) for c in self.center], "radius": float(self.radius),
                "bound": float(self.bound)}


@dataclass(frozen=True)
class Inscribed:
    """The largest inscribed sphere, the other local maxima, and the method used."""

    best: Sphere
    others: tuple[Sphere, ...]
    method: str

    @property
    def spheres(self) -> tuple[Sphere, ...]:
        return (self.best,) + self.others


def inscribed_sphere(obj: ObjectModel, tolerance: float = GRID_TOLERANCE) -> Inscribed:
    """The largest inscribed sphere of ``obj`` with its bound (module docstring)."""
    if obj.is_primitive:
        return Inscribed(Sphere((0.0, 0.0, 0.0), _closed_form(obj.shape, obj.params), 0.0), (),
                         "closed form")
    mesh = obj.trimesh()
    if mesh.is_convex:
        return Inscribed(chebyshev_center(mesh.vertices, mesh.faces), (), "Chebyshev centre (LP)")
    return grid_inscribed(mesh.vertices, mesh.faces, tolerance)


def _closed_form(shape: str, p: tuple) -> float:
    if shape == "sphere":
        return p[0]
    if shape == "box":
        return min(p) / 2.0
    if shape == "cylinder":
        return min(p[0], p[1] / 2.0)
    if shape == "capsule":
        return p[0]
    if shape == "ellipsoid":
        return min(p)
    raise ValueError(shape)


def face_planes(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals ``n`` (F, 3) and offsets ``b = n . v0`` (F,) of non-degenerate faces."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    keep = norm > DEGENERATE_FACE_REL * max(1.0, float(np.abs(v).max())) ** 2
    n = n[keep] / norm[keep, None]
    return n, np.einsum("ij,ij->i", n, a[keep])


def chebyshev_center(v: np.ndarray, f: np.ndarray) -> Sphere:
    """The Chebyshev centre of a convex closed mesh (LP; module docstring)."""
    from scipy.optimize import linprog

    from cagegrasp.exceptions import SolverError
    v, f = np.asarray(v, float), np.asarray(f)
    n, b = face_planes(v, f)
    rows = np.unique(np.round(np.column_stack([n, b]), 12), axis=0)
    n, b = rows[:, :3], rows[:, 3]
    shift = v.mean(axis=0)                        # conditioning: centre the problem
    A = np.column_stack([n, np.ones(len(n))])
    res = linprog(c=[0, 0, 0, -1.0], A_ub=A, b_ub=b - n @ shift,
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if res.status != 0:
        raise SolverError(f"the Chebyshev centre LP failed: {res.message}", status=str(res.status))
    x = res.x[:3] + shift
    r = float(np.min(b - n @ x))
    return Sphere(tuple(float(c) for c in x), r + LP_BOUND, LP_BOUND)


# ----------------------------------------------------------------- non-convex meshes
def winding_number(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The generalised winding number of a closed oriented mesh at ``points`` (N, 3).

    ``w(p) = sum_f Omega_f(p) / (4 pi)`` with the solid angle of triangle ``(a, b, c)``
    seen from ``p`` (van Oosterom and Strackee):
    ``tan(Omega/2) = a.(b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|)`` with
    ``a, b, c`` the vertices relative to ``p``. ``w`` is 1 inside, 0 outside.
    """
    points = np.atleast_2d(np.asarray(points, float))
    A, B, C = (np.ascontiguousarray(v[f[:, k]].T) for k in range(3))   # (3, F) each
    out = np.empty(len(points))
    step = max(1, WINDING_CHUNK // max(1, len(f)))
    for i in range(0, len(points), step):
        p = points[i:i + step]
        # the vertices relative to p, by component: (n, F) arrays (elementwise, cache-friendly)
        ax, ay, az = (A[k][None] - p[:, k, None] for k in range(3))
        bx, by, bz = (B[k][None] - p[:, k, None] for k in range(3))
        cx, cy, cz = (C[k][None] - p[:, k, None] for k in range(3))
        la = np.sqrt(ax * ax + ay * ay + az * az)
        lb = np.sqrt(bx * bx + by * by + bz * bz)
        lc = np.sqrt(cx * cx + cy * cy + cz * cz)
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = la * lb * lc
        den += (ax * bx + ay * by + az * bz) * lc
        den += (bx * cx + by * cy + bz * cz) * la
        den += (cx * ax + cy * ay + cz * az) * lb
        out[i:i + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)
    return out


class SignedDistance:
    """The signed distance (mm, positive inside) to a closed mesh: coal for |s|, winding for the sign."""

    def __init__(self, v: np.ndarray, f: np.ndarray):
        import coal
        self.v, self.f = np.asarray(v, float), np.asarray(f, np.int64)
        self.bvh = coal.BVHModelOBBRSS()
        self.bvh.beginModel(len(f), len(v))
        self.bvh.addVertices(self.v)
        self.bvh.addTriangles(self.f.astype(np.int32))
        self.bvh.endModel()
        self._point = coal.Sphere(0.0)
        self._cd = coal.ComputeDistance(self._point, self.bvh)
        self._req, self._res = coal.DistanceRequest(), coal.DistanceResult()
        self._T, self._I = coal.Transform3s(), coal.Transform3s()
        self.evaluations = 0

    def unsigned(self, points: np.ndarray) -> np.ndarray:
        out = np.empty(len(points))
        for k, p in enumerate(points):
            self._T.setTranslation(p)
            self._res.clear()
            out[k] = self._cd(self._T, self._I, self._req, self._res)
        self.evaluations += len(points)
        return out

    def inside(self, points: np.ndarray) -> np.ndarray:
        return winding_number(points, self.v, self.f) > 0.5

    def signed(self, points: np.ndarray, inside: np.ndarray | None = None) -> np.ndarray:
        d = self.unsigned(points)
        ins = self.inside(points) if inside is None else inside
        return np.where(ins, d, -d)


def _branch_and_bound(sd: SignedDistance, c: np.ndarray, a: float, s: np.ndarray,
                      tolerance: float, budget: int) -> tuple[np.ndarray, float, float]:
    """Refine cubes (centres ``c``, half side ``a``, signed distances ``s``); (centre, lo, hi)."""
    root3 = math.sqrt(3.0)
    k = int(np.argmax(s))
    best_c, lo = c[k].copy(), float(s[k])
    offsets = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    start = sd.evaluations
    while True:
        up = s + a * root3
        keep = up > lo
        c, s, up = c[keep], s[keep], up[keep]
        hi = float(up.max()) if len(up) else lo
        if hi - lo <= 2.0 * tolerance or sd.evaluations - start + 8 * len(c) > budget:
            return best_c, lo, max(hi, lo)
        a2 = a / 2.0
        cc = (c[:, None, :] + a2 * offsets[None]).reshape(-1, 3)
        d = sd.unsigned(cc)
        parent = np.repeat(s, 8)
        # a child whose distance and its parent's add up to more than the segment between
        # their centres (a2 sqrt 3) is on the parent's side of the surface
        known = np.abs(parent) + d > a2 * root3
        ins = parent > 0
        if not np.all(known):
            ins[~known] = sd.inside(cc[~known])
        s = np.where(ins, d, -d)
        c, a = cc, a2
        k = int(np.argmax(s))
        if s[k] > lo:
            best_c, lo = c[k].copy(), float(s[k])


def _grid_signs(sd: SignedDistance, pts: np.ndarray, n: np.ndarray, h: float) -> np.ndarray:
    """Signed distances on a grid: the sign is shared along every grid edge the surface cannot
    cross (``|s_i| + |s_j| > |p_i - p_j|``), so the winding number is evaluated once per
    connected component (at its point farthest from the surface)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    d = sd.unsigned(pts)
    idx = np.arange(len(pts)).reshape(n)
    rows, cols = [], []
    for di, dj, dk in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 0), (1, 0, 1),
                       (1, 0, -1), (0, 1, 1), (0, 1, -1), (1, 1, 1), (1, 1, -1), (1, -1, 1),
                       (1, -1, -1)):
        a = idx[max(0, -di):n[0] - max(0, di), max(0, -dj):n[1] - max(0, dj),
                max(0, -dk):n[2] - max(0, dk)]
        b = idx[max(0, di):n[0] + min(0, di), max(0, dj):n[1] + min(0, dj),
                max(0, dk):n[2] + min(0, dk)]
        a, b = a.ravel(), b.ravel()
        ok = d[a] + d[b] > h * np.sqrt(di * di + dj * dj + dk * dk)
        rows.append(a[ok])
        cols.append(b[ok])
    r, c = np.concatenate(rows), np.concatenate(cols)
    g = coo_matrix((np.ones(len(r)), (r, c)), shape=(len(pts), len(pts)))
    ncomp, label = connected_components(g, directed=False)
    rep = np.full(ncomp, -1)
    order = np.argsort(d)                      # the last write per label is its farthest point
    rep[label[order]] = order
    # components by their farthest point, deepest first; once the best inside so far, lo, is
    # such that a component's cubes cannot reach OTHERS_FRACTION * lo (d_rep + h sqrt(3)/2
    # below it), the rest are left unsigned (taken as outside): they can hold neither the
    # largest sphere nor a kept local maximum, and the branch and bound prunes them either way
    ins_c = np.zeros(ncomp, bool)
    by_depth = np.argsort(-d[rep])
    lo, reach = -np.inf, h * np.sqrt(3.0) / 2.0
    for start in range(0, ncomp, 16):
        chunk = by_depth[start:start + 16]
        chunk = chunk[d[rep[chunk]] + reach >= OTHERS_FRACTION * lo]
        if len(chunk) == 0:
            break
        ins_c[chunk] = sd.inside(pts[rep[chunk]])
        if np.any(ins_c[chunk]):
            lo = max(lo, float(d[rep[chunk]][ins_c[chunk]].max()))
    return np.where(ins_c[label], d, -d)


def grid_inscribed(v: np.ndarray, f: np.ndarray, tolerance: float = GRID_TOLERANCE,
                   max_others: int = 4) -> Inscribed:
    """The largest inscribed sphere of a closed (non-convex) mesh by branch and bound (module docstring)."""
    v, f = np.asarray(v, float), np.asarray(f, np.int64)
    sd = SignedDistance(v, f)
    lo_b, hi_b = v.min(axis=0), v.max(axis=0)
    h = float((hi_b - lo_b).max()) / GRID_CELLS
    n = np.maximum(1, np.ceil((hi_b - lo_b) / h).astype(int))
    axes = [lo_b[i] + h * (np.arange(n[i]) + 0.5) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    pts = grid.reshape(-1, 3)
    s = _grid_signs(sd, pts, n, h)
    best_c, lo, hi = _branch_and_bound(sd, pts, h / 2.0, s, tolerance, MAX_EVALUATIONS)
    best = Sphere(tuple(float(x) for x in best_c), (lo + hi) / 2.0, (hi - lo) / 2.0)
    # the grid's other local maxima (26-neighbourhood), refined in their own neighbourhood
    S = s.reshape(n)
    pad = np.pad(S, 1, constant_values=-np.inf)
    is_max = S > 0
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            for dk in (-1, 0, 1):
                if di == dj == dk == 0:
                    continue
                nb = pad[1 + di:1 + di + n[0], 1 + dj:1 + dj + n[1], 1 + dk:1 + dk + n[2]]
                is_max &= S >= nb
    others: list[Sphere] = []
    cand = np.argwhere(is_max)
    order = np.argsort(-S[is_max])
    for idx in cand[order]:
        p = grid[tuple(idx)]
        if len(others) >= max_others:
            break
        if any(np.linalg.norm(p - np.array(o.center)) < max(o.certain, h * 2) for o in (best,) + tuple(others)):
            continue
        # cubes of the 3 x 3 x 3 neighbourhood
        sl = tuple(slice(max(0, i - 1), i + 2) for i in idx)
        cs = grid[sl].reshape(-1, 3)
        ss = S[sl].reshape(-1)
        c, l2, h2 = _branch_and_bound(sd, cs, h / 2.0, ss, tolerance, MAX_EVALUATIONS // 4)
        sph = Sphere(tuple(float(x) for x in c), (l2 + h2) / 2.0, (h2 - l2) / 2.0)
        if any(np.linalg.norm(c - np.array(o.center)) < o.certain for o in (best,) + tuple(others)):
            continue
        others.append(sph)
    others.sort(key=lambda o: -o.radius)
    return Inscribed(best, tuple(others), "signed-distance branch and bound")
