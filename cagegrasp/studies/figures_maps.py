"""The margin map over ``(q1, q2)`` at a foam thickness, and the optimiser's result figure.

:func:`margin_map` evaluates the margins of docs/geometry.md section 4 on a
grid of poses (vectorised, :func:`cagegrasp.kinematics.quantities.batch_quantities`
and :func:`cagegrasp.design.conditions.margins`); :func:`margin_map_figure` draws
the design margin, the feasible region, the condition that limits each region
and the optimum. :func:`plot_result` is the figure behind ``cagegrasp optimize
--plot``. The design margin is that of a condition
(:data:`~cagegrasp.design.conditions.CONDITIONS`): ``"sound"`` (the default: tip,
side, ``soft_sound``, fit) or ``"paper"`` (condition (25) with the fit
condition). Lengths in mm, angles in deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from matplotlib.colors import ListedColormap, TwoSlopeNorm
from matplotlib.patches import Patch

from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION, margins
from cagegrasp.design.hand import HandDesign, check_max_strain
from cagegrasp.kinematics.quantities import batch_quantities, check_condition, validate_foam, validate_range
from cagegrasp.studies.figures import FONT, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from cagegrasp.optimize.objects import ObjectResult
    from cagegrasp.optimize.result import Result

#: Colour of each limiting condition, by margin name.
LIMIT_COLOURS = {"tip": "#4c78a8", "side": "#f58518", "soft": "#54a24b",
                 "soft_sound": "#e45756", "fit": "#b279a2"}
LIMIT_LABELS = {"tip": "tip (22)", "side": "side (23)", "soft": "soft (24)",
                "soft_sound": "soft_sound (whole cage)", "fit": "fit (12)-(13)"}
INVALID = "#d9d9d9"


@dataclass(frozen=True)
class MarginMap:
    """The margins over a grid of poses (arrays of shape ``(n_q2, n_q1)``; mm, deg).

    Attributes:
        q1, q2: the grid's axes (deg).
        margins: every margin by name (tip, side, soft, soft_sound, fit).
        margin: the design margin, the minimum of the condition's four.
        limiting: index into :attr:`names` of the smallest of them (ties: the first).
        valid: collision-free and within the domain of the sufficient condition.
        feasible: valid and every margin of the condition positive.
        r_min, r_max, foam, max_strain: the case.
        condition: ``"sound"`` or ``"paper"``; ``names`` its four margins
            (:data:`~cagegrasp.design.conditions.CONDITIONS`).
    """

    q1: np.ndarray
    q2: np.ndarray
    margins: dict
    margin: np.ndarray
    limiting: np.ndarray
    valid: np.ndarray
    feasible: np.ndarray
    r_min: float
    r_max: float
    foam: float
    max_strain: float
    condition: str = DEFAULT_CONDITION

    @property
    def names(self) -> tuple[str, ...]:
        return CONDITIONS[self.condition]

    def best(self) -> tuple[float, float, float]:
        """``(q1, q2, margin)`` of the grid point with the largest design margin among valid poses."""
        m = np.where(self.valid, self.margin, -np.inf)
        j, i = np.unravel_index(int(np.argmax(m)), m.shape)
        return float(self.q1[i]), float(self.q2[j]), float(m[j, i])


def margin_map(design: HandDesign, *, radius: float | None = None, r_min: float | None = None,
               r_max: float | None = None, foam: float | None = None,
               max_strain: float | None = None, n: int = 81, condition: str = DEFAULT_CONDITION) -> MarginMap:
    """The margins on an ``n x n`` grid over the design's joint limits at one foam (mm);
    the design margin is the ``condition``'s (``"sound"`` or ``"paper"``)."""
    condition = check_condition(condition)
    lo, hi = validate_range(radius, r_min, r_max)
    f = validate_foam(design, foam)
    ms = design.max_strain if max_strain is None else check_max_strain(max_strain)
    q1 = np.linspace(*design.q1_limits, n)
    q2 = np.linspace(*design.q2_limits, n)
    Q1, Q2 = np.meshgrid(q1, q2)
    b = batch_quantities(design, Q1, Q2, f, ms)
    m = margins(lo, hi, b.d_tip, b.L, b.D, b.a, b.R_fit, b.S_axis)
    stack = np.stack([m[k] for k in CONDITIONS[condition]])
    valid = b.collision_free & b.applicable
    margin = stack.min(axis=0)
    return MarginMap(q1, q2, m, margin, stack.argmin(axis=0), valid, valid & (margin > 0.0),
                     lo, hi, f, ms, condition)


class Mark(NamedTuple):
    """The map's optimum (deg, mm) and what placed it (``mark[:4]`` is ``(q1, q2, margin, label)``).

    ``note``: why the optimiser did not place it (its error, one line), ``None`` if it did.
    """

    q1: float
    q2: float
    margin: float
    label: str
    note: str | None = None

    def to_json(self) -> dict:
        """The JSON of ``plot --kind map --json`` (``margin_mm`` null where no pose is valid)."""
        return {"q1_deg": self.q1, "q2_deg": self.q2,
                "margin_mm": self.margin if math.isfinite(self.margin) else None,
                "label": self.label, "note": self.note}


