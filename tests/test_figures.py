"""Figures: each returns a Figure with labelled axes and the expected artists; marked
dimensions equal the quantities; the soft sections are the true sections of the cylinders."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from cagegrasp.design.hand import load_design
from cagegrasp.design.planar import equilateral
from cagegrasp.kinematics.geometry import Rect
from cagegrasp.kinematics.quantities import check_pose, pose_quantities
from cagegrasp.studies.figures import finger_figure, formation_figure, section_figure
from cagegrasp.studies.figures_hand import hand_figure
from cagegrasp.studies.figures_maps import margin_map, margin_map_figure, optimum, plot_result
from cagegrasp.studies.sections import soft_section

SQRT3 = math.sqrt(3.0)


@pytest.fixture(scope="module")
def design():
    return load_design("maeda2012")


def _segment(fig: Figure, gid: str) -> float:
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(lines) == 1, gid
    x, y = lines[0].get_data()
    return math.hypot(x[1] - x[0], y[1] - y[0])


@pytest.mark.parametrize("q1, q2, L, D, a", [
    # docs/geometry.md section 7, the worked table (independent implementation), 1e-3 mm
    (0.0, 30.0, 76.823, 126.000, 45.000),
    (-10.0, 20.0, 89.877, 139.535, 45.694),
    (-15.0, 40.0, 95.121, 147.521, 49.652),
])
def test_section_marks_L_D_a(design, q1, q2, L, D, a):
    fig = section_figure(design, q1, q2, radius=45.0)
    q = pose_quantities(design, q1, q2)
    assert _segment(fig, "L") == pytest.approx(q.L, abs=1e-6)
    assert _segment(fig, "D") == pytest.approx(q.D, abs=1e-6)
    assert _segment(fig, "a") == pytest.approx(q.a, abs=1e-6)
    assert (_segment(fig, "L"), _segment(fig, "D"), _segment(fig, "a")) == pytest.approx((L, D, a), abs=1e-3)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (mm)" and ax.get_ylabel() == "y (mm)"
    assert f"{q.h_star:.1f} mm" in ax.get_title()
    polys = [p for p in ax.patches if isinstance(p, Polygon)]
    rigid = [p for p in polys if p.get_label() == "rigid part" or p.get_facecolor()[3] > 0.8]
    assert len(rigid) % 3 == 0 and rigid  # every rigid section three times, one per finger
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert any(c.get_radius() == pytest.approx(45.0) for c in circles)  # the object


def test_soft_section_is_the_true_section():
    """The drawn outline against a Monte Carlo test of membership in the 3-D cylinder."""
    beta = math.radians(30.0)
    rs, hs, cr, cz = 45.0, 20.0, 60.0, 50.0
    axis = Rect(cr, cz, -math.sin(beta), math.cos(beta), math.cos(beta), math.sin(beta), hs, 18.0)
    rng = np.random.default_rng(0)
    for h in (50.0, 62.0, 70.0):
        sec = soft_section(axis, rs, h)
        poly = sec.polygon(2001)
        x, y = poly[:, 0], poly[:, 1]
        area = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
        pts = rng.uniform([cr - 120, -60], [cr + 120, 60], size=(200_000, 2))
        v = np.column_stack([pts[:, 0] - cr, pts[:, 1], np.full(len(pts), h - cz)])
        u = np.array([-math.sin(beta), 0.0, math.cos(beta)])
        s = v @ u
        inside = (np.abs(s) <= hs) & (np.einsum("ij,ij->i", v, v) - s * s <= rs * rs)
        mc = inside.mean() * 240 * 120
        assert area == pytest.approx(mc, rel=0.02)
        assert sec.r_lo == pytest.approx(pts[inside, 0].min(), abs=1.0)
        assert sec.r_hi == pytest.approx(pts[inside, 0].max(), abs=1.0)
    # at the centre the ellipse (major rs / cos 30 = 51.96) is cut by the caps at |xi| = hs / sin 30 = 40
    sec = soft_section(axis, rs, cz)
    assert sec.truncated and sec.r_lo == pytest.approx(cr - 40.0) and sec.r_hi == pytest.approx(cr + 40.0)
    assert sec.major == pytest.approx(rs / math.cos(beta)) and sec.minor == rs


def test_finger_figure(design):
    fig = finger_figure(design, 0.0, 30.0, r_min=40.0, r_max=45.0)
    ax = fig.axes[0]
    assert "(mm)" in ax.get_xlabel() and ax.get_ylabel() == "z (mm)"
    q = pose_quantities(design, 0.0, 30.0)
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    fit = [c for c in circles if c.get_radius() == pytest.approx(q.R_fit)]
    assert len(fit) == 1 and fit[0].center == pytest.approx((0.0, q.z_fit))
    assert {round(c.get_radius(), 9) for c in circles} >= {40.0, 45.0, design.half_thickness}
    labels = {p.get_label() for p in ax.patches}
    assert {"palm", "rigid link", "soft part (foam)", "knuckle (joint)"} <= labels
    assert len([p for p in ax.patches if isinstance(p, Polygon)]) == 1 + 3 + 3 + 3


def test_hand_figure(design):
    from cagegrasp.studies.figures_hand import MAX_EDGE, view_direction

    fig = hand_figure(design, 0.0, 30.0, radius=42.5)
    ax = fig.axes[0]
    assert ax.name == "3d"
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x (mm)", "y (mm)", "z (mm)")
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("foam (27 mm" in t for t in texts) and any("ball R = 42.5 mm" in t for t in texts)
    (coll,) = ax.collections
    # the painter's order is only right for small faces: every triangle is short
    from cagegrasp.studies.figures_hand import scene_triangles
    from cagegrasp.studies.view import hand_items

    items, _ = hand_items(design, 0.0, 30.0, radius=42.5)
    eye = view_direction(22.0, -62.0)
    t, c = scene_triangles(items, eye)
    assert len(coll.get_facecolor()) == len(t)
    edges = np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2)
    assert edges.max() <= MAX_EDGE + 1e-9
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    opaque = c[:, 3] >= 1.0
    assert np.all(n[opaque] @ eye > 0)  # no back face of an opaque body is painted


def test_margin_map_sound_condition_at_the_worked_pose(design):
    """maeda2012 at q1 = 0, q2 = 30 deg, foam 27 mm (docs/geometry.md section 4, worked
    by hand): the vertical base and proximal soft parts' inner faces are at
    rho0 - t/2 - foam = 72.746 - 18 - 27 = 27.746 mm from the axis, so S_axis = 27.746 mm
    and soft_sound = 42.5 - 27.746 mm; the paper's soft margin is (24) at h_star."""
    sound = margin_map(design, radius=42.5, n=81)
    paper = margin_map(design, radius=42.5, n=81, condition="paper")
    assert sound.condition == "sound" and sound.names == ("tip", "side", "soft_sound", "fit")
    i = int(np.argmin(np.abs(sound.q1 - 0.0)))
    j = int(np.argmin(np.abs(sound.q2 - 30.0)))
    assert (sound.q1[i], sound.q2[j]) == (0.0, 30.0)
    assert sound.margins["soft_sound"][j, i] == pytest.approx(42.5 - 27.746, abs=1e-8)
    q = pose_quantities(design, 0.0, 30.0)
    assert paper.margins["soft"][j, i] == pytest.approx(42.5 - (q.D / SQRT3 - q.a), abs=1e-9)
    # the design margins differ only in the soft slot: min over (tip, side, X, fit)
    for mm, soft in ((sound, "soft_sound"), (paper, "soft")):
        four = np.stack([mm.margins[k] for k in ("tip", "side", soft, "fit")])
        np.testing.assert_array_equal(mm.margin, four.min(axis=0))
        np.testing.assert_array_equal(mm.limiting, four.argmin(axis=0))


