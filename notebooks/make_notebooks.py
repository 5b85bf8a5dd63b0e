"""Write the notebooks of this folder from the cell sources below; ``--execute`` runs them.

Each notebook is a list of cells ``(kind, source)`` and one entry of
:data:`NOTEBOOKS` (file name -> cells); a new notebook is one more list and one
more entry. ``python notebooks/make_notebooks.py`` writes them without outputs;
``make notebooks`` (``--execute``) also runs every notebook in full, on a
kernel of this interpreter, and stores its outputs (figures, 3-D views) so that
a reader browsing the repository sees the results. Every notebook carries the
hash of its cells (:func:`source_hash`) in its metadata
(``metadata.cagegrasp.source_sha256``): tests/test_notebooks.py checks that each
stored notebook was produced from the cells here, and runs each with
``CAGEGRASP_QUICK=1`` (smaller grids and fewer cases, read by the notebooks).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent

PAPER = [
    ("md", """# Reproducing Maeda, Kodera and Egawa (ICRA 2012)

Both worked examples of *Caging-Based Grasping by a Robot Hand with Rigid and Soft Parts*,
computed by cagegrasp: the three disc robots of Section III (condition (21)) and the
three-fingered hand of Section IV (conditions (22)-(25)). Lengths in mm, angles in degrees."""),
    ("code", """%matplotlib inline
import math, os
from cagegrasp.design.planar import equilateral
from cagegrasp.design.conditions import condition_25_threshold, margins
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.quantities import check_pose, pose_quantities
from cagegrasp.studies.figures import formation_figure, section_figure, finger_figure
from cagegrasp.studies.figures_hand import hand_figure
from cagegrasp.studies.figures_maps import margin_map_figure
from cagegrasp.studies.view import hand_view, inline
QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids"""),
    ("md", """## Section III-B: three iRobot Create robots

`r_rigid = 168`, foam of 30 mm (`r_soft = 198`), a pallet of `R_obj = 150`, robots `d_ij = 600` apart.
Caging needs the sector angles (18) to sum to at most 180 deg, grasping needs those of (20) to exceed it."""),
    ("code", """with_foam = equilateral(168.0, 198.0, 600.0)
no_foam = equilateral(168.0, 168.0, 600.0)
for label, system in (("with foam", with_foam), ("without foam", no_foam)):
    r = system.condition_21(150.0)
    print(f"{label:13s} sum theta = {math.degrees(r.theta):6.2f} deg, sum theta' = "
          f"{math.degrees(r.theta_soft):6.2f} deg: caging {r.caging}, condition (21) {r.holds}")"""),
    ("md", "With foam the soft parts fill the cage (Fig. 6); without it the pallet is only caged (Fig. 7)."),
    ("code", "formation_figure(with_foam, 150.0)"),
    ("code", "formation_figure(no_foam, 150.0)"),
    ("md", """## Section IV-C: the softball in the three-fingered hand

The paper gives `d_tip = 68`, `L = 77`, `D = 126`, `a = 45` and `R_obj = 42.5`; condition (25) asks
`R_obj > max(d_tip/sqrt(3), L/2, D/sqrt(3) - a)`."""),
    ("code", """threshold = condition_25_threshold(68.0, 77.0, 126.0, 45.0)
m = margins(42.5, 42.5, 68.0, 77.0, 126.0, 45.0, R_fit=math.inf)
print(f"threshold {threshold:.2f} mm, margin {42.5 - threshold:.2f} mm, limited by "
      f"{min(('tip', 'side', 'soft'), key=m.get)}")"""),
    ("md", """The paper does not give the hand's link dimensions. The bundled design `maeda2012` reaches its
four figures at `q1 = 0`, `q2 = 30` deg (docs/geometry.md section 7), computed here from the
Pinocchio model of the hand:"""),
    ("code", """design = load_design("maeda2012")
q = pose_quantities(design, 0.0, 30.0)
res = check_pose(design, 0.0, 30.0, radius=42.5)
print(f"d_tip {q.d_tip:.1f}, L {q.L:.1f}, D {q.D:.1f}, a {q.a:.1f}, R_fit {q.R_fit:.1f} mm")
print({k: round(v, 2) for k, v in res.margins.items()}, "->", res.limiting, "holds:", res.holds)"""),
    ("md", "The cross-section at `h_star` (Fig. 11b), the finger in its flexion plane with the fit sphere, and the hand:"),
    ("code", "section_figure(design, 0.0, 30.0, radius=42.5)"),
    ("code", "finger_figure(design, 0.0, 30.0, radius=42.5)"),
    ("code", "hand_figure(design, 0.0, 30.0, radius=42.5)"),
    ("md", """The same hand in 3-D (drag to turn it, wheel to zoom), with the cage pocket: the centres from
which the 42.5 mm ball cannot escape, green where it presses the foam. `cagegrasp view maeda2012
--q1 0 --q2 30 --radius 42.5 --pocket --out hand.html` writes this page; it opens offline in any
browser."""),
    ("code", """view = hand_view(design, 0.0, 30.0, "paper_view.html", radius=42.5, pocket=True)
inline(view)"""),
    ("md", """Where else in the joint space the softball is grasped: the design margin over `(q1, q2)` at the
nominal 27 mm foam, with the condition that limits each region (the white circle is the paper's pose)."""),
    ("code", "margin_map_figure(design, radius=42.5, pose=(0.0, 30.0), n=7 if QUICK else 61)"),
]

