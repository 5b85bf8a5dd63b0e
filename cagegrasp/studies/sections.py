"""The hand's parts as drawable geometry: sections by a plane ``z = h`` and 3-D placements.

Everything here derives from finger 0's flexion-plane parts
(:meth:`cagegrasp.kinematics.hand_model.HandModel.parts`, Pinocchio forward
kinematics) and the hand's symmetry: finger ``i`` is finger 0 turned by
``phi_i = 2 pi i / 3`` about the hand axis (docs/geometry.md section 1).
Lengths in millimetres, angles in degrees at the public functions.

Sections by ``z = h`` (Fig. 11b), in a finger's ``(e_r, e_t)`` frame, from the
same section functions as the quantities (:mod:`cagegrasp.kinematics.geometry`),
so a figure draws exactly what the conditions measure:

* a cuboid or a knuckle gives the axis-aligned rectangle
  ``[r_lo, r_hi] x [-w/2, w/2]`` (:func:`rigid_sections`);
* a link's soft cylinder (radius ``r_s``, axis inclined by ``beta``) gives the
  ellipse centred on the axis line at ``rho(h)``, semi-axes ``r_s / |cos beta|``
  along ``e_r`` and ``r_s`` along ``e_t``, cut by the cylinder's end caps: the
  axial coordinate is linear in ``r`` on the plane, so the caps cut the ellipse
  along two lines ``r = const`` (:func:`soft_section`). Near a cap the section
  is truncated, as in docs/geometry.md section 3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.geometry import Disc, Rect
from cagegrasp.kinematics.hand_model import Parts, hand_model
from cagegrasp.tolerances import DIV_EPS, SECTION_EPS
from cagegrasp.units import DEG

AZIMUTHS_DEG = (0.0, 120.0, 240.0)  #: finger azimuths phi_i (deg)


def _scalar_rect(rc: Rect) -> Rect:
    return Rect(*(float(np.ravel(getattr(rc, f))[0]) for f in
                  ("cr", "cz", "ar", "az", "nr", "nz", "hs", "ht")))


def finger_parts(design: HandDesign, q1_deg: float, q2_deg: float) -> Parts:
    """Finger 0's parts in its flexion plane at one pose (mm; scalar fields)."""
    p = hand_model(design).parts(np.array([q1_deg * DEG]), np.array([q2_deg * DEG]))
    disc = lambda d: Disc(*(float(np.ravel(getattr(d, f))[0]) for f in ("cr", "cz", "radius")))  # noqa: E731
    return Parts(tuple(_scalar_rect(r) for r in p.rigid), tuple(disc(d) for d in p.knuckles),
                 tuple(_scalar_rect(r) for r in p.soft_axes))


def rotate(xy: np.ndarray, phi_deg: float) -> np.ndarray:
    """Points ``(N, 2)`` of a finger's ``(e_r, e_t)`` frame turned by ``phi`` into the hand frame."""
    c, s = math.cos(phi_deg * DEG), math.sin(phi_deg * DEG)
    xy = np.asarray(xy, dtype=float)
    return np.column_stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]])


# ----------------------------------------------------------------- sections by z = h
def rect_interval(rect: Rect, h: float) -> tuple[float, float] | None:
    """``[r_lo, r_hi]`` where the flexion-plane rectangle meets ``z = h``, or None.

    The reference path's section functions
    (:func:`~cagegrasp.kinematics.geometry.rect_r_lo`, ``rect_r_hi``), at one pose.
    """
    lo = float(geo.rect_r_lo(rect, h, geo.NP))
    return None if lo >= geo.BIG else (lo, float(geo.rect_r_hi(rect, h, geo.NP)))


def disc_interval(disc: Disc, h: float) -> tuple[float, float] | None:
    """``[r_lo, r_hi]`` where a knuckle disc meets ``z = h``, or None (the reference's
    :func:`~cagegrasp.kinematics.geometry.disc_r_lo`, ``disc_r_hi``)."""
    lo = float(geo.disc_r_lo(disc, h, geo.NP))
    return None if lo >= geo.BIG else (lo, float(geo.disc_r_hi(disc, h, geo.NP)))


@dataclass(frozen=True)
class RigidSection:
    """One rigid part's section by ``z = h``: ``[r_lo, r_hi] x [-w/2, w/2]`` (mm)."""

    name: str
    r_lo: float
    r_hi: float
    half_width: float

    def polygon(self) -> np.ndarray:
        """The rectangle's corners ``(4, 2)`` in the finger's ``(e_r, e_t)`` frame (mm)."""
        w = self.half_width
        return np.array([[self.r_lo, -w], [self.r_hi, -w], [self.r_hi, w], [self.r_lo, w]])