def optimum(design: HandDesign, mmap: MarginMap) -> Mark:
    """The optimiser's pose at the map's case (the foam fixed at the map's), or the grid argmax.

    :func:`cagegrasp.optimize.optimizer.optimize` with ``foam`` fixed at the map's
    foam, the map's range, ``max_strain`` and condition, the smooth condition only
    (``certify=False``: the map shows the smooth margins; about 0.1 s, no table is
    built). An infeasible case is still an optimum (its margin is negative). If
    the optimiser fails (it did not converge, or no pose is collision-free) the
    best grid point is marked instead and :attr:`Mark.note` says why; the figure
    shows that note and ``plot --json`` reports it.
    """
    from cagegrasp.exceptions import CagegraspError
    from cagegrasp.optimize.optimizer import optimize

    try:
        res = optimize(design, r_min=mmap.r_min, r_max=mmap.r_max, foam=mmap.foam,
                       max_strain=mmap.max_strain, condition=mmap.condition, certify=False)
    except CagegraspError as exc:
        q1, q2, m = mmap.best()
        note = " ".join(f"the optimiser failed ({type(exc).__name__}: {exc}); marked: the best "
                        "grid point".split())
        return Mark(q1, q2, m, "grid argmax (optimiser failed)", note)
    return Mark(float(res.q1), float(res.q2), float(res.margin), "optimum (optimize, foam fixed)")


def _style(ax, title: str) -> None:
    ax.set_xlabel("q1 (deg)", fontsize=FONT)
    ax.set_ylabel("q2 (deg)", fontsize=FONT)
    ax.tick_params(labelsize=FONT - 1)
    ax.set_title(title, fontsize=FONT + 1)


#: Cells within this of the map's largest margin (mm) form its plateau: where one bound of the
#: margin (the side cap ``L_base``, docs/geometry.md section 3) holds it constant.
PLATEAU_MM = 1e-6  # tol-ok: a figure's contour, documented above


def _feasible_contours(ax, mm: MarginMap, top: float) -> None:
    """Thin contours of the design margin at every whole mm inside the feasible band, labelled,
    so its gradient reads even where the colour is dark; the plateau at the largest margin
    (a bound such as the side cap, not a colour map's saturation) is outlined and hatched."""
    inside = np.where(mm.valid, mm.margin, -1.0)
    levels = np.arange(1.0, np.floor(top - PLATEAU_MM) + 1.0)
    if levels.size:
        cs = ax.contour(mm.q1, mm.q2, inside, levels=levels, colors="0.15", linewidths=0.5)
        ax.clabel(cs, fmt="%g", fontsize=FONT - 3, inline=True)
    plateau = mm.valid & (mm.margin >= top - PLATEAU_MM)
    if top > 0.0 and plateau.sum() > 1:
        ax.contourf(mm.q1, mm.q2, plateau.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["...."])
        ax.contour(mm.q1, mm.q2, plateau.astype(float), levels=[0.5], colors="0.15",
                   linewidths=0.8, linestyles="--")
        which = mm.names[int(np.bincount(mm.limiting[plateau].astype(int)).argmax())]
        ax.plot([], [], ls="--", color="0.15", lw=0.8,
                label=f"plateau at the largest margin {top:.2f} mm, {which} limiting "
                      f"({100 * plateau.sum() / mm.valid.sum():.0f}% of the valid poses)")


