"""The hand in 3-D: the exact check's bodies, the ball, the cage pocket (mm, deg).

The scene draws the very primitives the exact check measures
(:func:`cagegrasp.kinematics.exact.hand_bodies`, from Pinocchio forward
kinematics): the palm plate, the nine cuboid links, the six knuckles and, per
link, the soft cylinder of radius ``thickness/2 + foam`` (translucent), with the
ball at the fit sphere's centre ``(0, 0, z_fit)`` and the hand axis marked at
``h_star`` and ``h_open`` (docs/geometry.md sections 2 to 4).

The cage pocket (:func:`cage_pocket`, docs/geometry.md section 6): with ``f`` the
distance to the rigid bodies and ``esc`` its escape field (the bottleneck value of
a path to the distant nodes), a ball of radius ``R`` centred at ``c`` is free iff
``f(c) >= R`` and cannot escape iff moreover ``esc(c) < R``. On a grid node
``esc(c) >= R`` iff ``c`` reaches a distant node through nodes with ``f >= R``, so
the pocket's nodes are those of ``{f >= R}`` whose 6-connected component holds no
distant node (:func:`cagegrasp.kinematics.exact.escape.seeded`; the distant nodes
are the exact check's: beyond the bodies' largest horizontal radius, above their
top, below the palm's plane outside the palm). Its surface is the level ``R`` of
``g = f`` on the pocket and ``min(f, R - 1)`` elsewhere, by marching cubes
(scikit-image); a node outside the pocket next to a pocket node has ``f < R``
(else it would be in the same component), so the surface bounds exactly the
pocket's cells. A point farther than ``h sqrt(3)`` (a cell's diagonal) from the
level set of ``f`` is classified as its grid cell is (1-Lipschitz ``f``): the
:attr:`Pocket.bound`. Each vertex is coloured by whether a ball centred there
presses the foam (the distance to the rigid plus soft bodies is below ``R``): a
pocket that is all "presses the foam" is the paper's grasp, a part that is not
is where the ball sits free (the soft end ``S`` is the largest ``R`` with such a
part). The soft room is the level ``R`` of ``min(g, f_soft)``: the centres in the
pocket where the ball touches no foam.

An object of another shape enters as one more :class:`~cagegrasp.studies.view_scene.SceneItem`
(``extra`` of :func:`hand_view`): a mesh and its placement in the hand frame.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.design.validate import entry
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.exact import hand_bodies
from cagegrasp.kinematics.exact.escape import seeded
from cagegrasp.kinematics.quantities import pose_quantities
from cagegrasp.studies.view_scene import Marker, SceneItem, placed, write_scene
from cagegrasp.tolerances import FP_SLACK

if TYPE_CHECKING:
    import trimesh
    from IPython.display import HTML

    from cagegrasp.kinematics.exact.distance import HandBodies, Primitive
    from cagegrasp.kinematics.quantities import PoseQuantities
    from cagegrasp.sim.simulation import SimulationResult

#: colours (RGBA); the pocket's two colours tell whether the ball presses the foam there
PALM = (0.80, 0.83, 0.87, 1.0)
RIGID = (0.29, 0.33, 0.41, 1.0)
KNUCKLE = (0.20, 0.23, 0.30, 1.0)
FOAM = (0.94, 0.62, 0.12, 0.28)
BALL = (0.17, 0.42, 0.69, 0.30)
POCKET_SOFT = (0.10, 0.70, 0.25, 1.0)   #: in the pocket, the ball presses the foam
POCKET_FREE = (0.85, 0.15, 0.60, 1.0)   #: in the pocket, the ball touches no foam
SOFT_ROOM = (0.50, 0.30, 0.85, 0.55)
AXIS = (0.05, 0.05, 0.05, 1.0)
H_STAR = (0.85, 0.10, 0.10, 1.0)
H_OPEN = (0.10, 0.10, 0.10, 1.0)
ESCAPED = (0.90, 0.10, 0.10, 1.0)
STAYED = (0.10, 0.60, 0.15, 1.0)

POCKET_NODES = 3_000_000   #: grid nodes of the pocket's field (its spacing follows the hand's size)
MIN_SPACING = 0.5          #: mm, the finest pocket grid
KNUCKLE_INSET = 0.99       #: drawn knuckle length / true length (coplanar faces flicker)


def _pose(rotation, centre) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = centre
    return t


def primitive_mesh(p: Primitive) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The trimesh of an exact-check primitive in its own frame, and its placement (mm)."""
    import trimesh

    if p.kind == "box":
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(p.half))
    else:
        mesh = trimesh.creation.cylinder(radius=float(p.half[0]), height=2.0 * float(p.half[2]),
                                         sections=48 if p.role == "palm" else 32)
    return mesh, _pose(p.rotation, p.centre)