def rigid_sections(parts: Parts, h: float, width: float) -> list[RigidSection]:
    """The sections of finger 0's cuboids and knuckles by ``z = h`` (mm)."""
    out = []
    named = [(f"link{k}", rect_interval(r, h)) for k, r in enumerate(parts.rigid)]
    named += [(f"knuckle{k + 1}", disc_interval(d, h)) for k, d in enumerate(parts.knuckles)]
    for name, iv in named:
        if iv is not None:
            out.append(RigidSection(name, iv[0], iv[1], 0.5 * width))
    return out


@dataclass(frozen=True)
class SoftSection:
    """A soft cylinder's section by ``z = h`` in the finger's ``(e_r, e_t)`` frame (mm).

    Attributes:
        link: the link index (0, 1, 2).
        rho: radial position of the link's axis line at ``h`` (the ellipse centre).
        major: ``r_s / |cos beta|``, the semi-axis along ``e_r``.
        minor: ``r_s``, the semi-axis along ``e_t``.
        r_lo, r_hi: the section's extent along ``e_r`` (the caps may truncate it).
        truncated: whether an end cap cuts the ellipse.
    """

    link: int
    rho: float
    major: float
    minor: float
    r_lo: float
    r_hi: float
    truncated: bool

    @property
    def a(self) -> float:
        """Distance along ``e_r`` from the centre to the innermost point (mm)."""
        return self.rho - self.r_lo

    def polygon(self, n: int = 181) -> np.ndarray:
        """The section's outline ``(2n, 2)``: the ellipse between ``r_lo`` and ``r_hi``."""
        x = np.linspace(self.r_lo, self.r_hi, n)
        y = self.minor * np.sqrt(np.clip(1.0 - ((x - self.rho) / self.major) ** 2, 0.0, None))
        return np.concatenate([np.column_stack([x, y]), np.column_stack([x[::-1], -y[::-1]])])


def soft_section(axis: Rect, r_soft: float, h: float, link: int = 0) -> SoftSection | None:
    """The section by ``z = h`` of the cylinder of radius ``r_soft`` about ``axis`` (mm).

    ``axis`` is the link's flexion-plane rectangle (its centre, unit axis
    ``(ar, az)`` and half length ``hs``). On the plane the distance from the axis
    is ``sqrt((xi cos beta)^2 + y^2)`` with ``xi = r - rho(h)``: an ellipse of
    semi-axes ``r_soft / |cos beta|`` and ``r_soft``, cut by the end caps along
    two lines ``r = const``. Its extent along ``e_r`` is that of the flexion
    plane's soft rectangle, so ``r_lo``, ``r_hi`` and ``rho`` come from the
    reference path's section functions (the same ``a = rho - r_lo`` as the
    quantities). Returns None where the plane misses the cylinder.
    """
    if abs(axis.az) < DIV_EPS:
        return None  # a horizontal link: outside the domain of the section formulas
    rect = axis.with_half_thickness(r_soft)
    cut = rect_interval(rect, h)
    if cut is None or cut[1] <= cut[0]:
        return None
    rho = float(rect.axis_r_at(h, geo.NP))
    major = r_soft / abs(axis.az)
    truncated = cut[0] > rho - major + SECTION_EPS or cut[1] < rho + major - SECTION_EPS
    return SoftSection(link, rho, major, r_soft, cut[0], cut[1], truncated)


def soft_sections(parts: Parts, r_soft: float, h: float) -> list[SoftSection]:
    """The sections of finger 0's three soft cylinders by ``z = h`` (those the plane cuts)."""
    out = [soft_section(ax, r_soft, h, k) for k, ax in enumerate(parts.soft_axes)]
    return [s for s in out if s is not None]


def bounding_soft_section(sections: list[SoftSection]) -> SoftSection | None:
    """The soft section nearest the hand axis: it bounds the room ``D/sqrt(3) - a``."""
    return min(sections, key=lambda s: s.r_lo) if sections else None


# ----------------------------------------------------------------- 3-D placements
@dataclass(frozen=True)
class Body3D:
    """A link's body in the hand frame (mm): centre, unit axis, unit normal, unit e_t."""

    centre: np.ndarray
    axis: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    half_length: float


def finger_bodies(rects: Sequence[Rect], phi_deg: float) -> list[Body3D]:
    """Flexion-plane rectangles of finger 0 placed as 3-D bodies of the finger at ``phi``."""
    c, s = math.cos(phi_deg * DEG), math.sin(phi_deg * DEG)
    e_r, e_t, e_z = np.array([c, s, 0.0]), np.array([-s, c, 0.0]), np.array([0.0, 0.0, 1.0])
    return [Body3D(r.cr * e_r + r.cz * e_z, r.ar * e_r + r.az * e_z, r.nr * e_r + r.nz * e_z,
                   e_t, r.hs) for r in rects]
