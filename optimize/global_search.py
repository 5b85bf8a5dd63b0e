"""The cheap global step: a coarse vectorised grid, and IPOPT starts from its best cells.

The quantities do not depend on the object range, so the grid of
``(q1, q2, foam)`` is evaluated once per design (and ``max_strain``) and kept;
for a range its four margins are affine in ``R_min`` and ``R_max`` and cost
microseconds. The grid is evaluated with
:func:`~cagegrasp.optimize.evaluate.fast_quantities` (equal to the reference
``batch_quantities`` to 1e-9 mm, see the tests), which also labels each cell
with its structure (:class:`~cagegrasp.optimize.pieces.Mode`). The fit sphere,
the on-axis certificate and the peak's soft room (the costly parts) are computed
at the valid cells only: ``R_fit``, ``z_fit`` and ``S_axis`` are NaN (and the peak
``B``) at a cell that collides or is outside the domain, which no start and no
bound uses. Every margin of a valid cell is a lower bound of the margin there
(:meth:`GridTable.margins`; the certificate is read on
:data:`~cagegrasp.optimize.evaluate.GRID_CHAIN_SAMPLES` heights).

Starts: the best cell of every mode present on the grid, best first, then the
next best cells overall; a cell is a start only if it is collision-free and
inside the domain.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.conditions import DEFAULT_CONDITION, margins, slots
from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.pose_checks import DOMAIN_BETA_DEG
from cagegrasp.optimize.evaluate import POINT_NAMES, REGION_SIGNS, FastQuantities, fast_quantities
from cagegrasp.optimize.pieces import Mode
from cagegrasp.tolerances import BOUND_EPS

SQRT3 = math.sqrt(3.0)
GRID_STEP_DEG = 5.0   #: coarse grid step of the joint angles (deg)
FOAM_LEVELS = 5       #: foam levels across the design's bounds


@dataclass(frozen=True)
class GridTable:
    """Quantities on a grid of poses and foam thicknesses (flattened arrays)."""

    q1: np.ndarray
    q2: np.ndarray
    foam: np.ndarray
    fq: FastQuantities
    modes: tuple
    sound_modes: tuple = ()   #: the modes of the sound condition (no chain yet: read at a start)

    def margins(self, r_min: float, r_max: float, condition: str = DEFAULT_CONDITION) -> np.ndarray:
        """The four margin slots ``(4, n)``: tip, side, the condition's soft, fit (mm).

        Every value is a lower bound of the margin at the cell: exact but ``R_fit``
        (an evaluated height) and ``S_axis`` (an upper bound: the chain certificate).
        """
        f = self.fq
        m = margins(r_min, r_max, f.d_tip, f.L, f.D, f.a, f.R_fit, f.S_axis)
        return np.vstack(list(slots(m, condition).values()))

    def modes_for(self, condition: str) -> tuple:
        """The cells' modes for a condition: for ``sound`` the chain is read at a start
        (:func:`~cagegrasp.optimize.optimizer`'s starts), so cells differ by region and peak."""
        return self.modes if condition == "paper" else self.sound_modes

    def valid(self, foam_bounds: tuple[float, float]) -> np.ndarray:
        ok = self.fq.applicable & self.fq.collision_free
        return ok & (self.foam >= foam_bounds[0] - BOUND_EPS) & (self.foam <= foam_bounds[1] + BOUND_EPS)


def _axis(lo: float, hi: float, step: float) -> np.ndarray:
    n = max(2, int(math.ceil((hi - lo) / step)) + 1)
    ax = np.linspace(lo, hi, n)
    if lo < 0.0 < hi:  # the sign boundaries are where structures change: sample them
        ax = np.unique(np.append(ax, 0.0))
    return ax


def mode_of(fq: FastQuantities, j: int, condition: str = "paper") -> Mode:
    """The structure of pose ``j`` of a :class:`FastQuantities` (for ``sound``, computed
    with ``chains=True``)."""
    peak = str(fq.peak[j])
    if condition == "sound":
        return _mode(fq.signs[j], peak, None, fq.chain[j].bodies)
    return _mode(fq.signs[j], peak, None if peak == "B" else int(fq.soft[j]))


@functools.lru_cache(maxsize=None)
def _mode(signs, peak, soft, chain=None) -> Mode:
    return Mode(signs, peak, soft, chain)


@functools.lru_cache(maxsize=32)
def grid_table(design: HandDesign, max_strain: float, foams: tuple[float, ...] | None = None,
               step_deg: float = GRID_STEP_DEG) -> GridTable:
    """The coarse grid of a design (cached): joint limits at ``step_deg``, foam levels."""
    q1 = _axis(max(design.q1_limits[0], -DOMAIN_BETA_DEG), min(design.q1_limits[1], DOMAIN_BETA_DEG), step_deg)
    q2 = _axis(design.q2_limits[0], design.q2_limits[1], step_deg)
    if foams is None:
        foams = tuple(np.linspace(*design.foam_bounds, FOAM_LEVELS))
    Q1, Q2, F = (a.ravel() for a in np.meshgrid(q1, q2, np.asarray(foams, float), indexing="ij"))
    fq = fast_quantities(design, Q1, Q2, F, max_strain, fit_valid_only=True)
    modes, sound = _cell_modes(fq)
    return GridTable(Q1, Q2, F, fq, modes, sound)


def _cell_modes(fq: FastQuantities) -> tuple[tuple, tuple]:
    """Every cell's :class:`Mode` (:func:`mode_of`'s ``paper`` form) and its ``sound`` form
    without a chain, each distinct mode built once (the cells share a few dozen)."""
    names = len(POINT_NAMES)
    key = (fq.region * names + fq.peak_index) * 4 + (fq.soft + 1)   # soft: -1 (the base face) to 2
    distinct, inv = np.unique(key, return_inverse=True)
    paper, sound = np.empty(distinct.size, dtype=object), np.empty(distinct.size, dtype=object)
    for i, k in enumerate(distinct.tolist()):
        code, rest = divmod(k, 4 * names)
        pk, sf = POINT_NAMES[rest // 4], rest % 4 - 1
        paper[i] = m = _mode(REGION_SIGNS[code], pk, None if pk == "B" else sf)
        sound[i] = _mode(m.signs, m.peak, None, ())
    inv = inv.ravel()
    return tuple(paper[inv].tolist()), tuple(sound[inv].tolist())


def best_cells(table: GridTable, r_min: float, r_max: float, foam_bounds: tuple[float, float], n_extra: int = 1,
               max_modes: int = 5, window: float = 3.0, score: np.ndarray | None = None,
               condition: str = DEFAULT_CONDITION) -> list[int]:
    """Start cells: the best valid cell of each mode (best first), then the best overall.

    A mode whose best cell is more than ``window`` mm below the grid's best is not
    started (the NLP gains about 1 mm over its start cell on the bundled designs).
    ``score``: rank by these values (mm, ``-inf`` = not a start) instead of the
    design margin (the capped search of :mod:`~cagegrasp.optimize.optimizer`).
    """
    if score is None:
        M = table.margins(r_min, r_max, condition)
        m = np.where(table.valid(foam_bounds), M.min(axis=0), -np.inf)
    else:
        m = score
    order = np.argsort(-m, kind="stable")
    seen, starts = set(), []
    modes = table.modes_for(condition)
    for j in order:
        if not np.isfinite(m[j]):
            break
        mode = modes[j]
        if starts and m[j] < m[starts[0]] - window:
            break
        if mode not in seen:
            seen.add(mode)
            starts.append(int(j))
            if len(starts) >= max_modes:
                break
    extra = [int(j) for j in order[:n_extra + len(starts)] if int(j) not in starts and np.isfinite(m[j])]
    return starts + extra[:n_extra]


def grid_best(table: GridTable, r_min: float, r_max: float, foam_bounds: tuple[float, float],
              condition: str = DEFAULT_CONDITION) -> tuple[float, int]:
    """The best margin on the grid and its cell (``-inf, -1`` if no valid cell)."""
    M = table.margins(r_min, r_max, condition)
    m = np.where(table.valid(foam_bounds), M.min(axis=0), -np.inf)
    j = int(np.argmax(m))
    return float(m[j]), (j if np.isfinite(m[j]) else -1)