STUDY = [
    ("md", """# Design study: foam thickness, max_strain and the widest object range

For the bundled hand, how wide a range of ball radii `[R_min, R_max]` can one pose grasp, and how
does that depend on the foam thickness and on how far the foam compresses (`max_strain`)?
A sweep over object ranges, fixed foam thicknesses and max_strain answers it; each case is
optimised over the pose. Lengths in mm."""),
    ("code", """%matplotlib inline
import os, tempfile, time
from pathlib import Path
import numpy as np
from cagegrasp.design.hand import load_design
from cagegrasp.studies.sweep import foam_pairs, make_cases, read_rows, run_sweep
from cagegrasp.studies.figures import new_figure

design = load_design("maeda2012")
QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids
foams = (10.0, 30.0) if QUICK else (10.0, 20.0, 30.0, 40.0)
strains = (1.0,) if QUICK else (0.6, 1.0)
r_mins, r_maxs = ((40.0,), (46.0, 50.0)) if QUICK else ((38.0, 40.0, 42.0), (46.0, 50.0, 54.0))
jobs = None if QUICK else 2  # the quick run stays in process (no worker start-up)
cases = make_cases(None, r_mins, r_maxs, [(f, f) for f in foams], strains)
print(len(cases), "cases")"""),
    ("md", "The same sweep as `cagegrasp sweep maeda2012 --r-min 38:42:2 --r-max 46:54:4 --foam 10:40:10 --max-strain 0.6,1 --jobs 2 --out study.csv`:"),
    ("code", """out = Path(tempfile.mkdtemp()) / "study.csv"
t0 = time.perf_counter()
summary = run_sweep(design, cases, out, jobs=jobs)
print(f"{summary.written} rows in {time.perf_counter() - t0:.1f} s, {summary.feasible} feasible")
rows = read_rows(out)
rows[0]"""),
    ("md", "The widest feasible range per foam and max_strain (on the sweep's coarse grid of radii):"),
    ("code", """def widest(rows, foam, strain):
    ok = [r for r in rows if float(r["foam_min"]) == foam and float(r["max_strain"]) == strain
          and r["feasible"] == "true"]
    return max(ok, key=lambda r: float(r["r_max"]) - float(r["r_min"]), default=None)

table = {}
for s in strains:
    for f in foams:
        w = widest(rows, f, s)
        table[s, f] = 0.0 if w is None else float(w["r_max"]) - float(w["r_min"])
        print(f"max_strain {s:.1f} foam {f:4.0f} mm: " + ("none" if w is None else
              f"R {w['r_min']} to {w['r_max']} mm at q1 {float(w['q1']):.1f}, q2 {float(w['q2']):.1f} deg"))"""),
    ("md", """A check without the sweep: at a pose the range is `(max(d_tip/sqrt3, L/2, D/sqrt3 - a), R_fit)`,
so the widest width is the largest `R_fit - max(...)` over the valid poses (a fine grid, vectorised)."""),
    ("code", """from cagegrasp.kinematics.quantities import batch_quantities
step = 10.0 if QUICK else 2.5
Q1, Q2 = np.meshgrid(np.arange(-20, 60.1, step), np.arange(0, 60.1, step))
direct = {}
for s in strains:
    for f in foams:
        b = batch_quantities(design, Q1, Q2, f, s)
        lower = np.maximum.reduce([b.d_tip / np.sqrt(3), b.L / 2, b.D / np.sqrt(3) - b.a])
        direct[s, f] = float(np.max(np.where(b.collision_free & b.applicable, b.R_fit - lower, -np.inf)))
fig = new_figure(6.0, 4.0)
ax = fig.add_subplot()
for s, colour in zip(strains, ("#4c78a8", "#54a24b")):
    ax.plot(foams, [table[s, f] for f in foams], "o-", color=colour, label=f"sweep, max_strain {s:g}")
    ax.plot(foams, [direct[s, f] for f in foams], "--", color=colour, lw=1,
            label=f"R_fit - max(...), max_strain {s:g}")
ax.set_xlabel("foam thickness (mm)")
ax.set_ylabel("widest range R_max - R_min (mm)")
ax.set_title("maeda2012: widest object range one pose grasps")
ax.legend(fontsize=7)
fig"""),
    ("md", """Reading the plot: with little foam the soft parts do not fill the cage and condition (24) binds;
with more foam the incompressible part `(1 - max_strain) * foam` shrinks the fit sphere, so the
widest range peaks at a foam thickness that grows with `max_strain`; with foam that compresses
fully (`max_strain = 1`) more foam never hurts. Both curves are lower bounds of the true widest
width: the sweep's through its grid of radii (2 mm steps at the lower end, 4 mm at the upper),
the direct check's through its 2.5 deg grid of poses; where they differ the larger is the better
estimate."""),
]