def margin_map_figure(design: HandDesign, *, radius: float | None = None, r_min: float | None = None,
                      r_max: float | None = None, foam: float | None = None,
                      max_strain: float | None = None, n: int = 81, mark: tuple | None = None,
                      mmap: MarginMap | None = None, pose: tuple[float, float] | None = None,
                      condition: str = DEFAULT_CONDITION) -> Figure:
    """The design margin and the limiting condition over ``(q1, q2)`` at one foam thickness.

    ``condition``: whose design margin (``"sound"``, the default, limited by
    ``soft_sound`` where the soft parts limit, or ``"paper"``, by (24)); a given
    ``mmap`` carries its own. Left: the design margin (mm; blue positive, red negative), the feasible
    region's boundary (margin 0) and, grey, the poses in collision or outside
    the domain. Right: which of the four conditions limits each region. Both
    mark the optimum (``mark = (q1, q2, margin, label)``, default :func:`optimum`)
    and, if given, a ``pose = (q1, q2)`` (deg) as a white circle. A mark with a
    ``note`` (:class:`Mark`: the optimiser failed) shows it in red at the bottom.
    """
    mm = mmap or margin_map(design, radius=radius, r_min=r_min, r_max=r_max, foam=foam,
                            max_strain=max_strain, n=n, condition=condition)
    mark = mark or optimum(design, mm)
    note = mark[4] if len(mark) > 4 else None
    fig = new_figure(10.0, 4.4)
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    extent = (mm.q1[0], mm.q1[-1], mm.q2[0], mm.q2[-1])
    grey = np.ma.masked_where(mm.valid, np.ones_like(mm.margin))
    vals = np.ma.masked_where(~mm.valid, mm.margin)
    lo_v = min(float(vals.min()) if vals.count() else -1.0, -1e-6)  # tol-ok: the norm needs lo < 0 < hi
    hi_v = max(float(vals.max()) if vals.count() else 1.0, 1e-6)  # tol-ok: the norm needs lo < 0 < hi
    norm = TwoSlopeNorm(0.0, lo_v, hi_v)  # each sign uses its whole half of the colour map
    im = ax1.imshow(vals, origin="lower", extent=extent, aspect="auto", cmap="RdBu", norm=norm,
                    interpolation="nearest")
    cb = fig.colorbar(im, ax=ax1, shrink=0.9)
    cb.set_ticks([lo_v, 0.5 * lo_v, 0.0, 0.5 * hi_v, hi_v])
    cb.ax.yaxis.set_major_formatter("{x:.1f}")
    cb.set_label("design margin (mm)", fontsize=FONT)
    cb.ax.tick_params(labelsize=FONT - 1)
    _feasible_contours(ax1, mm, hi_v)
    cats = np.ma.masked_where(~mm.valid, mm.limiting)
    ax2.imshow(cats, origin="lower", extent=extent, aspect="auto", interpolation="nearest",
               cmap=ListedColormap([LIMIT_COLOURS[k] for k in mm.names]), vmin=-0.5, vmax=3.5)
    for ax in (ax1, ax2):
        ax.imshow(grey, origin="lower", extent=extent, aspect="auto",
                  cmap=ListedColormap([INVALID]), interpolation="nearest")
        if np.any(mm.feasible) and not np.all(mm.feasible[mm.valid]):
            ax.contour(mm.q1, mm.q2, np.where(mm.valid, mm.margin, -1.0), levels=[0.0],
                       colors="black", linewidths=1.4)
        ax.plot([mark[0]], [mark[1]], marker="*", ms=14, color="gold", mec="black", mew=0.8,
                ls="none", label=f"{mark[3]}: q1 {mark[0]:.1f}\u00b0, q2 {mark[1]:.1f}\u00b0, "
                                 f"margin {mark[2]:.2f} mm")
        if pose is not None:
            ax.plot([pose[0]], [pose[1]], marker="o", ms=8, color="white", mec="black", mew=1.0,
                    ls="none", label=f"given pose: q1 {pose[0]:g}\u00b0, q2 {pose[1]:g}\u00b0")
    rng = f"R = {mm.r_min:g} mm" if mm.r_min == mm.r_max else f"R = {mm.r_min:g} to {mm.r_max:g} mm"
    _style(ax1, "design margin; black line: feasible boundary, thin: every mm")
    _style(ax2, "limiting condition")
    ax2.set_ylabel("")
    handles = [Patch(fc=LIMIT_COLOURS[k], label=LIMIT_LABELS[k]) for k in mm.names]
    handles.append(Patch(fc=INVALID, label="collision or |beta| > 80\u00b0"))
    ax2.legend(handles=handles, loc="upper right", fontsize=FONT - 1, framealpha=0.9)
    fig.legend(*ax1.get_legend_handles_labels(), loc="outside lower center", fontsize=FONT - 1,
               frameon=False, ncol=2)
    fig.suptitle(f"{design.name}: margins over (q1, q2), {rng}, foam {mm.foam:g} mm, "
                 f"max_strain {mm.max_strain:g}, {mm.condition} condition; "
                 f"feasible {100 * mm.feasible.mean():.0f}% of the grid",
                 fontsize=FONT + 1)
    if note:
        fig.text(0.01, 0.005, note, fontsize=FONT - 2, color="#b00000", ha="left", va="bottom",
                 wrap=True)
    return fig


def plot_result(design: HandDesign, result: Result | ObjectResult, path: str | Path, *,
                r_min: float | None = None, r_max: float | None = None,
                condition: str | None = None) -> Figure:
    """The figure of an optimiser result (``cagegrasp optimize --plot FILE``), saved to ``path``.

    The margin map at the result's foam thickness and max_strain with the
    result's pose marked as the optimum. ``result`` needs ``q1, q2, foam,
    margin`` and the object range ``r_min, r_max`` (attributes, or pass them).
    The map's condition is ``condition``, else the result's ``condition``
    attribute, else the default (``"sound"``). The file type follows the
    extension (png, svg, pdf).

    Returns:
        The Figure (also written to ``path``).
    """
    lo = getattr(result, "r_min", None) if r_min is None else r_min
    hi = getattr(result, "r_max", None) if r_max is None else r_max
    ms = getattr(result, "max_strain", None)
    d = design if ms is None else design.replace(max_strain=ms)
    cond = condition or getattr(result, "condition", None) or DEFAULT_CONDITION
    mark = (float(result.q1), float(result.q2), float(result.margin), "optimum")
    fig = margin_map_figure(d, r_min=lo, r_max=hi, foam=result.foam, mark=mark, condition=cond)
    fig.savefig(path, dpi=150)
    return fig
