"""The files of a co-designed hand (``codesign --out DIR``), lengths in mm, angles in deg.

* ``design.toml``: the design (its foam the shared foam, ``foam_bounds`` equal to
  it), loadable by every command;
* ``result.json``: :meth:`~cagegrasp.optimize.codesign.CodesignResult.to_json`;
* ``hand.urdf`` and ``hand.srdf``: the URDF (metres, radians) and one group state
  per object range (``range0``, ``range1``, ...), every finger at that range's pose;
* ``coverage.png``: per pose its certified (exact) grasp range as a bar over the
  radius axis with the requested range beside it, and the design's finger
  silhouettes at the poses;
* ``view_range0.html``, ``view_range1.html``, ...: the hand in 3-D at each range's
  pose with the ball and its cage pocket at the range's ``R_min``
  (:func:`cagegrasp.studies.view.answer_view`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.urdf import hand_urdf
from cagegrasp.studies.export import GROUP, joint_names

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from cagegrasp.design.hand import HandDesign
    from cagegrasp.optimize.codesign import CodesignResult

DEG = math.pi / 180.0
FILES = ("design.toml", "result.json", "hand.urdf", "hand.srdf", "coverage.png")


def state_name(i: int) -> str:
    return f"range{i}"


def multi_srdf(design: HandDesign, poses: Sequence[tuple[float, float]]) -> str:
    """An SRDF with the group ``hand`` and one group state per pose ``(q1, q2)`` (deg in, rad out)."""
    joints = "".join(f'    <joint name="{j}"/>\n' for j in joint_names())
    states = ""
    for i, (q1, q2) in enumerate(poses):
        values = {1: q1 * DEG, 2: q2 * DEG}
        body = "".join(f'    <joint name="{j}" value="{values[int(j[-1])]:.17g}"/>\n'
                       for j in joint_names())
        states += (f'  <!-- {state_name(i)}: q1 = {q1:.6g} deg, q2 = {q2:.6g} deg -->\n'
                   f'  <group_state name="{state_name(i)}" group="{GROUP}">\n{body}  </group_state>\n')
    return (f'<?xml version="1.0"?>\n<!-- cagegrasp codesign: one grasp pose per object range of '
            f'design {design.name} (radians below) -->\n<robot name="{design.name}">\n'
            f'  <group name="{GROUP}">\n{joints}  </group>\n{states}</robot>\n')


def _corners(rc) -> list[tuple[float, float]]:
    """A rectangle's corners ``(r, z)`` (mm) for one pose."""
    return [(float(np.ravel(a)[0]), float(np.ravel(b)[0])) for a, b in rc.corners()]


def coverage_figure(result: CodesignResult) -> Figure:
    """The coverage figure (module docstring) as a matplotlib Figure."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    from cagegrasp.kinematics.hand_model import hand_model

    fig = Figure(figsize=(9.0, 4.2), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, width_ratios=[1.6, 1.0])
    n = len(result.ranges)
    colors = [f"C{i}" for i in range(n)]
    for i, r in enumerate(result.ranges):
        y = n - 1 - i
        ax.barh(y + 0.18, r.r_max - r.r_min, left=r.r_min, height=0.3, color="0.6",
                label="requested" if i == 0 else None)
        gr = (r.exact or {}).get("grasp_range")
        if gr:
            ok = r.certified
            ax.barh(y - 0.18, gr[1] - gr[0], left=gr[0], height=0.3, color=colors[i],
                    hatch=None if ok else "//", label="exact grasp range" if i == 0 else None)
            ax.text(gr[1], y - 0.18, f" {r.exact['verdict']}", va="center", fontsize=8)
    if result.cover is not None:
        for x in result.cover:
            ax.axvline(x, color="k", lw=0.8, ls="--")
    # the axis holds every bar whole, and the verdicts written after the exact ranges' ends
    ends = [e for r in result.ranges for e in ((r.r_min, r.r_max) + tuple((r.exact or {}).get("grasp_range") or ()))
            if e is not None and np.isfinite(e)]
    span = max(ends) - min(ends) or 1.0
    ax.set_xlim(min(ends) - 0.04 * span, max(ends) + 0.16 * span)
    ax.set_yticks(range(n), [f"pose {n - 1 - j}\nq=({result.ranges[n - 1 - j].q1:.1f}, "
                             f"{result.ranges[n - 1 - j].q2:.1f})" for j in range(n)])
    ax.set_xlabel("object radius (mm)")
    ax.set_title(f"exact grasp range per pose (colour) and requested range (grey)\n"
                 f"worst margin {result.margin:.2f} mm, foam {result.design.foam:.1f} mm", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    d = result.design
    hm = hand_model(d)
    for i, r in enumerate(result.ranges):
        parts = hm.parts(r.q1 * DEG, r.q2 * DEG)
        for rc in parts.soft(d.half_thickness + d.foam):
            ax2.add_patch(Polygon(_corners(rc), closed=True, fc=colors[i], alpha=0.15, ec="none"))
        for rc in parts.rigid:
            ax2.add_patch(Polygon(_corners(rc), closed=True, fc="none", ec=colors[i], lw=1.2))
    ax2.axvline(0.0, color="k", lw=0.6, ls=":")
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_aspect("equal")
    ax2.autoscale_view()
    ax2.set_xlabel("r (mm)")
    ax2.set_ylabel("z (mm)")
    ax2.set_title("finger 0 in its flexion plane, per pose", fontsize=9)
    return fig


def write_outputs(result: CodesignResult, out: str | Path, payload: dict | None = None) -> dict:
    """Write :data:`FILES` into the folder ``out`` (created if its parent exists).

    ``payload``: the answer's JSON when it says more than ``result.to_json()`` (``codesign
    --objects``: each object's placement, and a range's pose re-chosen for it); result.json
    is then that, and the ranges' poses are its own."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError("out", str(out), "must be a folder")
    if not out.parent.is_dir():
        raise InvalidParameterError("out", str(out), f"folder {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    d = result.design
    d.save(out / "design.toml")
    data = result.to_json() if payload is None else payload
    (out / "result.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    poses = [(r["q1"], r["q2"]) for r in data["ranges"]]
    text = hand_urdf(d, d.foam)
    first, rest = text.split("\n", 1)
    head = (f"<!-- cagegrasp codesign: design {d.name}, foam {d.foam:g} mm; metres and radians; "
            f"joints at zero here, one grasp pose per object range in hand.srdf -->")
    (out / "hand.urdf").write_text(f"{first}\n{head}\n{rest}")
    (out / "hand.srdf").write_text(multi_srdf(d, poses))
    coverage_figure(result).savefig(out / "coverage.png", dpi=120)
    from cagegrasp.studies.view import answer_view

    views = []
    for i, (r, (q1, q2)) in enumerate(zip(result.ranges, poses)):
        name = f"view_{state_name(i)}.html"
        answer_view(d, q1, q2, r.r_min, r.r_max, out / name,
                    title=f"{d.name} ({state_name(i)}): {r.r_min:g} to {r.r_max:g} mm")
        views.append(name)
    return {name: str(out / name) for name in FILES + tuple(views)}