SELECT = [
    ("md", """# Grasp pose selection from robot code

A pick-and-place program knows roughly how big the next object is and needs joint targets for
the hand. `select_pose` answers with the pose that leaves every condition of the paper the
largest margin at the hand's foam. The first call builds the solver; later calls reuse it and
warm-start from the previous answer, which is fastest when consecutive objects are alike.
Lengths in mm, angles in degrees (radians only where the robot's joint interface wants them)."""),
    ("code", """%matplotlib inline
import math, os, time
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import CagegraspError
from cagegrasp.optimize.select import select_pose
from cagegrasp.studies.figures import new_figure, section_figure
QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids

design = load_design("maeda2012")
t0 = time.perf_counter()
select_pose(design, radius=42.5)   # the first call builds and caches the solver
print(f"first call (builds the solver): {1000 * (time.perf_counter() - t0):.0f} ms")"""),
    ("md", "The objects of the shift, a radius each, or a range where the size varies (fruit):"),
    ("code", """objects = {"softball": 42.5, "orange": (38.0, 44.0), "grapefruit": 47.0, "apple": 40.0,
           "tennis ball": 33.5, "melon": 60.0}
results, times = {}, {}
for name, size in objects.items():
    rng = dict(radius=size) if not isinstance(size, tuple) else dict(r_min=size[0], r_max=size[1])
    t0 = time.perf_counter()
    res = select_pose(design, **rng)
    times[name] = 1000 * (time.perf_counter() - t0)
    results[name] = res
    print(f"{name:12s} q1 {res.q1:6.2f} q2 {res.q2:6.2f} deg  margin {res.margin:6.2f} mm "
          f"({res.limiting:4s})  {'grasp' if res.feasible else 'NO GRASP'}  {times[name]:5.1f} ms")"""),
    ("md", "A vision system re-estimating one ball's radius on every frame. There is no warm start: each answer is a function of its arguments only, so the same estimates give the same poses in any order and from any thread."),
    ("code", """estimates = [42.5 + 0.1 * math.sin(k) for k in range(5 if QUICK else 20)]
t0 = time.perf_counter()
poses = [select_pose(design, radius=r) for r in estimates]
per_call = 1000 * (time.perf_counter() - t0) / len(estimates)
print(f"{per_call:.1f} ms per call; q2 from {min(p.q2 for p in poses):.2f} to {max(p.q2 for p in poses):.2f} deg")"""),
    ("md", "What the controller gets: joint targets in radians for every finger, only for objects the hand grasps."),
    ("code", """def joint_targets(res):
    return {f"f{i}_q{k}": math.radians(v) for i in range(3) for k, v in ((1, res.q1), (2, res.q2))}

for name, res in results.items():
    if res.feasible:
        print(name, {j: round(v, 4) for j, v in joint_targets(res).items() if j.startswith("f0")})
    else:
        print(name, "-> skip:", res.advice)"""),
    ("md", "Bad input is an exception with the field named, never a wrong pose:"),
    ("code", """try:
    select_pose(design, radius=-3.0)
except CagegraspError as exc:
    print(type(exc).__name__, ":", exc)"""),
    ("md", "Timings per call (after the first) and the section of the softball's pose:"),
    ("code", """fig = new_figure(6.0, 3.0)
ax = fig.add_subplot()
ax.barh(list(times), list(times.values()), color="#4c78a8")
ax.set_xlabel("select_pose time (ms)")
ax.set_title("grasp pose selection, maeda2012 at 27 mm foam")
fig"""),
    ("code", """r = results["softball"]
section_figure(design, r.q1, r.q2, radius=42.5)"""),
]