def hand_items(design: HandDesign, q1: float, q2: float, foam: float | None = None,
               max_strain: float | None = None, radius: float | None = None) -> tuple[list, list]:
    """The hand's items (palm, links, knuckles, foam, axis, ball) and its markers.

    Returns ``(items, markers)``; the ball (radius ``radius`` at ``(0, 0, z_fit)``)
    only if ``radius`` is given.
    """
    import trimesh

    q = pose_quantities(design, q1, q2, foam, max_strain)
    bodies = hand_bodies(design, q.q1, q.q2, q.foam, q.max_strain)
    items: list[SceneItem] = []
    style = {"palm": (PALM, "palm"), "link": (RIGID, "links (cuboids)"),
             "knuckle": (KNUCKLE, "knuckles")}
    for p in bodies.rigid.primitives:
        colour, label = style[p.role]
        mesh, pose = primitive_mesh(p)
        if p.role == "knuckle":  # its end faces lie in the link's side faces: inset them
            mesh.apply_scale([1.0, 1.0, KNUCKLE_INSET])  # by 1% so that they do not flicker
        items.append(placed(mesh, pose, colour, label))
    if q.foam > 0:
        for p in bodies.soft.primitives:
            if p.role == "soft":
                items.append(placed(*primitive_mesh(p), FOAM, f"foam ({q.foam:g} mm, undeformed)"))
    top = q.h_open + 0.15 * max(q.h_open, 1.0)
    axis = trimesh.creation.cylinder(radius=0.5, segment=[[0, 0, 0], [0, 0, top]], sections=12)
    items.append(placed(axis, None, AXIS, "hand axis"))
    ring = max(3.0, 0.06 * design.finger_base_radius)
    for h, colour, name in ((q.h_star, H_STAR, "h_star"), (q.h_open, H_OPEN, "h_open")):
        disc = trimesh.creation.cylinder(radius=ring, height=0.8, sections=32)
        items.append(placed(disc, _pose(np.eye(3), [0, 0, h]), colour,
                            f"{name} = {h:.1f} mm (disc on the axis)"))
    markers = [Marker((ring, 0.0, q.h_star), f"h_star {q.h_star:.1f} mm"),
               Marker((ring, 0.0, q.h_open), f"h_open {q.h_open:.1f} mm")]
    if radius is not None:
        ball = trimesh.creation.icosphere(subdivisions=4, radius=radius)
        items.append(placed(ball, _pose(np.eye(3), [0, 0, q.z_fit]), BALL,
                            f"ball R = {radius:g} mm at z = {q.z_fit:.1f} mm"))
    return items, markers


@dataclass(frozen=True)
class Pocket:
    """The cage pocket of a ball of radius ``radius`` at one pose (module docstring; mm).

    Attributes:
        mesh: the pocket's surface (a closed ``trimesh.Trimesh``, hand frame), or None
            when the pocket is empty (the ball escapes or does not fit).
        presses_foam: per vertex of ``mesh``, whether a ball centred there presses the foam.
        soft_room: the surface of the soft room (pocket centres clear of the foam), or None.
        spacing: the grid spacing ``h``; bound: ``h sqrt(3)`` plus the float slack.
        nodes: the pocket's grid nodes; grid: ``(origin, h, shape)``; seconds: the time taken.
    """

    radius: float
    mesh: object
    presses_foam: np.ndarray | None
    soft_room: object
    spacing: float
    bound: float
    nodes: int
    grid: tuple
    seconds: float
    info: dict = field(default_factory=dict, compare=False)


