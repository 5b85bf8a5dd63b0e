"""Figures of the hand and of the planar system (matplotlib, Agg; each returns a Figure).

* :func:`section_figure`: the cross-section at ``h_star`` as in the paper's
  Fig. 11b: the three fingers' rigid sections, the true soft sections, the
  object's circle, ``L`` and ``D`` marked.
* :func:`finger_figure`: finger 0 in its flexion plane with the soft and the
  effective rigid bodies, the fit sphere and the object.
* :func:`formation_figure`: the planar formation of Figs. 3a and 4: the disc
  robots, their soft rings, the object and the sector angles of (18) and (20).

The 3-D view is :func:`cagegrasp.studies.figures_hand.hand_figure`, the margin map
:func:`cagegrasp.studies.figures_maps.margin_map_figure`. Figures are built on
``matplotlib.figure.Figure`` with the Agg canvas, never through pyplot, so they
neither need a display nor touch global state; save with ``fig.savefig(path)``.
Lengths in mm, angles in deg.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Wedge

from cagegrasp.design.conditions import sector_angle
from cagegrasp.design.hand import HandDesign
from cagegrasp.design.planar import DiscSystem
from cagegrasp.kinematics.quantities import pose_quantities, validate_range
from cagegrasp.studies.sections import (
    AZIMUTHS_DEG,
    bounding_soft_section,
    finger_parts,
    rigid_sections,
    rotate,
    soft_sections,
)
from cagegrasp.units import deg_to_rad, rad_to_deg

SQRT3 = math.sqrt(3.0)
RIGID = "#4a5568"   #: rigid parts
SOFT = "#f0a830"    #: soft parts (foam)
OBJECT = "#2b6cb0"  #: the object
MARK = "#c53030"    #: marked dimensions
FIT = "#2f855a"     #: the fit sphere / effective bodies
FONT = 9


def new_figure(width_in: float = 6.4, height_in: float = 5.0) -> Figure:
    """A Figure on the Agg canvas (inches; print size, fonts of 9 pt)."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _finish(ax, xlabel: str, ylabel: str, title: str, legend_y: float) -> None:
    """Equal axes, labels and title at print size, the legend below the axes."""
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel, fontsize=FONT)
    ax.set_ylabel(ylabel, fontsize=FONT)
    ax.tick_params(labelsize=FONT - 1)
    ax.set_title(title, fontsize=FONT + 1)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, legend_y), ncol=2, fontsize=FONT - 1,
              frameon=False)


