"""The physics check: caging and grasping of a ball simulated in MuJoCo (mm, deg, s, N).

An independent check of the geometry the project computes: the hand's URDF in
MuJoCo (:mod:`cagegrasp.sim.mjcf`), a ball, and two tests (docs/simulation.md).

**Caging test** (:func:`caging_test`, rigid parts only, fingers welded at the
pose, frictionless contacts). The ball starts at the point of the hand axis
``0 <= z <= h_open`` farthest from the rigid parts (MuJoCo's own distance), the
place of the object in the cage; a ball that touches a rigid part there has no
start and is reported as not fitting. It is then pushed by gravity (1 g) in
``trials`` directions for ``seconds`` each: the tip opening (+z), the three side
gaps (between adjacent fingers, at azimuths 60, 180 and 300 deg) horizontally
and 45 deg upwards, one gap 30 deg downwards, then seeded random directions of
the upper half space; on top of gravity, seeded random pulses (a Poisson
process of :data:`PULSE_RATE` per second, each a force of :data:`PULSE_G` times
the ball's weight in a random direction for :data:`PULSE_SECONDS`). A viscous
drag gives the ball a terminal speed of :data:`CAGE_SPEED` under 1 g: the push
is quasi-static, so the ball cannot squeeze through a gap by an impact (the
stiff contacts' impact penetration is about ``v timeconst / e``, 0.04 mm at
twice the terminal speed). The ball escapes when its centre leaves the hand's
bounding cylinder. ``escapes: k/N``; caged iff ``k = 0``.

**Grasp test** (:func:`grasp_test`, rigid and soft parts, position-controlled
fingers). The ball floats (no gravity) at the axis point farthest from the
rigid parts and cores of the target pose; the fingers start at the open pose
(the design's lower joint limits) and close to the target in
:data:`CLOSE_SECONDS`, then hold it for :data:`SETTLE_SECONDS`: the ball's
rest position, the normal contact force on it at rest (N) and whether a soft
part touches it. Then, from that rest state, gravity (1 g) along each of
``+-x, +-y, +-z`` for :data:`HOLD_SECONDS`, followed by a shake of the palm
along the same axis, ``x_p(t) = A sin(2 pi f t)`` with ``A`` =
:data:`SHAKE_AMPLITUDE` mm and ``f`` = :data:`SHAKE_HZ` (peak 0.5 g), for
:data:`SHAKE_SECONDS` (in the palm's frame the shake is the extra acceleration
``A (2 pi f)^2 sin(2 pi f t)``). Held in a direction: the ball's displacement
from its rest position stays within :data:`HOLD_TOLERANCE` mm. Grasped: the
fingers reach the pose (within :data:`POSE_TOLERANCE` deg), a soft part
touches the ball at rest, and it is held in every direction; a ball the soft
parts do not touch at rest is "caged, not grasped" (the physical counterpart
of the exact check's soft end ``S``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.design.validate import as_design, boolean, bounded, choice, integer, object_radius, real
from cagegrasp.exceptions import InvalidParameterError, SolverError
from cagegrasp.kinematics.quantities import pose_quantities
from cagegrasp.sim.mjcf import DEG, MM, G, MjHand, build_hand, import_mujoco
from cagegrasp.sim.simulation_settings import CAGE_SECONDS, MAX_TRIALS, MIN_TRIALS, TESTS  # noqa: F401
from cagegrasp.tolerances import (
    BISECT_FLOOR,
    BISECT_TOLERANCE_MM,
    GRID_END_EPS,
    HOLD_TOLERANCE_MM,
    POSE_TOLERANCE_DEG,
)

if TYPE_CHECKING:
    import mujoco


CAGE_SPEED = 50.0  #: terminal speed of the ball under 1 g in the caging test (mm/s)
PULSE_RATE = 2.0  #: random pulses per second
PULSE_SECONDS = 0.02  #: duration of a pulse (s)
PULSE_G = 1.0  #: a pulse's force in units of the ball's weight
CLOSE_SECONDS, SETTLE_SECONDS = 1.0, 0.5  #: closing the fingers, then holding (s)
RELAX_SECONDS = 0.5  #: then holding with the light drag of the trials, to the rest state (s)
SETTLE_SPEED = 50.0  #: terminal speed (mm/s, the drag while closing: the ball comes to rest)
HOLD_SPEED = 2000.0  #: terminal speed (mm/s) in the gravity and shake phases: air-like drag
HOLD_SECONDS = 2.0  #: gravity per grasp direction (s)
SHAKE_SECONDS, SHAKE_AMPLITUDE, SHAKE_HZ = 1.0, 5.0, 5.0  #: s, mm, Hz
HOLD_TOLERANCE = HOLD_TOLERANCE_MM  #: largest displacement from rest that counts as held (mm)
POSE_TOLERANCE = POSE_TOLERANCE_DEG  #: largest joint error at rest: the pose reached (deg)
CHUNK = 10  #: steps between records (10 ms at the 1 ms step)
AXIS_STEP = 1.0  #: mm, the axis scan of the start (refined to 1/20 of its step)
AXIS_SAMPLES = 200  #: at most this many scan points: the step grows with the hand (size-free)
SIM_MIN_RADIUS = 0.01  #: mm: the smallest ball simulated (rest penetration 0.0004 mm is 4 %)
#: The foam stiffnesses the grasp test takes (N/mm): soft urethane to stiff rubber; above,
#: the direct soft contact at the 1 ms step is no longer stable (the ball is thrown out).
FOAM_STIFFNESS_RANGE = (1e-3, 1e2)  # tol-ok: the accepted range of an input, not a tolerance
GRASP_DIRECTIONS = (("+x", (1, 0, 0)), ("-x", (-1, 0, 0)), ("+y", (0, 1, 0)),
                    ("-y", (0, -1, 0)), ("+z", (0, 0, 1)), ("-z", (0, 0, -1)))


@dataclass(frozen=True)
class Trial:
    """One push of the ball (mm, s).

    Attributes:
        label: the direction's name; direction: the unit gravity direction.
        escaped: the ball left the hand; escape_time: when (s), else None.
        max_displacement: largest distance from the start (caging) or the rest
            position (grasp) (mm); final: the last centre (mm).
        pulses: how many random pulses were applied.
        samples: ``(t, x, y, z)`` rows every 10 ms (s, mm), or None.
    """

    label: str
    direction: tuple
    escaped: bool
    escape_time: float | None
    max_displacement: float
    final: tuple
    pulses: int = 0
    samples: np.ndarray | None = field(default=None, compare=False, repr=False)

    def to_json(self) -> dict:
        return {"label": self.label, "direction": [round(float(v), 6) for v in self.direction],
                "escaped": self.escaped, "escape_time": self.escape_time,
                "max_displacement": self.max_displacement, "final": list(self.final),
                "pulses": self.pulses}


@dataclass(frozen=True)
class CageTest:
    """The caging test at one radius (mm, s).

    Attributes:
        radius: the ball (mm); fits: a start that touches no rigid part exists;
        start: the start (mm) and clearance: its distance to the rigid parts (mm).
        trials: the pushes; escapes: how many escaped (None if it does not fit).
        rest_penetration: the largest penetration at rest under 1 g (the ball
            dropped on the palm from the start), mm; max_penetration: the
            largest over every trial (mm).
        sim_seconds, wall_seconds: simulated and wall time.
    """

    radius: float
    fits: bool
    start: tuple | None
    clearance: float
    trials: tuple
    escapes: int | None
    rest_penetration: float | None
    max_penetration: float | None
    sim_seconds: float
    wall_seconds: float

    @property
    def caged(self) -> bool:
        """No push got the ball out (and it fits in the cage)."""
        return self.fits and self.escapes == 0

    @property
    def escaping(self) -> list[str]:
        return [t.label for t in self.trials if t.escaped]

    def to_json(self) -> dict:
        return {"radius": self.radius, "fits": self.fits, "caged": self.caged,
                "start": None if self.start is None else list(self.start),
                "clearance": self.clearance,
                "escapes": None if self.escapes is None else f"{self.escapes}/{len(self.trials)}",
                "escape_count": self.escapes, "n": len(self.trials),
                "escaping_directions": self.escaping,
                "rest_penetration": self.rest_penetration, "max_penetration": self.max_penetration,
                "trials": [t.to_json() for t in self.trials],
                "sim_seconds": self.sim_seconds, "wall_seconds": self.wall_seconds}


@dataclass(frozen=True)
class GraspTest:
    """The grasp test at one radius (mm, deg, N, s).

    Attributes:
        radius: the ball (mm); start: where it floated before closing (mm).
        pose_error: largest joint error at rest (deg); rest: the rest centre (mm).
        rest_force: the sum of the normal contact forces on the ball at rest (N).
        touching: a soft part touches the ball at rest.
        stiff_force: the part of ``rest_force`` on the rigid parts and the
            incompressible cores (N): positive when the ball is squeezed
            against the effective rigid bodies (it does not fit at the pose).
        trials: the six gravity directions (each followed by the shake).
        sim_seconds, wall_seconds: simulated and wall time.
    """

    radius: float
    start: tuple
    pose_error: float
    rest: tuple
    rest_force: float
    touching: bool
    stiff_force: float
    trials: tuple
    sim_seconds: float
    wall_seconds: float
    samples: np.ndarray | None = field(default=None, compare=False, repr=False)
    fits: bool = True

    @property
    def pose_reached(self) -> bool:
        return self.pose_error <= POSE_TOLERANCE

    @property
    def held(self) -> bool:
        """Held in every direction: never escaped, displacement within HOLD_TOLERANCE."""
        return self.fits and all(not t.escaped and t.max_displacement <= HOLD_TOLERANCE
                                 for t in self.trials)

    @property
    def max_displacement(self) -> float:
        return max((t.max_displacement for t in self.trials), default=0.0)

    @property
    def status(self) -> str:
        """``grasped``, ``caged, not grasped``, ``not held``, ``escaped``, ``pose not reached``
        or ``does not fit`` (no start clear of the rigid parts and cores at the open pose)."""
        if not self.fits:
            return "does not fit"
        if not self.pose_reached:
            return "pose not reached"
        if any(t.escaped for t in self.trials):
            return "escaped"
        if not self.touching:
            return "caged, not grasped"
        return "grasped" if self.held else "not held"

    @property
    def grasped(self) -> bool:
        return self.status == "grasped"

    def to_json(self) -> dict:
        return {"radius": self.radius, "status": self.status, "grasped": self.grasped,
                "held": self.held, "touching_at_rest": self.touching,
                "fits": self.fits, "rest_force": self.rest_force, "stiff_force": self.stiff_force,
                "max_displacement": self.max_displacement,
                "pose_error": self.pose_error, "pose_reached": self.pose_reached,
                "start": list(self.start), "rest": list(self.rest),
                "trials": [t.to_json() for t in self.trials],
                "sim_seconds": self.sim_seconds, "wall_seconds": self.wall_seconds}


# ----------------------------------------------------------------- the runner
def _escaped(hm, p) -> bool:
    r_ext, z_top = hm.extent
    return math.hypot(p[0], p[1]) > r_ext + hm.radius or p[2] > z_top + hm.radius


def contact_depth(hm: MjHand, data: mujoco.MjData) -> float:
    """The largest penetration (mm) of a contact of the ball with a stiff geom (rigid or core)."""
    stiff = set(hm.rigid) | set(hm.core)
    worst = 0.0
    for i in range(data.ncon):
        c = data.contact[i]
        if (c.geom1 in stiff or c.geom2 in stiff) and -c.dist > worst:
            worst = -c.dist
    return worst / MM


def _phase(mujoco, hm, data, seconds, origin, *, gravity=None, pulses=(), record=None,
           t0=0.0, ctrl=None, check_escape=True):
    """Step ``seconds``; ``gravity(t)`` (m/s^2 vector) and ``ctrl(t)`` per chunk.

    Returns ``(escape_time or None, max displacement from origin (mm), max stiff penetration (mm))``.
    """
    m = hm.model
    dt = m.opt.timestep
    n_chunks = int(round(seconds / (dt * CHUNK)))
    worst, pen = 0.0, 0.0
    for k in range(n_chunks):
        t = k * CHUNK * dt
        if gravity is not None:
            m.opt.gravity[:] = gravity(t)
        if ctrl is not None:
            ctrl(t)
        data.xfrc_applied[hm.ball_body, :3] = 0.0
        for (tp, force) in pulses:
            if tp <= t < tp + PULSE_SECONDS:
                data.xfrc_applied[hm.ball_body, :3] = force
        mujoco.mj_step(m, data, nstep=CHUNK)
        p = hm.ball_position(data)
        if not np.all(np.isfinite(p)) or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            raise SolverError(f"MuJoCo's simulation diverged at t = {t0 + t:.2f} s (ball of "
                              f"{hm.radius:g} mm)")
        worst = max(worst, float(np.linalg.norm(p - origin)))
        pen = max(pen, contact_depth(hm, data))
        if record is not None:
            record.append((t0 + t + CHUNK * dt, *p))
        if check_escape and _escaped(hm, p):
            return t + CHUNK * dt, worst, pen
    data.xfrc_applied[hm.ball_body, :3] = 0.0
    return None, worst, pen


def cage_directions(n: int, rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
    """The first 8 biased directions (module docstring), then seeded random ones with z >= 0."""
    out = [("tip +z", np.array([0.0, 0.0, 1.0]))]
    gaps = (60.0, 180.0, 300.0)
    for elev, tag in ((0.0, ""), (45.0, " up45")):
        for a in gaps:
            e, az = elev * DEG, a * DEG
            out.append((f"gap {a:g}{tag}", np.array([math.cos(e) * math.cos(az),
                                                        math.cos(e) * math.sin(az), math.sin(e)])))
    e, az = -30.0 * DEG, 60.0 * DEG
    out.append(("gap 60 down30", np.array([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az),
                                            math.sin(e)])))
    while len(out) < n:
        v = rng.normal(size=3)
        v[2] = abs(v[2])
        out.append((f"random {len(out) - 7}", v / np.linalg.norm(v)))
    return out[:n]


def _pulses(rng: np.random.Generator, seconds: float, weight: float) -> list:
    out, t = [], 0.25
    while True:
        t += rng.exponential(1.0 / PULSE_RATE)
        if t > seconds - 0.25:
            return out
        v = rng.normal(size=3)
        out.append((t, PULSE_G * weight * v / np.linalg.norm(v)))


def check_trials(trials: int) -> int:
    """From :data:`MIN_TRIALS` (the biased directions) to :data:`MAX_TRIALS`."""
    return integer("trials", trials, MIN_TRIALS, MAX_TRIALS)


def check_seed(seed: int) -> int:
    return integer("seed", seed, 0, 2 ** 63 - 1)


def _check_seconds(seconds) -> float:
    return bounded("seconds", seconds, 0.05, 60.0, "s")


def sim_radius(field: str, value: float, design: HandDesign) -> float:
    """A ball radius the simulation takes (mm): the bound every command applies
    (:func:`cagegrasp.design.validate.object_radius`) and at least :data:`SIM_MIN_RADIUS`."""
    r = object_radius(field, value, design)
    if r < SIM_MIN_RADIUS:
        raise InvalidParameterError(field, value, f"must be at least {SIM_MIN_RADIUS:g} mm, the "
                                    "smallest ball the simulation takes (the contacts' rest "
                                    "penetration of 0.0004 mm must stay small beside it)")
    return r


def sim_foam_stiffness(value: float) -> float:
    """A foam stiffness (N/mm) within :data:`FOAM_STIFFNESS_RANGE`."""
    return bounded("foam_stiffness", value, *FOAM_STIFFNESS_RANGE, "N/mm")


def _inputs(design, q1, q2, radius, foam, max_strain, record):
    """The common validation of :func:`caging_test` and :func:`grasp_test`."""
    design = as_design(design)
    q1, q2 = real("q1", q1), real("q2", q2)
    radius = sim_radius("radius", radius, design)
    foam = None if foam is None else real("foam", foam)
    max_strain = None if max_strain is None else real("max_strain", max_strain)
    return design, q1, q2, radius, foam, max_strain, boolean("record", record)


def find_start(hm: MjHand, data: mujoco.MjData, h_open: float,
               geoms: Sequence[int] | None = None) -> tuple[np.ndarray, float]:
    """The point of the axis ``0 <= z <= h_open`` (mm) farthest from ``geoms`` (default rigid + cores).

    A scan at :data:`AXIS_STEP` (or ``h_open / AXIS_SAMPLES`` for a large hand: the
    number of distance queries does not grow with the hand's size) refined to
    1/20 of the step; returns ``(centre, clearance)`` (mm),
    the clearance being the ball's surface distance (negative: overlap).
    """
    def clear(z):
        hm.set_ball(data, (0.0, 0.0, z))
        return hm.clearance(data, geoms)

    step = max(AXIS_STEP, h_open / AXIS_SAMPLES)  # at most AXIS_SAMPLES + 1 points, any size
    zs = np.arange(0.0, h_open + GRID_END_EPS * step, step)
    vals = [clear(z) for z in zs]
    z0 = float(zs[int(np.argmax(vals))])
    fine = np.arange(max(0.0, z0 - step), min(h_open, z0 + step) + GRID_END_EPS * step, step / 20.0)
    vals = [clear(z) for z in fine]
    k = int(np.argmax(vals))
    return np.array([0.0, 0.0, float(fine[k])]), float(vals[k])


def pushes(mujoco: ModuleType, hm: MjHand, data: mujoco.MjData, start: Sequence[float],
           directions: Sequence[tuple[str, np.ndarray]], seconds: float, rng: np.random.Generator, *,
           record: bool = False, in_plane: bool = False) -> tuple[list[Trial], float, float]:
    """Push the ball from ``start`` (mm) along each ``(label, direction)`` with seeded pulses.

    Returns ``(trials, simulated seconds, largest stiff penetration in mm)``;
    ``in_plane`` keeps the pulses in the plane ``z = 0``.
    """
    weight = hm.mass * G
    out, sim, pen = [], 0.0, 0.0
    for label, direction in directions:
        pulses = _pulses(rng, seconds, weight)
        if in_plane:
            pulses = [(t, np.array([f[0], f[1], 0.0])) for t, f in pulses]
        mujoco.mj_resetData(hm.model, data)
        hm.set_ball(data, start)
        hm.set_gravity(direction)
        rec = [(0.0, *start)] if record else None
        t_esc, disp, p = _phase(mujoco, hm, data, seconds, start, pulses=pulses, record=rec)
        sim += data.time
        pen = max(pen, p)
        out.append(Trial(label, tuple(direction), t_esc is not None, t_esc, disp,
                         tuple(hm.ball_position(data)), len(pulses),
                         None if rec is None else np.array(rec)))
    return out, sim, pen


# ----------------------------------------------------------------- caging
def caging_test(design: HandDesign, q1: float, q2: float, radius: float, *,
                foam: float | None = None, max_strain: float | None = None, trials: int = 8,
                seed: int = 0, seconds: float = CAGE_SECONDS, record: bool = False) -> CageTest:
    """The caging test (module docstring) of a ball of ``radius`` (mm) at ``(q1, q2)`` (deg).

    Raises:
        InvalidParameterError, PoseOutOfLimitsError, CollisionError: bad input.
        MissingExtraError: MuJoCo is not installed.
    """
    mujoco = import_mujoco()
    design, q1, q2, radius, foam, max_strain, record = _inputs(design, q1, q2, radius, foam,
                                                               max_strain, record)
    trials, seed, seconds = check_trials(trials), check_seed(seed), _check_seconds(seconds)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    wall0 = time.perf_counter()
    hm = build_hand(design, q.q1, q.q2, radius, foam=q.foam, max_strain=q.max_strain)
    data = mujoco.MjData(hm.model)
    start, clearance = find_start(hm, data, q.h_open, hm.rigid)
    if clearance <= 0.0:
        return CageTest(hm.radius, False, None, clearance, (), None, None, None, 0.0,
                        time.perf_counter() - wall0)
    hm.set_ball_damping(CAGE_SPEED)
    rng = np.random.default_rng(seed)
    out, sim, pen = pushes(mujoco, hm, data, start, cage_directions(trials, rng), seconds, rng,
                           record=record)
    mujoco.mj_resetData(hm.model, data)  # rest under 1 g: dropped on the palm
    hm.set_ball(data, start)
    hm.set_gravity((0.0, 0.0, -1.0))
    _phase(mujoco, hm, data, 1.5, start, check_escape=False)
    rest = contact_depth(hm, data)
    sim += data.time
    escapes = sum(t.escaped for t in out)
    return CageTest(hm.radius, True, tuple(start), clearance, tuple(out), escapes, rest, pen, sim,
                    time.perf_counter() - wall0)


# ----------------------------------------------------------------- grasping
def open_pose(design: HandDesign) -> tuple[float, float]:
    """The pose the fingers close from: the lower joint limits (deg)."""
    return design.q1_limits[0], design.q2_limits[0]


def _normal_force(mujoco, hm, data, body_geoms=None) -> tuple[float, bool, float]:
    """Sum of the normal forces on the ball (N), whether a soft layer touches it, and the
    part of the force carried by the stiff geoms (rigid parts and incompressible cores, N).
    ``body_geoms``: the geoms of the grasped body (default: the ball's one geom)."""
    f6 = np.zeros(6)
    total, soft, stiff = 0.0, False, 0.0
    soft_ids = set(hm.soft)
    mine = {hm.ball_geom} if body_geoms is None else set(body_geoms)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.geom1 not in mine and c.geom2 not in mine:
            continue
        mujoco.mj_contactForce(hm.model, data, i, f6)
        total += abs(f6[0])
        on_soft = c.geom1 in soft_ids or c.geom2 in soft_ids
        soft = soft or on_soft
        stiff += 0.0 if on_soft else abs(f6[0])
    return total, soft, stiff


def grasp_test(design: HandDesign, q1: float, q2: float, radius: float, *,
               foam: float | None = None, max_strain: float | None = None,
               foam_stiffness: float | None = None, record: bool = False) -> GraspTest:
    """The grasp test (module docstring) of a ball of ``radius`` (mm) at ``(q1, q2)`` (deg).

    Deterministic (no random input). Raises as :func:`caging_test`.
    """
    mujoco = import_mujoco()
    design, q1, q2, radius, foam, max_strain, record = _inputs(design, q1, q2, radius, foam,
                                                               max_strain, record)
    foam_stiffness = None if foam_stiffness is None else sim_foam_stiffness(foam_stiffness)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    wall0 = time.perf_counter()
    hm = build_hand(design, q.q1, q.q2, radius, foam=q.foam, max_strain=q.max_strain,
                    foam_stiffness=foam_stiffness, welded=False, soft=True)
    m = hm.model
    data = mujoco.MjData(m)
    qo = open_pose(design)
    hm.set_pose(data, q.q1, q.q2)
    start, _ = find_start(hm, data, q.h_open)
    hm.set_pose(data, *qo)
    if hm.clearance(data) <= 0.0:  # the open pose is in the way there: its own best point
        start, clear = find_start(hm, data, q.h_open)
        if clear <= 0.0:
            return GraspTest(hm.radius, tuple(start), 0.0, tuple(start), 0.0, False, 0.0, (), 0.0,
                             time.perf_counter() - wall0, None, False)
    return close_and_hold(mujoco, hm, data, (q.q1, q.q2), qo, start, record, wall0)


def close_and_hold(mujoco: ModuleType, hm: MjHand, data: mujoco.MjData, pose: tuple[float, float],
                   qo: tuple[float, float], start: Sequence[float], record: bool, wall0: float,
                   body_geoms: Sequence[int] | None = None) -> GraspTest:
    """The grasp test's phases (module docstring) once the body floats at ``start`` (mm) with
    the fingers open at ``qo``: close to ``pose`` (deg) and settle, relax, then hold and shake
    along :data:`GRASP_DIRECTIONS`. ``hm`` may carry another body in the ball's place (its
    body, free joint and mass; :mod:`cagegrasp.sim.simulation_objects`), whose geoms are
    ``body_geoms``."""
    q1, q2 = pose
    hm.set_ball(data, start)
    hm.set_ball_damping(SETTLE_SPEED)
    zero = np.zeros(3)
    rec = [] if record else None

    def closing(t):
        u = min(1.0, t / CLOSE_SECONDS)
        hm.set_targets(data, qo[0] + u * (q1 - qo[0]), qo[1] + u * (q2 - qo[1]))

    _phase(mujoco, hm, data, CLOSE_SECONDS + SETTLE_SECONDS, start, gravity=lambda t: zero,
           ctrl=closing, record=rec, check_escape=False)
    hm.set_ball_damping(HOLD_SPEED)
    _phase(mujoco, hm, data, RELAX_SECONDS, start, gravity=lambda t: zero, record=rec,
           t0=CLOSE_SECONDS + SETTLE_SECONDS, check_escape=False)
    rest = hm.ball_position(data)
    pose_error = float(np.max(np.abs(hm.joint_angles(data) - np.array([q1, q2] * 3))))
    force, touching, stiff_force = _normal_force(mujoco, hm, data, body_geoms)
    state = _save(data)
    sim = data.time
    w = 2.0 * math.pi * SHAKE_HZ
    out = []
    for label, direction in GRASP_DIRECTIONS:
        _restore(data, state)
        g = G * np.asarray(direction, float)
        tr = None if rec is None else [(0.0, *rest)]
        t_esc, disp, _ = _phase(mujoco, hm, data, HOLD_SECONDS, rest, gravity=lambda t, g=g: g, record=tr)
        if t_esc is None:
            shake = lambda t, g=g: g * (1.0 + SHAKE_AMPLITUDE * MM * w * w * math.sin(w * t) / G)  # noqa: E731
            t2, disp2, _ = _phase(mujoco, hm, data, SHAKE_SECONDS, rest, gravity=shake, record=tr,
                                  t0=HOLD_SECONDS)
            disp = max(disp, disp2)
            t_esc = None if t2 is None else HOLD_SECONDS + t2
        sim += data.time - state["time"]
        out.append(Trial(label, tuple(direction), t_esc is not None, t_esc, disp,
                         tuple(hm.ball_position(data)), 0, None if tr is None else np.array(tr)))
    hm.set_gravity((0.0, 0.0, 0.0))
    return GraspTest(hm.radius, tuple(start), pose_error, tuple(rest), force, touching, stiff_force,
                     tuple(out), sim, time.perf_counter() - wall0, None if rec is None else np.array(rec))


def _save(data) -> dict:
    return {"time": data.time, "qpos": data.qpos.copy(), "qvel": data.qvel.copy(),
            "act": data.act.copy(), "ctrl": data.ctrl.copy(),
            "warm": data.qacc_warmstart.copy()}


def _restore(data, s: dict) -> None:
    data.time = s["time"]
    data.qpos[:], data.qvel[:], data.ctrl[:] = s["qpos"], s["qvel"], s["ctrl"]
    if data.act.size:
        data.act[:] = s["act"]
    data.qacc_warmstart[:] = s["warm"]
    data.xfrc_applied[:] = 0.0


# ----------------------------------------------------------------- bisection
@dataclass(frozen=True)
class EscapeBisection:
    """The simulated lower end of the rigid caging range (mm).

    ``lo`` escapes, ``hi`` is caged, ``hi - lo <= tolerance``; ``radius`` is the
    midpoint and ``bound = (hi - lo) / 2``; ``tests`` caging tests were run.
    """

    lo: float
    hi: float
    tests: int
    wall_seconds: float

    @property
    def radius(self) -> float:
        return 0.5 * (self.lo + self.hi)

    @property
    def bound(self) -> float:
        return 0.5 * (self.hi - self.lo)

    def to_json(self) -> dict:
        return {"escape_radius": self.radius, "bound": self.bound, "escapes_at": self.lo,
                "caged_at": self.hi, "tests": self.tests, "wall_seconds": self.wall_seconds}


def bisect_inputs(design: HandDesign | str, lo: float, hi: float,
                  tolerance: float) -> tuple[HandDesign, float, float, float]:
    """The validated ``(design, lo, hi, tolerance)`` of :func:`bisect_escape` (mm).

    The tolerance is at least :data:`BISECT_FLOOR` times ``hi``: a narrower
    bracket cannot be resolved in floating point (the bisection would never end).
    """
    design = as_design(design)
    lo, hi = sim_radius("r_min", lo, design), sim_radius("r_max", hi, design)
    tolerance = object_radius("tolerance", tolerance, design)
    if lo >= hi:
        raise InvalidParameterError("r_min", lo, f"must be below r_max ({hi:.12g} mm)")
    floor = BISECT_FLOOR * hi
    if tolerance < floor:
        raise InvalidParameterError("tolerance", tolerance, f"must be at least {floor:.3g} mm "
                                    f"({BISECT_FLOOR:g} of the radius): the bracket cannot "
                                    "shrink below a few float steps")
    return design, lo, hi, tolerance


def bisect_escape(design: HandDesign, q1: float, q2: float, lo: float, hi: float, *,
                  tolerance: float = BISECT_TOLERANCE_MM, foam: float | None = None,
                  max_strain: float | None = None, trials: int = 8, seed: int = 0,
                  seconds: float = CAGE_SECONDS, max_expand: int = 6) -> EscapeBisection:
    """Bisect the caging test between ``lo`` (mm, should escape) and ``hi`` (should be caged).

    A bracket end on the wrong side is moved outward by its width, doubling, at
    most ``max_expand`` times (then :class:`InvalidParameterError` naming it).
    A ball that does not fit counts as not caged.
    """
    design, lo, hi, tolerance = bisect_inputs(design, lo, hi, tolerance)
    max_expand = integer("max_expand", max_expand, 0, 20)
    trials, seed, seconds = check_trials(trials), check_seed(seed), _check_seconds(seconds)
    wall0 = time.perf_counter()
    n = 0

    def caged(r):
        nonlocal n
        n += 1
        return caging_test(design, q1, q2, r, foam=foam, max_strain=max_strain, trials=trials,
                           seed=seed, seconds=seconds).caged

    step = hi - lo
    for _ in range(max_expand + 1):
        if not caged(lo):
            break
        if lo <= SIM_MIN_RADIUS:
            raise InvalidParameterError("r_min", lo, "the ball is caged even at the smallest "
                                        f"radius simulated ({SIM_MIN_RADIUS:g} mm)")
        hi, lo, step = lo, max(lo - step, 0.5 * lo, SIM_MIN_RADIUS), 2 * step
    else:
        raise InvalidParameterError("r_min", lo, "the ball is caged even there: no escape found")
    for _ in range(max_expand + 1):
        if caged(hi):
            break
        lo, hi, step = hi, hi + step, 2 * step
    else:
        raise InvalidParameterError("r_max", hi, "the ball escapes (or does not fit) even there")
    while hi - lo > max(tolerance, BISECT_FLOOR * hi):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:  # no float between them: the bracket is as narrow as it gets
            break
        if caged(mid):
            hi = mid
        else:
            lo = mid
    return EscapeBisection(lo, hi, n, time.perf_counter() - wall0)


# ----------------------------------------------------------------- simulate
@dataclass(frozen=True)
class SimulationResult:
    """Everything :func:`simulate` measured (mm, deg, N, s).

    Attributes:
        design: its name; q1, q2: the pose (deg); foam, max_strain, foam_stiffness (N/mm).
        test: "cage", "grasp" or "both"; trials, seed: of the caging test.
        cage, grasp: per radius, the :class:`CageTest` / :class:`GraspTest` (empty if not run).
        mujoco: MuJoCo's version; sim_seconds, wall_seconds: totals.
    """

    design: str
    q1: float
    q2: float
    radii: tuple
    foam: float
    max_strain: float
    foam_stiffness: float
    test: str
    trials: int
    seed: int
    cage: tuple
    grasp: tuple
    mujoco: str
    sim_seconds: float
    wall_seconds: float

    @property
    def caged(self) -> bool | None:
        return None if not self.cage else all(c.caged for c in self.cage)

    @property
    def grasped(self) -> bool | None:
        return None if not self.grasp else all(g.grasped for g in self.grasp)

    @property
    def holds(self) -> bool:
        """The requested tests all passed at every radius."""
        return all(v for v in (self.caged, self.grasped) if v is not None)

    def to_json(self) -> dict:
        return {"design": self.design, "q1": self.q1, "q2": self.q2, "radii": list(self.radii),
                "foam": self.foam, "max_strain": self.max_strain,
                "foam_stiffness": self.foam_stiffness, "test": self.test, "trials": self.trials,
                "seed": self.seed, "caged": self.caged, "grasped": self.grasped,
                "holds": self.holds, "cage": [c.to_json() for c in self.cage],
                "grasp": [g.to_json() for g in self.grasp], "mujoco": self.mujoco,
                "sim_seconds": self.sim_seconds, "wall_seconds": self.wall_seconds}


def simulate(design: HandDesign, q1: float, q2: float, r_min: float, r_max: float | None = None, *,
             foam: float | None = None, max_strain: float | None = None,
             foam_stiffness: float | None = None, test: str = "both", trials: int = 8,
             seed: int = 0, record: bool = False) -> SimulationResult:
    """The caging and/or grasp test at both ends of ``[r_min, r_max]`` (mm), pose in deg.

    Raises:
        InvalidParameterError (naming the field), PoseOutOfLimitsError,
        CollisionError: bad input; MissingExtraError: no MuJoCo.
    """
    mujoco = import_mujoco()
    design = as_design(design)
    test = choice("test", test, TESTS)
    trials, seed, record = check_trials(trials), check_seed(seed), boolean("record", record)
    q1, q2 = real("q1", q1), real("q2", q2)
    r_min = sim_radius("r_min", r_min, design)
    r_max = r_min if r_max is None else sim_radius("r_max", r_max, design)
    if r_min > r_max:
        raise InvalidParameterError("r_min", r_min, f"must not exceed r_max ({r_max:.12g} mm)")
    foam = None if foam is None else real("foam", foam)
    max_strain = None if max_strain is None else real("max_strain", max_strain)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    k = sim_foam_stiffness(design.foam_stiffness if foam_stiffness is None else foam_stiffness)
    radii = (r_min,) if r_min == r_max else (r_min, r_max)
    wall0 = time.perf_counter()
    cage = tuple(caging_test(design, q.q1, q.q2, r, foam=q.foam, max_strain=q.max_strain,
                             trials=trials, seed=seed, record=record)
                 for r in radii) if test in ("cage", "both") else ()
    grasp = tuple(grasp_test(design, q.q1, q.q2, r, foam=q.foam, max_strain=q.max_strain,
                             foam_stiffness=k, record=record)
                  for r in radii) if test in ("grasp", "both") else ()
    sim = sum(c.sim_seconds for c in cage) + sum(g.sim_seconds for g in grasp)
    return SimulationResult(design.name, q.q1, q.q2, radii, q.foam, q.max_strain, k, test, trials,
                            seed, cage, grasp, mujoco.__version__, sim,
                            time.perf_counter() - wall0)