def _surface(field_values: np.ndarray, level: float, origin: np.ndarray, h: float):
    """The closed level-``level`` surface of a grid field (padded below the level), or None."""
    import trimesh
    from skimage.measure import marching_cubes

    low = np.float32(level - 1.0)
    g = np.pad(np.asarray(field_values, np.float32), 1, constant_values=low)
    if not (g.max() > level):
        return None
    v, faces, _, _ = marching_cubes(g, level, spacing=(h, h, h))
    v = v - h + origin  # undo the padding
    mesh = trimesh.Trimesh(v, faces[:, ::-1], process=True)  # outward normals
    return mesh


def pocket_grid(design: HandDesign, q: PoseQuantities, bodies: HandBodies, nodes: int = POCKET_NODES,
                ) -> tuple[np.ndarray, float, tuple[int, ...], tuple[np.ndarray, ...], np.ndarray]:
    """``(origin, h, shape, seeds)``: the grid over the exact check's domain, and its distant nodes."""
    r_ext, z_min, z_top = bodies.rigid.extent()
    z_floor = min(0.0, z_min)
    lower = np.array([-r_ext, -r_ext, z_floor])
    upper = np.array([r_ext, r_ext, z_top])
    h = max(MIN_SPACING, (float(np.prod(upper - lower)) / nodes) ** (1.0 / 3.0))
    origin = lower - h
    shape = tuple(int(n) for n in np.ceil((upper + h - origin) / h).astype(int) + 1)
    x, y, z = (origin[i] + h * np.arange(shape[i]) for i in range(3))
    r2 = x[:, None, None] ** 2 + y[None, :, None] ** 2
    zz = z[None, None, :]
    seeds = (r2 >= r_ext ** 2) | (zz >= z_top) | (zz <= z_floor)
    return origin, h, shape, (x, y, z), np.broadcast_to(seeds, shape)


def cage_pocket(design: HandDesign, q1: float, q2: float, radius: float, foam: float | None = None,
                max_strain: float | None = None, *, soft_room: bool = False,
                nodes: int = POCKET_NODES) -> Pocket:
    """The cage pocket of a ball of radius ``radius`` (mm) at pose ``(q1, q2)`` (deg).

    See the module docstring for the construction and the bound. ``nodes``: the
    grid's size (its spacing follows the domain's volume, at least MIN_SPACING).
    """
    design, q1, q2, radius, foam, max_strain = entry(design, q1=q1, q2=q2, radius=radius,
                                                     foam=foam, max_strain=max_strain)
    if not (math.isfinite(radius) and radius > 0):
        raise InvalidParameterError("radius", radius, "must be a positive number of mm")
    t0 = time.perf_counter()
    q = pose_quantities(design, q1, q2, foam, max_strain)
    bodies = hand_bodies(design, q.q1, q.q2, q.foam, q.max_strain)
    origin, h, shape, axes, seeds = pocket_grid(design, q, bodies, nodes)
    f = bodies.rigid.evaluate(axes)
    free = f >= radius
    # below the palm's plane only outside the palm is open (the exact check's rule: f > 0)
    inside = free & ~seeded(free, seeds & (f > 0))
    g = np.where(inside, f, np.minimum(f, np.float32(radius - 1.0)))
    mesh = _surface(g, radius, origin, h) if inside.any() else None
    presses, room = None, None
    if mesh is not None:
        presses = bodies.soft.at_points(mesh.vertices) < radius
        if soft_room:
            fs = bodies.soft.evaluate(axes)
            room = _surface(np.minimum(g, fs), radius, origin, h)
    bound = h * math.sqrt(3.0) + FP_SLACK["float32"]
    return Pocket(radius, mesh, presses, room, h, bound, int(inside.sum()), (origin, h, shape),
                  time.perf_counter() - t0)


def pocket_items(pocket: Pocket) -> tuple[list, list[str]]:
    """The pocket's items (vertex-coloured surface, soft room) and the legend's notes."""
    import trimesh

    items, notes = [], []
    R = pocket.radius
    if pocket.mesh is None:
        notes.append(f"cage pocket of R = {R:g} mm: empty (the ball escapes or does not fit)")
        return items, notes
    mesh = pocket.mesh.copy()
    colours = np.where(pocket.presses_foam[:, None], POCKET_SOFT, POCKET_FREE)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.round(255 * colours).astype(np.uint8))
    share = float(np.mean(pocket.presses_foam))
    items.append(placed(mesh, None, None, "cage pocket: ball presses the foam", POCKET_SOFT))
    if share < 1.0:
        items.append(placed(None, None, None, "cage pocket: ball touches no foam",
                            POCKET_FREE))
    notes.append(f"cage pocket: the ball centres of R = {R:g} mm that cannot escape "
                 f"({100 * share:.0f}% of its surface presses the foam; grid {pocket.spacing:.2f} mm, "
                 f"surface within {pocket.bound:.2f} mm)")
    if pocket.soft_room is not None:
        items.append(placed(pocket.soft_room, None, SOFT_ROOM, "soft room: no foam contact"))
    return items, notes