def _dimension(ax, p0, p1, label: str, gid: str, offset=(0.0, 0.0), color: str = MARK):
    """A marked distance: a double-headed segment from p0 to p1 and its label; gid names it."""
    (line,) = ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color=color, lw=1.4, gid=gid,
                      marker="|", markersize=7, zorder=6)
    ax.annotate("", p1, p0, arrowprops=dict(arrowstyle="<->", color=color, lw=1.2,
                                            shrinkA=0, shrinkB=0), zorder=6)
    mid = (0.5 * (p0[0] + p1[0]) + offset[0], 0.5 * (p0[1] + p1[1]) + offset[1])
    ax.text(*mid, label, color=color, fontsize=FONT, ha="center", va="center", zorder=7,
            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
    return line


# ----------------------------------------------------------------- Fig. 11b
def section_figure(design: HandDesign, q1: float, q2: float, *, radius: float | None = None,
                   r_min: float | None = None, r_max: float | None = None, foam: float | None = None,
                   max_strain: float | None = None,
                   height: float | None = None) -> Figure:
    """The hand's cross-section by the plane ``z = h_star`` (Fig. 11b).

    Args:
        design: the hand.
        q1, q2: the pose (deg).
        radius / r_min, r_max: the object radius or range (mm); circles drawn.
        foam: foam thickness (mm; default the design's); max_strain likewise.
        height: the cutting height (mm; default ``h_star`` of the pose).

    Returns:
        The Figure. The marked segments carry ``gid`` ``"L"`` (between fingers 0
        and 1) and ``"D"`` (between the soft-section centres of fingers 1 and 2).
    """
    lo, hi = validate_range(radius, r_min, r_max)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    h = q.h_star if height is None else float(height)
    parts = finger_parts(design, q.q1, q.q2)
    rigid = rigid_sections(parts, h, design.link_width)
    soft = soft_sections(parts, design.soft_radius(q.foam), h)
    fig = new_figure(6.0, 5.6)
    ax = fig.add_subplot()
    ext = max(max(r.r_hi for r in rigid), max((s.r_hi for s in soft), default=0.0)) * 1.2
    for k, phi in enumerate(AZIMUTHS_DEG):
        for j, s in enumerate(soft):
            ax.add_patch(Polygon(rotate(s.polygon(), phi), closed=True, fc=SOFT, ec="#b7791f",
                                 alpha=0.45, lw=0.8,
                                 label="soft part (foam), true section" if k + j == 0 else None))
        for j, r in enumerate(rigid):
            ax.add_patch(Polygon(rotate(r.polygon(), phi), closed=True, fc=RIGID, ec="black",
                                 lw=0.6, alpha=0.9, label="rigid part" if k + j == 0 else None))
        label_at = rotate(np.array([[0.9 * ext, 0.0]]), phi + 22.0)[0]
        ax.text(*label_at, f"finger {k}", fontsize=FONT, ha="center", va="center")
    ax.add_patch(Circle((0, 0), hi, fc=OBJECT, alpha=0.18, ec=OBJECT, lw=1.4,
                        label=f"object, R = {hi:g} mm" if lo == hi else f"object, R = {lo:g} to {hi:g} mm"))
    if lo != hi:
        ax.add_patch(Circle((0, 0), lo, fill=False, ec=OBJECT, lw=1.0, ls="--"))
    r_in = min(r.r_lo for r in rigid)
    w2 = 0.5 * design.link_width
    p0 = np.array([r_in, w2])
    p1 = rotate(np.array([[r_in, -w2]]), 120.0)[0]
    L = float(np.linalg.norm(p1 - p0))
    _dimension(ax, p0, p1, f"L = {L:.1f} mm", "L", offset=(0.12 * r_in, 0.12 * r_in))
    bound = bounding_soft_section(soft)
    if bound is not None:
        c1 = rotate(np.array([[bound.rho, 0.0]]), 120.0)[0]
        c2 = rotate(np.array([[bound.rho, 0.0]]), 240.0)[0]
        D = float(np.linalg.norm(c2 - c1))
        _dimension(ax, c1, c2, f"D = {D:.1f} mm", "D", offset=(-0.09 * bound.rho, 0.0))
        ax.plot(*np.column_stack([c1, c2]), "o", color=MARK, ms=3.5, zorder=7)
        a_end = rotate(np.array([[bound.r_lo, 0.0]]), 0.0)[0]
        _dimension(ax, (bound.rho, 0.0), a_end, f"a = {bound.a:.1f} mm", "a",
                   offset=(0.0, -0.1 * bound.rho))
        room = bound.r_lo
        if room > 0:
            ax.add_patch(Circle((0, 0), room, fill=False, ec=SOFT, lw=1.2, ls=":",
                                label=f"soft room D/\u221a3 \u2212 a = {room:.1f} mm"))
    ax.plot([0], [0], "+", color="black", ms=8)
    ax.set_xlim(-ext, ext)
    ax.set_ylim(-ext, ext)
    _finish(ax, "x (mm)", "y (mm)", f"{design.name}: section at z = h* = {h:.1f} mm "
            f"(q1 = {q.q1:g}\u00b0, q2 = {q.q2:g}\u00b0, foam {q.foam:g} mm)", -0.1)
    return fig


# ----------------------------------------------------------------- the finger
def finger_figure(design: HandDesign, q1: float, q2: float, *, radius: float | None = None,
                  r_min: float | None = None, r_max: float | None = None, foam: float | None = None,
                  max_strain: float | None = None) -> Figure:
    """Finger 0 in its flexion plane ``(r, z)`` with the object and the fit sphere.

    Draws the cuboids and knuckles (rigid), the soft cylinders' outlines, the
    effective rigid bodies (the incompressible ``(1 - max_strain)`` of the foam)
    and the palm; the fit sphere of radius ``R_fit`` at ``z_fit`` on the axis and
    the largest object in it; the tip point ``(d_tip/sqrt(3), h_open)`` and the
    height ``h_star``. Lengths in mm.
    """
    lo, hi = validate_range(radius, r_min, r_max)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    parts = finger_parts(design, q.q1, q.q2)
    fig = new_figure(5.6, 6.0)
    ax = fig.add_subplot()
    pr, pt = design.palm_plate_radius, design.palm_thickness
    ax.add_patch(Polygon([[-hi * 1.3, -pt], [pr, -pt], [pr, 0], [-hi * 1.3, 0]], fc="#a0aec0",
                         ec="black", lw=0.6, label="palm"))
    for k, rc in enumerate(parts.soft(design.soft_radius(q.foam))):
        ax.add_patch(Polygon(rc.corners(), fc=SOFT, ec="#b7791f", alpha=0.4, lw=0.8,
                             label="soft part (foam)" if k == 0 else None))
    for k, rc in enumerate(parts.effective(design.effective_radius(q.foam, q.max_strain))):
        ax.add_patch(Polygon(rc.corners(), fill=False, ec=FIT, ls="--", lw=1.0,
                             label=f"effective rigid (max_strain {q.max_strain:g})" if k == 0 else None))
    for k, rc in enumerate(parts.rigid):
        ax.add_patch(Polygon(rc.corners(), fc=RIGID, ec="black", lw=0.6,
                             label="rigid link" if k == 0 else None))
    for k, dc in enumerate(parts.knuckles):
        ax.add_patch(Circle((dc.cr, dc.cz), dc.radius, fc=RIGID, ec="black", lw=0.5, ls="--",
                            label="knuckle (joint)" if k == 0 else None))
    ax.add_patch(Circle((0, q.z_fit), q.R_fit, fill=False, ec=FIT, lw=1.4,
                        label=f"fit sphere, R_fit = {q.R_fit:.1f} mm"))
    ax.add_patch(Circle((0, q.z_fit), hi, fc=OBJECT, alpha=0.2, ec=OBJECT, lw=1.2,
                        label=f"object, R = {hi:g} mm" if lo == hi else
                        f"object, R = {lo:g} to {hi:g} mm"))
    if lo != hi:
        ax.add_patch(Circle((0, q.z_fit), lo, fill=False, ec=OBJECT, lw=1.0, ls="--"))
    r_tip = q.d_tip / SQRT3
    ax.plot([r_tip], [q.h_open], "o", color=MARK, ms=4, zorder=6)
    x_left = -hi * 1.3
    ax.annotate(f"tip opening: d_tip/\u221a3 = {r_tip:.1f} mm\nat h_open = {q.h_open:.1f} mm",
                (r_tip, q.h_open), (x_left + 3, q.h_open + 18), fontsize=FONT - 1, color=MARK,
                ha="left", arrowprops=dict(arrowstyle="->", color=MARK, lw=0.8),
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.85))
    ax.axhline(q.h_star, color=MARK, ls=":", lw=1.0)
    ax.text(x_left + 3, q.h_star + 1.5, f"h* = {q.h_star:.1f} mm", color=MARK, fontsize=FONT - 1,
            ha="left", va="bottom", bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none",
                                              alpha=0.85))
    ax.axvline(0.0, color="black", ls="-.", lw=0.8)
    ax.text(1.5, -pt - 2, "hand axis", fontsize=FONT - 1, va="top")
    soft_pts = np.array([c for rc in parts.soft(design.soft_radius(q.foam)) for c in rc.corners()])
    top = soft_pts[:, 1].max()
    ax.set_xlim(x_left, max(pr, soft_pts[:, 0].max()) + 5)
    ax.set_ylim(-pt - 12, max(top, q.h_open + 35) + 10)
    _finish(ax, "r (mm), along e_r of finger 0", "z (mm)",
            f"{design.name}: finger 0 in its flexion plane\n(q1 = {q.q1:g}\u00b0, "
            f"q2 = {q.q2:g}\u00b0, foam {q.foam:g} mm)", -0.09)
    return fig


