"""What ``simulate --out DIR`` writes: the MJCF simulated, the ball's trajectory, a figure.

* ``model.xml``: the MJCF of the grasp test's model (or of the caging test's
  when only that ran), loadable in MuJoCo's viewer (``python -m mujoco.viewer
  --mjcf model.xml``) and with ``mujoco.MjModel.from_xml_path``; the grasp
  model has the keyframes ``open`` and ``grasp`` (the finger poses, and the
  actuator targets). With both tests, ``model_cage.xml`` is the caging model.
  The ball stands at its start, for the first radius.
* ``trajectory.csv``: ``test, radius_mm, trial, t_s, x_mm, y_mm, z_mm,
  displacement_mm`` every 10 ms (``trial`` is the direction's label) (displacement from the start, caging; from the
  rest position, grasp; the grasp's closing phase is the trial ``close``).
* ``displacement.png``: the ball's displacement against time, one line per
  direction, one panel per test and radius (matplotlib, Agg: no display, no OpenGL).
* ``view.html``: the hand in 3-D with each trial's ball path, red where the ball
  escaped, green where it stayed (:func:`cagegrasp.studies.view.simulation_view`).
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.sim.mjcf import DEG, build_hand
from cagegrasp.sim.simulation import HOLD_TOLERANCE, SimulationResult, open_pose

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Every file ``write_outputs`` may write: those a run does not write are removed, so
#: that no file of an earlier run (``model_cage.xml`` of a ``--test both`` run) sits
#: beside the new ones.
OUTPUT_FILES = ("model.xml", "model_cage.xml", "trajectory.csv", "displacement.png", "view.html")


def check_output_folder(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as a folder to write to later (not created yet), else an error naming ``flag``."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(flag, str(path), "is a file, not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise InvalidParameterError(flag, str(path), f"folder {out.parent} does not exist")
    return out


def output_folder(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as a folder to write to: created if its parent exists, else an error naming ``flag``."""
    out = check_output_folder(path, flag)
    if not out.exists():
        out.mkdir()
    return out


def model_xml(design: HandDesign, result: SimulationResult, test: str) -> str:
    """The MJCF of ``test`` ("cage" or "grasp") for the first radius of ``result``."""
    if test == "cage":
        c = result.cage[0]
        hm = build_hand(design, result.q1, result.q2, c.radius, foam=result.foam,
                        max_strain=result.max_strain, start=c.start or (0.0, 0.0, 0.0))
        return hm.to_xml()
    g = result.grasp[0]
    hm = build_hand(design, result.q1, result.q2, g.radius, foam=result.foam,
                    max_strain=result.max_strain, foam_stiffness=result.foam_stiffness,
                    welded=False, soft=True, start=g.start)
    spec, model = hm.spec, hm.model
    for name, (a, b) in (("open", open_pose(design)), ("grasp", (result.q1, result.q2))):
        qpos = np.array(model.qpos0)
        for adr in hm.joints_qpos:
            qpos[adr] = 0.0
        for k, adr in enumerate(hm.joints_qpos):
            qpos[adr] = (a if k % 2 == 0 else b) * DEG
        ctrl = [(a if k % 2 == 0 else b) * DEG for k in range(len(hm.actuators))]
        spec.add_key(name=name, qpos=list(qpos), ctrl=ctrl)
    spec.compile()
    return spec.to_xml()


def trajectory_rows(result: SimulationResult) -> Iterator[list[str]]:
    """The rows of ``trajectory.csv`` (see the module docstring)."""
    for c in result.cage:
        for t in c.trials:
            if t.samples is not None:
                yield from _rows("cage", c.radius, t.label, t.samples, np.asarray(c.start))
    for g in result.grasp:
        if g.samples is not None:
            yield from _rows("grasp", g.radius, "close", g.samples, np.asarray(g.rest))
        for t in g.trials:
            if t.samples is not None:
                yield from _rows("grasp", g.radius, t.label, t.samples, np.asarray(g.rest))


def _rows(test, radius, label, samples, origin):
    disp = np.linalg.norm(samples[:, 1:4] - origin, axis=1)
    for (t, x, y, z), d in zip(samples, disp):
        yield [test, f"{radius:g}", label, f"{t:.3f}", f"{x:.4f}", f"{y:.4f}", f"{z:.4f}", f"{d:.4f}"]