def test_margin_map_names_soft_sound_where_the_paper_condition_is_refuted():
    """A counterexample to (24) (tests/test_exact.py): (25) holds at the pose, the exact
    check refutes the grasp. The paper map says feasible there, the sound map says
    infeasible, limited by soft_sound (a 3 x 3 map centred on the pose)."""
    from test_exact import COUNTEREXAMPLES

    base, changes, q1, q2, radius = COUNTEREXAMPLES[0]
    d = load_design(base).replace(name="counterexample", **changes)
    d = d.replace(q1_limits=(q1 - 0.5, q1 + 0.5), q2_limits=(q2 - 0.5, q2 + 0.5))
    sound = margin_map(d, radius=radius, n=3)
    paper = margin_map(d, radius=radius, n=3, condition="paper")
    assert sound.q1[1] == pytest.approx(q1, abs=1e-12) and sound.q2[1] == pytest.approx(q2, abs=1e-12)
    assert paper.feasible[1, 1] and not sound.feasible[1, 1]
    assert sound.names[sound.limiting[1, 1]] == "soft_sound"
    fig = margin_map_figure(d, radius=radius, mmap=sound, mark=(q1, q2, 0.0, "pose"))
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert "soft_sound (whole cage)" in legend and "soft (24)" not in legend