EXACT = [
    ("md", """# Exact against sufficient: how conservative is condition (25)?

The paper's condition (25) is sufficient only; Section V calls the necessary and sufficient
condition very difficult to derive. cagegrasp computes it numerically for a sphere
(docs/geometry.md section 6): the exact grasp range `(lo, hi]` of a pose, every figure with
an error bound derived from the grid spacing. Here we compare its lower end with the
right-hand side of (25), `max(d_tip/sqrt(3), L/2, D/sqrt(3) - a)`, and with the sound
condition the optimiser uses by default, `max(d_tip/sqrt(3), L/2, S_axis)` (`S_axis`: the
largest ball on the hand axis between the palm and the tip opening clear of every rigid and
soft body, docs/geometry.md section 4), over the `(q1, q2)` plane of the bundled hand.
Lengths in mm, angles in degrees."""),
    ("code", """%matplotlib inline
import os, time
import numpy as np
import matplotlib.pyplot as plt
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import CollisionError
from cagegrasp.kinematics.exact import conservatism, exact_grasp_range
from cagegrasp.kinematics.quantities import check_pose, pose_quantities
QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids

design = load_design("maeda2012")"""),
    ("md", "## One pose: the softball of Section IV-C"),
    ("code", """t0 = time.perf_counter()
res = exact_grasp_range(design, 0.0, 30.0, tolerance=0.25)
print(f"{time.perf_counter() - t0:.2f} s")
print("rigid caging (E, F]:", np.round(res.rigid_range, 2), " soft pocket top:", round(res.soft_sup, 2))
print("exact grasp range:", np.round(res.grasp_range, 2), "+-", round(res.bound, 2), "mm;",
      "R = 42.5:", res.verdict(42.5))
print(conservatism(design, 0.0, 30.0, tolerance=0.25, result=res))"""),
    ("md", """At this pose the tip opening is the escape route and its saddle lies on the hand axis, so
(22) is exact: (25) and the exact lower end agree within the bound.

## Over the (q1, q2) plane

The difference `(25) - exact lo` (positive: the paper's condition asks for that much more
radius than the object needs), at a 0.5 mm bound to keep this notebook quick. The same
exact check gives the sound condition's difference `sound - exact lo` below."""),
    ("code", """q1s, q2s = (np.arange(-15.0, 26.0, 20.0), np.arange(0.0, 61.0, 30.0)) if QUICK else \\
    (np.arange(-15.0, 26.0, 5.0), np.arange(0.0, 61.0, 15.0))
diff = np.full((q2s.size, q1s.size), np.nan)
diff_sound = np.full_like(diff, np.nan)
pairs = []        # (25), exact lo, its bound, sound, the exact soft_sup, S_axis, the rigid part
t0 = time.perf_counter()
for i, q2 in enumerate(q2s):
    for j, q1 in enumerate(q1s):
        try:
            ex = exact_grasp_range(design, q1, q2, tolerance=0.5)
        except CollisionError:
            continue
        c = conservatism(design, q1, q2, tolerance=0.5, result=ex)
        if c["exact_lo"] is not None and c["applicable"]:
            q = pose_quantities(design, q1, q2)
            rigid = max(q.d_tip / np.sqrt(3), q.L / 2)
            sound = max(rigid, q.S_axis)
            diff[i, j] = c["difference"]
            diff_sound[i, j] = sound - c["exact_lo"]
            pairs.append((c["condition_25"], c["exact_lo"], c["bound"], sound, ex.soft_sup, q.S_axis,
                          rigid))
print(f"{np.isfinite(diff).sum()} poses with a cage in {time.perf_counter() - t0:.1f} s")"""),
    ("code", """def annotated_map(fig, ax, values, title):
    \"\"\"A (q2, q1) grid of values (mm) as an image with each cell's value written in it.\"\"\"
    im = ax.imshow(values, origin="lower", cmap="viridis", aspect="auto",
                   extent=(q1s[0] - 2.5, q1s[-1] + 2.5, q2s[0] - 7.5, q2s[-1] + 7.5))
    for i, q2 in enumerate(q2s):
        for j, q1 in enumerate(q1s):
            if np.isfinite(values[i, j]):
                ax.text(q1, q2, f"{values[i, j]:.1f}", ha="center", va="center", fontsize=8, color="w")
    ax.set(xlabel="q1 (deg)", ylabel="q2 (deg)", title=title)
    fig.colorbar(im, ax=ax, label="mm")


fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
annotated_map(fig, ax1, diff, "(25) minus exact lower end (mm)")
p = np.array(pairs)
ax2.errorbar(p[:, 0], p[:, 1], yerr=p[:, 2], fmt="o", ms=4, capsize=2)
lim = [p[:, :2].min() - 1, p[:, :2].max() + 1]
ax2.plot(lim, lim, "k--", lw=1, label="exact = (25)")
ax2.set(xlabel="(25): max(d_tip/sqrt3, L/2, D/sqrt3 - a) (mm)", ylabel="exact lower end (mm)",
        title="exact against sufficient, with bounds")
ax2.legend()
fig.tight_layout()
fig"""),
    ("md", """Where the fingers close (`q1` above about 10 deg) (25) is limited by the side gap of the vertical
base links, `L/2 = 38.41` mm, at every pose; yet the closing proximal and distal links block
that gap higher up, so the exact escape threshold is lower: (25) is conservative there by up to
about 2.7 mm. Where the tip opening limits, (25) is exact within the bound.

## The sound condition beside (25) and the exact range

The sound condition replaces (24), `D/sqrt(3) - a` at `h_star`, by `S_axis`, the room the soft
parts leave on the axis at every height. The exact lower end is `max(E, soft_sup)`: `E` the
rigid escape threshold, `soft_sup` the largest ball anywhere in the cage pocket clear of the
soft parts. Since the axis lies in the pocket, `S_axis <= soft_sup`; the sound condition is
exact where the pocket's widest point is on the axis, and the optimiser's certification (the
exact check at its answer, whose witness becomes a cut) covers the poses where it is not.
Below: `sound - exact lo` over the same grid, and both thresholds against the exact end, each
with the exact check's bound."""),
    ("code", """p = np.array(pairs)
c25, lo, bound, sound, soft_sup, s_axis, rigid = p.T
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
annotated_map(fig, ax1, diff_sound, "sound condition minus exact lower end (mm)")
ax2.errorbar(lo, c25, xerr=bound, fmt="o", ms=4, capsize=2, label="(25)")
ax2.errorbar(lo, sound, xerr=bound, fmt="s", ms=4, capsize=2, mfc="none", label="sound")
lim = [p[:, [0, 1, 3]].min() - 1, p[:, [0, 1, 3]].max() + 1]
ax2.plot(lim, lim, "k--", lw=1, label="= exact")
ax2.set(xlabel="exact lower end max(E, soft_sup) (mm)", ylabel="threshold (mm)",
        title="the two conditions against the exact end")
ax2.legend()
fig.tight_layout()
fig"""),
    ("code", """d_sound, d25 = sound - lo, c25 - lo
print(f"sound - exact lo: median {np.median(d_sound):.2f}, range [{d_sound.min():.2f}, "
      f"{d_sound.max():.2f}] mm; (25) - exact lo: median {np.median(d25):.2f} mm")
print(f"poses where sound is within the bound of exact: {np.sum(np.abs(d_sound) <= bound)} of {len(lo)}")
print(f"poses where sound is below exact by more than the bound (the cut loop's job): "
      f"{np.sum(d_sound < -bound)}; where (25) is: {np.sum(d25 < -bound)}")
print(f"the soft part sets the threshold at {np.sum(c25 > rigid)} poses for (25), "
      f"{np.sum(sound > rigid)} for sound; the two thresholds are equal at "
      f"{np.sum(np.isclose(sound, c25, atol=1e-9))} of {len(lo)}")
over = s_axis - soft_sup
print(f"S_axis above the exact soft_sup by more than the bound at {np.sum(over > bound)} poses "
      f"(largest {over.max():.2f} mm): there S_axis counts axis points outside the cage pocket, "
      f"which can only make soft_sound more cautious")"""),
    ("md", """The two conditions differ only in their soft part, so only where a soft part sets the
threshold (counted above); elsewhere the rigid part (`d_tip/sqrt(3)` or `L/2`) sets both.
Where `S_axis` exceeds `soft_sup`, the axis point with that clearance is not in the cage
pocket (the exact check's soft end only counts centres the rigid parts cage), so the sound
condition asks for more than needed there. The case where the sound condition matters is a
pocket the paper's (24) misses, as in the next one.

## A finding: (24) at `h_star` alone is not sufficient

The soft condition (24) is evaluated at one height, `h_star`, where the side gap is largest.
The exact check found poses where all four margins are positive and yet the ball is *not*
grasped: lower in the cage the soft parts leave more room than the ball needs, so it sits there
free, caged but not held. One of the cases kept in the test suite:"""),
    ("code", """bad = load_design("compact_gripper").replace(
    name="counterexample", finger_base_radius=35.18788788895648, link_thickness=13.01691040330564,
    link_lengths=(18.508065105257987, 22.448972353461812, 28.339480979771373),
    link_width=12.246044604381328, foam=4.987863248303388, max_strain=0.7551516248693426)
q1, q2, R = -2.7597556233630964, 50.97659671902995, 23.779932173627362
chk = check_pose(bad, q1, q2, radius=R, condition="paper")
ex = exact_grasp_range(bad, q1, q2, tolerance=0.25)
print("margins:", {k: round(v, 2) for k, v in chk.margins.items()}, "-> (25) holds:", chk.holds)
print(f"h_star = {chk.quantities.h_star:.1f} mm; exact soft pocket top {ex.soft_sup:.2f} +- "
      f"{ex.soft_bound:.2f} mm > R = {R:.2f}: verdict {ex.verdict(R)}")"""),
    ("md", """The sound condition sees that pocket: `S_axis`, the room on the axis at every height, is
larger than `R`, so `soft_sound` is negative and the sound condition refuses the pose, as the
exact check does."""),
    ("code", """snd = check_pose(bad, q1, q2, radius=R)   # the default, sound condition
print(f"S_axis = {snd.quantities.S_axis:.2f} mm at z = {snd.quantities.z_soft:.1f} mm against the "
      f"exact {ex.soft_sup:.2f} +- {ex.soft_bound:.2f} mm; soft_sound = {snd.margins['soft_sound']:.2f} mm, "
      f"holds: {snd.holds}, limited by {snd.limiting}")"""),
]