# ----------------------------------------------------------------- Figs. 3a and 4
def _free_pocket(ax, centres: np.ndarray, grown: float, color: str, label: str) -> None:
    """Shade where a point object is free of every grown disc inside the robots' triangle."""
    lo, hi = centres.min(axis=0), centres.max(axis=0)
    x, y = np.meshgrid(np.linspace(lo[0], hi[0], 400), np.linspace(lo[1], hi[1], 400))
    pts = np.stack([x, y], axis=-1)
    f = np.min([np.hypot(*(pts - c).transpose(2, 0, 1)) for c in centres], axis=0) - grown
    inside = np.ones_like(f, dtype=bool)
    for i in range(3):
        a, b, c = centres[i], centres[(i + 1) % 3], centres[(i + 2) % 3]
        side = lambda p, a=a, b=b: (b[0] - a[0]) * (p[..., 1] - a[1]) - (b[1] - a[1]) * (p[..., 0] - a[0])  # noqa: E731
        inside &= np.sign(side(pts)) == np.sign(side(c))
    if np.any(inside & (f > 0)):
        ax.contourf(x, y, np.where(inside, f, -1.0), levels=[0.0, np.inf], colors=[color], alpha=0.8)
        ax.plot([], [], "s", color=color, label=label)


def _sectors(ax, centres: np.ndarray, grown: float, color: str, prefix: str) -> float:
    """Draw the grown discs and the sectors theta_ij (18)/(20) at each robot; return the sum (deg)."""
    total = 0.0
    for i in range(3):
        ax.add_patch(Circle(centres[i], grown, fill=False, ec=color, lw=1.0, ls="--"))
    for i, j in ((0, 1), (1, 2), (2, 0)):
        d = float(np.linalg.norm(centres[j] - centres[i]))
        theta = rad_to_deg(sector_angle(d, grown, 0.0))  # (18)/(20) with the disc grown by R
        total += theta
        toward = rad_to_deg(math.atan2(*(centres[j] - centres[i])[::-1]))
        ax.add_patch(Wedge(centres[i], grown, toward - theta / 2, toward + theta / 2,
                           fc=color, alpha=0.3, ec=color, lw=0.8))
        at = centres[i] + 0.6 * grown * np.array([math.cos(deg_to_rad(toward)),
                                                  math.sin(deg_to_rad(toward))])
        ax.text(*at, f"{prefix}{i + 1}{j + 1} = {theta:.1f}\u00b0", fontsize=FONT - 1,
                ha="center", va="center", color="black",
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
    return total


def formation_figure(system: DiscSystem, radius: float) -> Figure:
    """The planar formation (Fig. 3a) and the sector angles of (18) and (20) (Fig. 4).

    Left: the three robots (rigid discs of ``r_rigid``, soft rings to
    ``r_soft``), the object of radius ``radius`` at the centroid and the
    distances ``d_ij``. Middle and right: the robots grown by the object's radius
    (the object becomes a point), the sectors ``theta_ij`` and ``theta'_ij`` and
    the free pocket of the point object. Lengths in mm, angles in deg.
    """
    c = system.centres()
    res = system.condition_21(radius)
    fig = new_figure(10.5, 4.0)
    axes = fig.subplots(1, 3)
    ax = axes[0]
    for i, ci in enumerate(c):
        ax.add_patch(Circle(ci, system.r_soft, fc=SOFT, alpha=0.45, ec="#b7791f",
                            label="soft part" if i == 0 else None))
        ax.add_patch(Circle(ci, system.r_rigid, fc=RIGID, ec="black", lw=0.6,
                            label="rigid part" if i == 0 else None))
        ax.text(*ci, f"{i + 1}", color="white", fontsize=FONT + 1, ha="center", va="center")
    ax.add_patch(Circle(c.mean(axis=0), radius, fc=OBJECT, alpha=0.5, ec=OBJECT,
                        label=f"object, R = {radius:g} mm"))
    for (i, j), d in zip(((0, 1), (1, 2), (2, 0)), system.distances):
        ax.plot(*np.column_stack([c[i], c[j]]), color=MARK, lw=0.8, ls="--")
        mid = 0.5 * (c[i] + c[j])
        ax.text(*(mid + 0.5 * (mid - c.mean(axis=0))), f"d{i + 1}{j + 1} = {d:g}",
                fontsize=FONT - 1, color=MARK, ha="center", va="center")
    ax.set_title(f"formation (Fig. 3a)\nr_rigid {system.r_rigid:g}, r_soft {system.r_soft:g} mm",
                 fontsize=FONT)
    ax.legend(loc="lower center", fontsize=FONT - 2, ncol=2, bbox_to_anchor=(0.5, -0.02))
    s1 = _sectors(axes[1], c, system.r_rigid + radius, RIGID, "\u03b8")
    _free_pocket(axes[1], c, system.r_rigid + radius, OBJECT, "free region of the point object")
    axes[1].set_title(f"grown rigid parts r_rigid + R: \u03a3\u03b8 = {s1:.1f}\u00b0\n"
                      f"caging, (16) and (17) \u03a3\u03b8 \u2264 180\u00b0: {res.caging}",
                      fontsize=FONT)
    s2 = _sectors(axes[2], c, system.r_soft + radius, "#b7791f", "\u03b8'")
    _free_pocket(axes[2], c, system.r_soft + radius, OBJECT, "free region of the point object")
    axes[2].set_title(f"grown soft parts r_soft + R: \u03a3\u03b8' = {s2:.1f}\u00b0\n"
                      f"soft deformation, (19) \u03a3\u03b8' > 180\u00b0: {res.soft}", fontsize=FONT)
    ext = np.abs(c).max() + system.r_soft + radius
    for a in axes:
        a.plot(*c.T, "k.", ms=3)
        a.set_xlim(-ext, ext)
        a.set_ylim(-ext, ext)
        a.set_aspect("equal")
        a.set_xlabel("x (mm)", fontsize=FONT)
        a.tick_params(labelsize=FONT - 2)
        if a is not axes[0] and a.get_legend_handles_labels()[0]:
            a.legend(loc="lower center", fontsize=FONT - 2)
    axes[0].set_ylabel("y (mm)", fontsize=FONT)
    fig.suptitle(f"three disc robots, condition (21): {'holds' if res.holds else 'does not hold'}",
                 fontsize=FONT + 1)
    return fig