def tube(points: np.ndarray, radius: float, step: float = 0.5, sections: int = 6) -> trimesh.Trimesh | None:
    """A polyline as a tube of ``radius`` (mm): one cylinder per segment, the points
    thinned so that consecutive ones are at least ``step`` mm apart (WebGL draws lines
    one pixel wide)."""
    import trimesh

    pts = np.asarray(points, float)
    keep = [0]
    for i in range(1, len(pts)):
        if np.linalg.norm(pts[i] - pts[keep[-1]]) >= step:
            keep.append(i)
    if keep[-1] != len(pts) - 1:
        keep.append(len(pts) - 1)
    pts = pts[keep]
    parts = [trimesh.creation.cylinder(radius=radius, segment=[a, b], sections=sections)
             for a, b in zip(pts[:-1], pts[1:]) if np.linalg.norm(b - a) > 1e-9]  # tol-ok: drawing
    return trimesh.util.concatenate(parts) if parts else None


TUBE_RADIUS = 0.8  #: mm, the drawn radius of a ball path


def trajectory_items(paths: Sequence[tuple[np.ndarray, bool, str]]) -> list[SceneItem]:
    """Ball centres ``(n, 3)`` (mm) as tubes: red where the ball escaped, green where it stayed."""
    items = []
    for pts, escaped, _label in paths:
        mesh = tube(pts, TUBE_RADIUS) if len(pts) >= 2 else None
        if mesh is None:
            continue
        items.append(placed(mesh, None, ESCAPED if escaped else STAYED,
                            "trajectory: escaped" if escaped else "trajectory: stayed"))
    return items


@dataclass(frozen=True)
class ViewResult:
    """What :func:`hand_view` wrote: the file, its size (bytes) and the time taken (s)."""

    path: str
    bytes: int
    seconds: float
    pocket: Pocket | None = None

    def to_json(self) -> dict:
        out = {"path": self.path, "bytes": self.bytes, "seconds": self.seconds}
        if self.pocket is not None:
            p = self.pocket
            out["pocket"] = {"radius": p.radius, "empty": p.mesh is None, "nodes": p.nodes,
                             "spacing": p.spacing, "bound": p.bound,
                             "presses_foam": None if p.presses_foam is None
                             else float(np.mean(p.presses_foam)),
                             "soft_room": p.soft_room is not None}
        return out


def hand_view(design: HandDesign, q1: float, q2: float, out: str | Path, *,
              foam: float | None = None, max_strain: float | None = None,
              radius: float | None = None, pocket: bool = False, soft_room: bool = False,
              extra: Sequence[SceneItem] = (), notes: Sequence[str] = (),
              title: str | None = None) -> ViewResult:
    """Write the view of the hand at ``(q1, q2)`` (deg) to ``out`` (``.html`` or ``.glb``).

    Args:
        radius: the ball (mm); needed by ``pocket`` and ``soft_room``.
        pocket, soft_room: add the cage pocket and its soft room (:func:`cage_pocket`).
        extra: more items in the hand frame (an object mesh at its placement,
            trajectories); notes: more legend lines.
    """
    design, q1, q2, radius, foam, max_strain = entry(design, q1=q1, q2=q2, radius=radius,
                                                     foam=foam, max_strain=max_strain)
    if (pocket or soft_room) and radius is None:
        raise InvalidParameterError("pocket" if pocket else "soft_room", True,
                                    "needs a ball: give its radius (mm)")
    if radius is not None and not (math.isfinite(radius) and radius > 0):
        raise InvalidParameterError("radius", radius, "must be a positive number of mm")
    t0 = time.perf_counter()
    items, markers = hand_items(design, q1, q2, foam, max_strain, radius)
    notes = list(notes)
    pk = None
    if pocket or soft_room:
        pk = cage_pocket(design, q1, q2, radius, foam, max_strain, soft_room=soft_room)
        p_items, p_notes = pocket_items(pk)
        if not pocket:  # the soft room alone
            p_items = [it for it in p_items if it.label.startswith("soft room")]
        items += p_items
        notes += p_notes
        if soft_room and pk.soft_room is None and pk.mesh is not None:
            notes.append(f"soft room: empty (every pocket centre presses the foam at R = {radius:g} mm)")
    items += list(extra)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    ttl = title or f"{design.name} at q1 = {q.q1:g}\u00b0, q2 = {q.q2:g}\u00b0"
    reach = max(design.palm_plate_radius, q.h_open)
    view = {"elev": 22.0, "azim": -62.0, "target": [0.0, 0.0, 0.42 * q.h_open],
            "radius": 0.85 * math.hypot(reach, q.h_open)}
    path = write_scene(items, out, ttl, markers=markers, notes=notes, view=view)
    return ViewResult(str(path), path.stat().st_size, time.perf_counter() - t0, pk)