SIMULATE = [
    ("md", """# A physics check in MuJoCo

Everything in the other notebooks is geometry that cagegrasp computes itself. Here the hand's
URDF goes into MuJoCo, an independent physics engine, with a ball: does the ball stay in the cage
of the rigid parts when gravity and random pulses push it (the caging test), and do the fingers,
closed on it, hold it against gravity in six directions and a shake (the grasp test)? The model
and its contact parameters are described in docs/simulation.md. Lengths in mm, angles in deg."""),
    ("code", """%matplotlib inline
import os, time
import mujoco
from cagegrasp.design.hand import load_design
from cagegrasp.design.planar import equilateral
from cagegrasp.kinematics.exact import exact_grasp_range
from cagegrasp.sim.simulation import bisect_escape, caging_test, grasp_test, simulate
from cagegrasp.sim.simulation2d import escape_threshold, planar_caging_test
from cagegrasp.studies.simulation_output import displacement_figure
from cagegrasp.studies.view import inline, simulation_view
QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids

design = load_design("maeda2012")
exact = exact_grasp_range(design, 0.0, 30.0, tolerance=0.25)
print(f"MuJoCo {mujoco.__version__}; exact rigid range starts at E = {exact.escape:.2f} +- "
      f"{exact.escape_bound:.2f} mm, soft end S = {exact.soft_sup:.2f}, fit end F = {exact.fit:.2f} mm")"""),
    ("md", """## The caging test at the paper's pose, either side of the exact lower end

The ball starts at the point of the axis farthest from the rigid parts; gravity pushes it towards
the tip opening, the side gaps and below, with seeded random pulses, 4 s per direction."""),
    ("code", """for r in (exact.escape - 0.5, exact.escape + 0.5):
    c = caging_test(design, 0.0, 30.0, r)
    print(f"R = {r:.2f} mm: escapes {c.escapes}/{len(c.trials)} {c.escaping}, rest penetration "
          f"{c.rest_penetration:.4f} mm, {c.sim_seconds:.0f} s simulated in {c.wall_seconds:.2f} s")"""),
    ("md", "Bisection finds the simulated lower end of the rigid range (to 0.1 mm):"),
    ("code", """b = bisect_escape(design, 0.0, 30.0, exact.escape - 1.0, exact.escape + 1.0)
print(f"simulated {b.radius:.2f} +- {b.bound:.2f} mm against exact {exact.escape:.2f} +- "
      f"{exact.escape_bound:.2f} mm ({b.tests} caging tests, {b.wall_seconds:.1f} s)")"""),
    ("md", """## Caging and grasping the softball, R = 42.5 mm

The same as `cagegrasp simulate maeda2012 --q1 0 --q2 30 --radius 42.5`. The figure shows the
ball's displacement in each caging direction (it moves to the wall of the cage and stays) and in
each grasp direction (from its rest position between the foam layers)."""),
    ("code", """res = simulate(design, 0.0, 30.0, 42.5, record=True)
g = res.grasp[0]
print(f"caged: {res.caged}, grasp test: {g.status}, contact force at rest {g.rest_force:.0f} N, "
      f"largest displacement {g.max_displacement:.3f} mm, {res.wall_seconds:.1f} s")
displacement_figure(res)"""),
    ("md", """A ball below the soft end `S` is caged but the foam never touches it at rest, the physical
counterpart of the exact check's soft end; one above the fit end `F` stops the fingers short."""),
    ("md", """Where the ball went, in 3-D: a ball 0.5 mm below the exact lower end, each trial's path red
where it escaped and green where it stayed (`simulate --out DIR` writes the same `view.html`)."""),
    ("code", """small = simulate(design, 0.0, 30.0, exact.escape - 0.5, test="cage", record=True)
inline(simulation_view(design, small, "escape_paths.html"))"""),
    ("code", """for r in (exact.soft_sup - 3.0, exact.fit + 2.0):
    print(f"R = {r:.1f} mm: {grasp_test(design, 0.0, 30.0, r).status}")"""),
    ("md", """## The harness on a known answer: Section III's disc robots

Three fixed cylinders and a puck in their plane: it escapes iff `R < d/2 - r_rigid` = 132 mm."""),
    ("code", """robots = equilateral(168.0, 198.0, 600.0)
for r in (escape_threshold(robots) - 0.5, escape_threshold(robots) + 0.5):
    c = planar_caging_test(robots, r)
    print(f"R = {r:.1f} mm: escapes {c.escapes}/{len(c.trials)} {c.escaping}")"""),
]


