"""The simulation harness checked on a problem with a known answer: Section III in MuJoCo.

Three disc robots (rigid radius ``r_rigid``, centres at the triangle of
:class:`~cagegrasp.design.planar.DiscSystem`) and a disc object of radius ``R``
that moves in their plane (:func:`cagegrasp.sim.mjcf.build_discs`). The object can
pass between robots ``i`` and ``j`` iff ``2 R < d_ij - 2 r_rigid``, so it
escapes iff ``R < max_ij d_ij / 2 - r_rigid`` (conditions (16)-(17) of the
paper for the rigid parts). :func:`planar_caging_test` runs the same pushes as
the hand's caging test (:func:`cagegrasp.sim.simulation.caging_test`): gravity in
the plane towards each gap (the outward normal of each side of the triangle),
towards each robot, then seeded random directions, with the seeded random
pulses, from the point of the triangle farthest from the robots (a scan with
MuJoCo's distance).
"""

from __future__ import annotations

import math
import time

import numpy as np

from cagegrasp.design.planar import DiscSystem
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.sim.mjcf import build_discs, import_mujoco
from cagegrasp.sim.simulation import CAGE_SECONDS, CageTest, check_seed, check_trials, contact_depth, pushes

PLANAR_SPEED = 200.0  #: terminal speed of the puck under 1 g (mm/s): it crosses the cage in ~2 s
START_GRID = 41  #: points per side of the start scan over the triangle's bounding box


def escape_threshold(system: DiscSystem) -> float:
    """``max_ij d_ij / 2 - r_rigid`` (mm): below it the object passes the widest gap."""
    return max(system.distances) / 2.0 - system.r_rigid


def planar_directions(centres: np.ndarray, n: int, rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
    """Outward normals of the three sides (the gaps), the robots' directions, then random."""
    out = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        mid = 0.5 * (centres[i] + centres[j])
        out.append((f"gap {i + 1}-{j + 1}", mid / np.linalg.norm(mid)))
    for i, c in enumerate(centres):
        out.append((f"robot {i + 1}", c / np.linalg.norm(c)))
    while len(out) < n:
        a = rng.uniform(0.0, 2.0 * math.pi)
        out.append((f"random {len(out) - 5}", np.array([math.cos(a), math.sin(a)])))
    return [(label, np.array([v[0], v[1], 0.0])) for label, v in out[:n]]


def planar_caging_test(system: DiscSystem, radius: float, *, trials: int = 8, seed: int = 0,
                       seconds: float = CAGE_SECONDS) -> CageTest:
    """The caging test of a disc of ``radius`` (mm) among the robots of ``system``."""
    mujoco = import_mujoco()
    trials, seed = check_trials(trials), check_seed(seed)
    if not isinstance(system, DiscSystem):
        raise InvalidParameterError("system", system, "must be a DiscSystem")
    wall0 = time.perf_counter()
    centres = system.centres()
    dm = build_discs(centres, system.r_rigid, radius)
    data = mujoco.MjData(dm.model)
    lo, hi = centres.min(axis=0), centres.max(axis=0)
    inv = np.linalg.inv(np.stack([centres[1] - centres[0], centres[2] - centres[0]], axis=1))
    best, start = -math.inf, None
    for x in np.linspace(lo[0], hi[0], START_GRID):
        for y in np.linspace(lo[1], hi[1], START_GRID):
            u = inv @ (np.array([x, y]) - centres[0])
            if u.min() < 0 or u.sum() > 1:
                continue
            dm.set_ball(data, (x, y, 0.0))
            c = dm.clearance(data, dm.rigid)
            if c > best:
                best, start = c, np.array([x, y, 0.0])
    if best <= 0.0:
        return CageTest(dm.radius, False, None, best, (), None, None, None, 0.0,
                        time.perf_counter() - wall0)
    dm.set_ball_damping(PLANAR_SPEED)
    rng = np.random.default_rng(seed)
    out, sim, pen = pushes(mujoco, dm, data, start, planar_directions(centres, trials, rng),
                           seconds, rng, in_plane=True)
    escapes = sum(t.escaped for t in out)
    rest = contact_depth(dm, data) if escapes < len(out) else None
    return CageTest(dm.radius, True, tuple(start), best, tuple(out), escapes, rest, pen, sim,
                    time.perf_counter() - wall0)