def displacement_figure(result: SimulationResult) -> Figure:
    """The ball's displacement against time per direction (one panel per test and radius)."""
    from cagegrasp.studies.figures import new_figure

    panels = [("cage", c.radius, c.trials) for c in result.cage] + \
             [("grasp", g.radius, g.trials) for g in result.grasp]
    fig = new_figure(7.0, 2.6 * max(1, len(panels)))
    for k, (test, radius, trials) in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, k + 1)
        for t in trials:
            if t.samples is None:
                continue
            s = t.samples
            origin = s[0, 1:4]
            ax.plot(s[:, 0], np.linalg.norm(s[:, 1:4] - origin, axis=1), lw=1.0,
                    label=t.label + (" (escaped)" if t.escaped else ""))
        if test == "grasp":  # the tolerance the grasp test holds against, on a log scale to show both
            ax.axhline(HOLD_TOLERANCE, color="k", ls="--", lw=0.8,
                       label=f"hold tolerance {HOLD_TOLERANCE:g} mm")
            small = min((t.max_displacement for t in trials if t.max_displacement > 0), default=1.0)
            ax.set_yscale("symlog", linthresh=max(1e-6, min(1.0, small / 10)))  # tol-ok: axis scale
        elif max((t.max_displacement for t in trials), default=0.0) > 20.0:
            ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel("time (s)", fontsize=8)
        ax.set_ylabel("displacement (mm)", fontsize=8)
        ax.set_title(f"{result.design} q1 {result.q1:g} q2 {result.q2:g} deg: {test} test, "
                     f"R = {radius:g} mm", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, ncol=3)
    return fig


def write_outputs(design: HandDesign, result: SimulationResult, out: str | Path) -> dict:
    """Write ``model.xml`` (and ``model_cage.xml``), ``trajectory.csv``, ``displacement.png``.

    ``result`` must come from :func:`cagegrasp.sim.simulation.simulate` with ``record=True``.
    Returns the paths written, by name.
    """
    folder = output_folder(out)
    paths = {}
    main = "grasp" if result.grasp else "cage"
    paths["model"] = folder / "model.xml"
    paths["model"].write_text(model_xml(design, result, main))
    if result.grasp and result.cage and result.cage[0].fits:
        paths["model_cage"] = folder / "model_cage.xml"
        paths["model_cage"].write_text(model_xml(design, result, "cage"))
    paths["trajectory"] = folder / "trajectory.csv"
    with open(paths["trajectory"], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["test", "radius_mm", "trial", "t_s", "x_mm", "y_mm", "z_mm", "displacement_mm"])
        w.writerows(trajectory_rows(result))
    paths["figure"] = folder / "displacement.png"
    displacement_figure(result).savefig(paths["figure"], dpi=120)
    from cagegrasp.studies.view import simulation_view

    paths["view"] = Path(simulation_view(design, result, folder / "view.html").path)
    written = {p.name for p in paths.values()}
    for name in OUTPUT_FILES:  # a file of an earlier run that this one did not write
        if name not in written and (folder / name).is_file():
            (folder / name).unlink()
    return {k: str(v) for k, v in paths.items()}


def summary_lines(result: SimulationResult) -> list[str]:
    """The readable report of :func:`cagegrasp.sim.simulation.simulate` (mm, N, s)."""
    lines = [f"cagegrasp simulate: {result.design} at q1 = {result.q1:g} deg, q2 = {result.q2:g} deg, "
             f"foam {result.foam:g} mm (max_strain {result.max_strain:g}, foam_stiffness "
             f"{result.foam_stiffness:g} N/mm); MuJoCo {result.mujoco}"]
    for c in result.cage:
        if not c.fits:
            lines.append(f"  R = {c.radius:g} mm caging test: the ball does not fit (clearance "
                         f"{c.clearance:.2f} mm at the best axis point)")
            continue
        esc = ", ".join(c.escaping) or "none"
        lines.append(f"  R = {c.radius:g} mm caging test: escapes {c.escapes}/{len(c.trials)} "
                     f"({esc}); {'caged' if c.caged else 'NOT caged'}; rest penetration "
                     f"{c.rest_penetration:.4f} mm; {c.sim_seconds:.0f} s simulated in "
                     f"{c.wall_seconds:.2f} s")
    for g in result.grasp:
        lines.append(f"  R = {g.radius:g} mm grasp test: {g.status}; contact force at rest "
                     f"{g.rest_force:.2f} N; largest displacement {g.max_displacement:.2f} mm; "
                     f"pose error {g.pose_error:.2f} deg; {g.sim_seconds:.0f} s simulated in "
                     f"{g.wall_seconds:.2f} s")
    verdict = {True: "holds", False: "does not hold"}[result.holds]
    if result.grasped and result.caged is False:
        verdict += " (the foam holds the ball by friction, but the rigid parts do not cage it)"
    lines.append(f"  verdict: {verdict} (wall {result.wall_seconds:.2f} s)")
    return lines