CODESIGN = [
    ("md", """# Design study: co-designing the hand and one foam for a set of objects

`optimize` takes the hand as given and picks a foam per object range, but the foam is hardware:
the hand gets one foam for every object it handles. `codesign` chooses the finger base radius,
the three link lengths, the link thickness and width and ONE foam, and a pose per object range,
to maximise the worst margin over the ranges; every pose is then certified by the exact check.
Lengths in mm, angles in degrees."""),
    ("code", """%matplotlib inline
import os
from cagegrasp.studies.codesign_output import coverage_figure
from cagegrasp.design.bounds import load_bounds
from cagegrasp.design.hand import load_design
from cagegrasp.optimize.codesign import codesign
from cagegrasp.optimize.optimizer import optimize
from cagegrasp.studies.view import answer_view, inline
QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids

base = load_design("maeda2012")
bounds = load_bounds("../design/codesign-example.toml", base)
print({k: (lo, hi) for k, lo, hi in zip(bounds.to_dict(), bounds.lo, bounds.hi)})"""),
    ("md", """## Three objects: maeda2012 against the co-designed hand

maeda2012 with its nominal foam, each object's pose by `optimize` with that foam fixed, and the
best single foam for maeda2012 (a 2 mm scan; the sufficient condition's margins, not certified),
against `codesign` over the bounds above (certified by the exact check at every pose)."""),
    ("code", """objects = [(36.0, 40.0), (43.0, 47.0), (50.0, 54.0)]

def worst_at(design, foam):
    d = design.replace(foam=foam)
    return min(optimize(d, r_min=lo, r_max=hi, foam=foam, tie_break=False, certify=False).margin
               for lo, hi in objects)

nominal = worst_at(base, base.foam)
best_foam = max(range(0, 41, 10 if QUICK else 2), key=lambda f: worst_at(base, float(f)))
res = codesign(base, bounds, objects=objects, starts=2 if QUICK else 8)
print(f"maeda2012, foam {base.foam:g} mm: worst margin {nominal:.2f} mm")
print(f"maeda2012, best single foam {best_foam} mm: worst margin {worst_at(base, float(best_foam)):.2f} mm")
d = res.design
print(f"co-designed: rho0 {d.finger_base_radius:.1f}, links {[round(x, 1) for x in d.link_lengths]}, "
      f"thickness {d.link_thickness:.1f}, width {d.link_width:.1f}, foam {d.foam:.1f} mm: "
      f"worst margin {res.margin:.2f} mm, certified {res.certified}")
for r in res.ranges:
    print(f"  {r.r_min:g}-{r.r_max:g} mm: q = ({r.q1:.1f}, {r.q2:.1f}) deg, margin {r.margin:.2f} mm "
          f"({r.limiting}), exact grasp range {r.exact['grasp_range']} -> {r.exact['verdict']}")"""),
    ("md", """maeda2012's vertical base links leave a side gap `L_base = sqrt(3) (rho0 - t/2) - w/2` between
the fingers at every pose, so no foam makes the 36-40 mm ball safe (`R_min` must exceed
`L_base / 2 = 38.41` mm); the co-designed hand moves the fingers in and widens the links.
Each pose's exact grasp range (colour) beside its object range (grey), and the finger at each pose:"""),
    ("code", "coverage_figure(res)"),
    ("md", "The co-designed hand at the middle object's pose, with the 43 mm ball's cage pocket:"),
    ("code", """r = res.ranges[1]
inline(answer_view(res.design, r.q1, r.q2, r.r_min, r.r_max, "codesign_view.html"))"""),
    ("md", """## Covering every ball from 35 to 55 mm: the worst margin against the number of poses

`--cover 35 55 --poses P`: P contiguous ranges whose break points are variables too. More poses
split the cover into narrower ranges, each easier to grasp, so the worst margin grows with P."""),
    ("code", """import matplotlib.pyplot as plt

poses, margins = ([1, 2] if QUICK else [1, 2, 3]), []
for P in poses:
    r = codesign(base, bounds, cover=(35.0, 55.0), poses=P, starts=1 if QUICK else 4, exact=False)
    margins.append(r.margin)
    print(f"P = {P}: worst margin {r.margin:.2f} mm, ranges "
          f"{[(round(x.r_min, 1), round(x.r_max, 1)) for x in r.ranges]}")
fig, ax = plt.subplots(figsize=(4.5, 3.2))
ax.plot(poses, margins, "o-")
ax.axhline(0.0, color="k", lw=0.8)
ax.set(xlabel="poses P", ylabel="worst margin (mm)", title="cover [35, 55] mm", xticks=poses)
fig.tight_layout()"""),
    ("md", """The same from the command line, with the output folder (design.toml, result.json, hand.urdf,
hand.srdf with one group state per pose, coverage.png):

    cagegrasp codesign --base maeda2012 --bounds design/codesign-example.toml --cover 35 55 --poses 2 --out out/"""),
]