def simulation_paths(result: SimulationResult, reach: float) -> list[tuple[np.ndarray, bool, str]]:
    """Each recorded trial's ball centres ``(n, 3)`` (mm), cut where they leave ``reach`` of the palm.

    ``result`` is a :class:`cagegrasp.sim.simulation.SimulationResult` with ``record=True``.
    """
    out = []
    tests = [("cage", c.radius, c.trials) for c in result.cage] + \
            [("grasp", g.radius, g.trials) for g in result.grasp]
    for test, radius, trials in tests:
        for t in trials:
            if t.samples is None or len(t.samples) < 2:
                continue
            pts = np.asarray(t.samples, float)[:, 1:4]
            far = np.nonzero(np.linalg.norm(pts, axis=1) > reach)[0]
            pts = pts[: far[0] + 1] if far.size else pts
            out.append((pts, bool(t.escaped), f"{test} R = {radius:g} mm, {t.label}"))
    return out


def simulation_view(design: HandDesign, result: SimulationResult, out: str | Path) -> ViewResult:
    """The simulated hand with each trial's ball path (red: escaped, green: stayed), ``view.html``."""
    radius = result.radii[0] if result.radii else None
    reach = 2.0 * max(design.palm_plate_radius, design.finger_base_radius + sum(design.link_lengths))
    paths = simulation_paths(result, reach)
    escaped = sum(e for _, e, _ in paths)
    notes = [f"MuJoCo {result.mujoco}: {len(paths)} ball paths, {escaped} escaped (red), "
             f"{len(paths) - escaped} stayed (green); the ball is drawn at R = {radius:g} mm"]
    return hand_view(design, result.q1, result.q2, out, foam=result.foam,
                     max_strain=result.max_strain, radius=radius, extra=trajectory_items(paths),
                     notes=notes, title=f"{result.design} at q1 = {result.q1:g}\u00b0, "
                     f"q2 = {result.q2:g}\u00b0: simulated ball paths")


def answer_view(design: HandDesign, q1: float, q2: float, r_min: float, r_max: float,
                out: str | Path, *, foam: float | None = None, max_strain: float | None = None,
                title: str | None = None) -> ViewResult:
    """The view of an optimised pose for the object range ``[r_min, r_max]`` (mm).

    The ball and its cage pocket are drawn at ``r_min``, the radius closest to
    escaping (the fit of ``r_max`` is in the answer's margins).
    """
    notes = [f"object range {r_min:g} to {r_max:g} mm: the ball and its pocket at R_min"]
    return hand_view(design, q1, q2, out, foam=foam, max_strain=max_strain, radius=r_min,
                     pocket=True, notes=notes, title=title)


def inline(view: ViewResult | str | Path, height: int = 520) -> HTML:
    """A view page shown inside a notebook's output (an iframe holding the page itself).

    The page is embedded (``srcdoc``), so the notebook carries it and shows it
    without the file; needs IPython (the notebook's kernel).
    """
    import html as html_text

    from IPython.display import HTML

    path = Path(view.path if isinstance(view, ViewResult) else view)
    page = path.read_text(encoding="utf-8")
    return HTML(f'<iframe srcdoc="{html_text.escape(page, quote=True)}" style="width: 100%; '
                f'height: {int(height)}px; border: 1px solid #ddd"></iframe>')