def test_margin_map_matches_check_pose(design):
    mm = margin_map(design, r_min=40.0, r_max=45.0, n=81)
    i = int(np.argmin(np.abs(mm.q1 - 0.0)))
    j = int(np.argmin(np.abs(mm.q2 - 30.0)))
    assert (mm.q1[i], mm.q2[j]) == (0.0, 30.0)
    ref = check_pose(design, 0.0, 30.0, r_min=40.0, r_max=45.0)
    for k, v in ref.margins.items():
        assert mm.margins[k][j, i] == pytest.approx(v, abs=1e-9)
    assert mm.margin[j, i] == pytest.approx(ref.margin, abs=1e-9)
    assert bool(mm.feasible[j, i]) is ref.holds
    assert np.array_equal(mm.feasible, mm.valid & (mm.margin > 0))
    q1, q2, m = mm.best()
    assert m == pytest.approx(check_pose(design, q1, q2, r_min=40.0, r_max=45.0).margin, abs=1e-9)
    assert m == pytest.approx(mm.margin[mm.valid].max())


@pytest.mark.parametrize("condition, soft_label", [
    ("paper", "soft (24)"), ("sound", "soft_sound (whole cage)")])
def test_margin_map_figure_and_plot_result(design, tmp_path, condition, soft_label):
    mm = margin_map(design, radius=42.5, n=41, condition=condition)
    mark = optimum(design, mm)
    fig = margin_map_figure(design, radius=42.5, mmap=mm, mark=mark, pose=(0.0, 30.0))
    ax1, ax2, cbar = fig.axes
    assert ax1.get_xlabel() == ax2.get_xlabel() == "q1 (deg)" and ax1.get_ylabel() == "q2 (deg)"
    assert cbar.get_ylabel() == "design margin (mm)"
    stars = [ln for ln in ax1.get_lines() if ln.get_marker() == "*"]
    assert len(stars) == 1 and stars[0].get_xdata()[0] == pytest.approx(mark[0])
    legend = [t.get_text() for t in ax2.get_legend().get_texts()]
    assert legend[:4] == ["tip (22)", "side (23)", soft_label, "fit (12)-(13)"]
    assert f"{condition} condition" in fig.get_suptitle()

    class Result:  # the attributes plot_result reads from an optimiser result
        q1, q2, foam, margin, r_min, r_max = 5.0, 20.0, 20.0, 1.0, 40.0, 48.0

    out = tmp_path / "opt.svg"
    fig = plot_result(design, Result(), out)
    assert out.stat().st_size > 10_000 and "foam 20 mm" in fig.get_suptitle()


def test_formation_figure_section_iii():
    fig = formation_figure(equilateral(168.0, 198.0, 600.0), 150.0)
    assert len(fig.axes) == 3 and all(ax.get_xlabel() == "x (mm)" for ax in fig.axes)
    theta = 3 * 2 * math.degrees(math.acos(600 / (2 * (168 + 150))))      # (17): 116.2 deg
    theta_s = 3 * 2 * math.degrees(math.acos(600 / (2 * (198 + 150))))    # (19): 182.7 deg
    assert f"{theta:.1f}\u00b0" in fig.axes[1].get_title()
    assert f"{theta_s:.1f}\u00b0" in fig.axes[2].get_title()
    assert "condition (21): holds" in fig.get_suptitle()
    radii = sorted({round(p.get_radius(), 6) for p in fig.axes[0].patches if isinstance(p, Circle)})
    assert radii == [150.0, 168.0, 198.0]


def test_margin_map_plateau_is_the_side_cap():
    """The map's flat dark band is a bound of the margin, not a saturated colour bar: its value
    is the side cap ``R - L_base / 2``, ``L_base = sqrt(3) (rho0 - thickness / 2) - width / 2``
    worked from the design's fields (docs/geometry.md section 5), outlined and named."""
    design = load_design("maeda2012")
    L_base = math.sqrt(3.0) * (design.finger_base_radius - design.link_thickness / 2) - design.link_width / 2
    cap = 42.5 - L_base / 2
    mm = margin_map(design, radius=42.5, n=41)
    assert mm.margin[mm.valid].max() == pytest.approx(cap, abs=1e-6)
    fig = margin_map_figure(design, radius=42.5, mmap=mm, mark=optimum(design, mm))
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(f"plateau at the largest margin {cap:.2f} mm, side limiting" in s for s in labels), labels
    ax1 = fig.axes[0]
    assert len(ax1.collections) >= 3   # the whole-mm contours, the plateau's hatch and its outline