OBJECTS = [
    ("md", """# Objects of any shape

The conditions are written for a ball. For another shape cagegrasp applies them to the largest
sphere inscribed in the object (the paper's Section V: if the sphere is caged, so is the object;
if the sphere presses into the soft parts, so does the object), with the radius that certainly
fits, `radius - bound`. What the sphere does not cover is the **placement**: the real shape must
clear the rigid parts at the grasp pose and while the fingers close. docs/objects.md has the
argument, the algorithms and their bounds. Lengths in mm, angles in deg."""),
    ("code", """%matplotlib inline
import os
import numpy as np
import matplotlib.pyplot as plt
from cagegrasp.design.hand import load_design
from cagegrasp.design.objects import inscribed_sphere, load_object
from cagegrasp.studies.figures_hand import hand_figure
from cagegrasp.kinematics.placement import Placement, search_placement
from cagegrasp.optimize import optimize

QUICK = os.environ.get("CAGEGRASP_QUICK") == "1"  # the test suite's quick run: smaller grids
design = load_design("maeda2012")
specs = ["box:100,90,88", "cylinder:42,80", "capsule:41,40", "ellipsoid:60,45,44", "mug", "dumbbell"]
objects = [load_object(s) for s in specs]
spheres = [inscribed_sphere(o) for o in objects]
for o, ins in zip(objects, spheres):
    b = ins.best
    others = ", ".join(f"{x.radius:.2f}" for x in ins.others) or "-"
    print(f"{o.name:20s} r_in {b.radius:7.3f} +- {b.bound:.3f} mm  ({ins.method}); other maxima: {others}")"""),
    ("md", "Each object with its inscribed sphere (the dumbbell has two, one in each ball):"),
    ("code", """fig = plt.figure(figsize=(12, 7))
u, v = np.mgrid[0:2 * np.pi:24j, 0:np.pi:12j]
for k, (o, ins) in enumerate(zip(objects, spheres)):
    ax = fig.add_subplot(2, 3, k + 1, projection="3d")
    m = o.trimesh()
    vx, tri = np.array(m.vertices), np.array(m.faces)
    ax.plot_trisurf(vx[:, 0], vx[:, 1], vx[:, 2], triangles=tri, color="0.8", alpha=0.25,
                    linewidth=0)
    for s in ins.spheres[:2]:
        c, r = np.array(s.center), s.radius
        ax.plot_wireframe(c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
                          c[2] + r * np.cos(v), color="tab:red", linewidth=0.4)
    ax.set_title(o.name, fontsize=9)
    ax.set_box_aspect(np.array(m.extents, dtype=float))
    ax.set_axis_off()
fig.tight_layout()"""),
    ("md", """Placements at the pose `q1 = 0, q2 = 35` deg: the sphere's conditions are the same for all
(each uses its own radius); the real shapes differ. The box's sphere is caged, but its edges hit a
link at every orientation searched:"""),
    ("code", """placements = {}
for o, ins in zip(objects, spheres):
    pl = search_placement(design, o, ins, 0.0, 35.0)
    placements[o.name] = pl
    if isinstance(pl, Placement):
        print(f"{o.name:20s} clearance {pl.clearance:6.3f} mm, nearest: {pl.nearest}")
    else:
        print(f"{o.name:20s} no placement: {pl.limiting}")"""),
    ("md", "The mug in the hand at its placement (`T_hand_object`, mm):"),
    ("code", """pl = placements["mug"]
fig = hand_figure(design, 0.0, 35.0, radius=pl.sphere.certain)   # with the inscribed sphere
ax = fig.axes[0]
m = objects[4].trimesh()
pts = np.array(m.vertices) @ pl.T_hand_object[:3, :3].T + pl.T_hand_object[:3, 3]
ax.plot_trisurf(pts[:, 0], pts[:, 1], pts[:, 2], triangles=np.array(m.faces), color="tab:orange",
                alpha=0.5, linewidth=0)
print(np.round(pl.T_object_palm, 3))
fig"""),
    ("md", """The optimised poses, one object at a time (without the exact check here, for speed; the command
line certifies by default). When the sphere's optimum has no placement, the best grid pose with one
is returned (status `placement`):"""),
    ("code", """for spec in ["can", "mug", "dumbbell"]:
    r = optimize(design, object=spec, certify=False)
    print(f"{spec:9s} q1 {r.q1:7.3f}, q2 {r.q2:7.3f} deg, foam {r.foam:6.3f} mm, sphere margin "
          f"{r.result.margin:6.3f} mm, {r.status}, feasible {r.feasible}")"""),
    ("md", """**How conservative is the sphere?** The physics check with the real shapes (`simulate
--object`) answers it by measurement. Each object is scaled about its frame's origin; at each scale
the sphere's verdict (the conditions for its certain inscribed radius at `q1 = 0, q2 = 35` deg) is
set against MuJoCo with the real shape at its placement: the caging test (pushes along the tip
opening and the side gaps, joints welded, frictionless) and the grasp test (the fingers close from
the open pose around the object, which is then held and shaken in six directions). Where the
search finds no placement nothing is simulated. (The quick run of the test suite takes two objects
and two scales.) The sphere's claim is both at once, caged by the rigid parts and grasped by the
soft ones, so MuJoCo's counterpart is "caged and grasped"; a shape the foam holds under 1 g while a
3 g push takes it out of the rigid cage is grasped but not caged."""),
    ("code", """from cagegrasp.sim.simulation_objects import sphere_against_mujoco
scales = (0.9, 1.0) if QUICK else (0.8, 0.9, 1.0, 1.1)
rows = sphere_against_mujoco(design, ["cylinder:42,80", "mug"] if QUICK else specs, scales)
print(f"{'object':20s} {'scale':>5s} {'r used':>7s}  sphere  placement  caged  grasp test")
for v in rows:
    pl = "none" if v.clearance is None else f"{v.clearance:5.2f} mm"
    print(f"{v.name:20s} {v.scale:5.2f} {v.radius:7.2f}  {str(v.sphere_holds):6s}  {pl:9s}  "
          f"{'-' if v.caged is None else str(v.caged):5s}  {v.grasp or '-'}")
sim = [v for v in rows if v.held is not None]
safe = [v for v in sim if v.sphere_holds]
conservative = [v for v in sim if not v.sphere_holds and v.held]
print(f"\\nsimulated: {len(sim)} of {len(rows)} (unplaced: {len(rows) - len(sim)}); the sphere "
      f"holds in {len(safe)}, of which {sum(v.held for v in safe)} caged and grasped in MuJoCo; "
      f"the sphere fails but MuJoCo cages and grasps (conservative): {len(conservative)}; "
      f"grasped by the foam but not caged by the rigid parts: "
      f"{sum(v.grasp == 'grasped' and not v.caged for v in sim)}")"""),
]


def source_hash(cells) -> str:
    """The SHA-256 of a notebook's cells (kinds and sources, in order)."""
    return hashlib.sha256(json.dumps([[k, src] for k, src in cells]).encode("utf-8")).hexdigest()


def build(cells) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.metadata["cagegrasp"] = {"source_sha256": source_hash(cells),
                                "generator": "notebooks/make_notebooks.py"}
    make = {"md": nbformat.v4.new_markdown_cell, "code": nbformat.v4.new_code_cell}
    nb.cells = [make[kind](src) for kind, src in cells]
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"c{i:02d}"
    return nb


NOTEBOOKS = {"01_reproducing_the_paper.ipynb": PAPER, "02_design_study.ipynb": STUDY,
             "03_grasp_pose_selection.ipynb": SELECT, "04_exact_against_sufficient.ipynb": EXACT,
             "05_physics_check.ipynb": SIMULATE, "06_codesign.ipynb": CODESIGN,
             "07_objects.ipynb": OBJECTS}


def kernel_spec(base: Path) -> str:
    """A ``python3`` kernelspec of this interpreter in ``base``, put first on JUPYTER_PATH."""
    spec = base / "kernels" / "python3"
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "cagegrasp kernel", "language": "python"}))
    os.environ["JUPYTER_PATH"] = str(base)
    os.environ.setdefault("MPLBACKEND", "Agg")
    return "python3"


def execute(nb: nbformat.NotebookNode, kernel: str, timeout: int = 1800) -> nbformat.NotebookNode:
    """Run ``nb`` in this folder (in place); raises on the first failing cell."""
    from nbclient import NotebookClient

    NotebookClient(nb, timeout=timeout, kernel_name=kernel,
                   resources={"metadata": {"path": str(HERE)}}).execute()
    return nb


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--execute", action="store_true",
                    help="run every notebook in full and store its outputs (make notebooks)")
    ap.add_argument("names", nargs="*", help="only these notebooks (default: all)")
    args = ap.parse_args(argv)
    names = args.names or list(NOTEBOOKS)
    with tempfile.TemporaryDirectory() as tmp:
        kernel = kernel_spec(Path(tmp)) if args.execute else None
        for name in names:
            nb = build(NOTEBOOKS[name])
            if args.execute:
                os.environ.pop("CAGEGRASP_QUICK", None)
                print(f"executing {name}", flush=True)
                execute(nb, kernel)
            nbformat.write(nb, HERE / name)


if __name__ == "__main__":
    main()
