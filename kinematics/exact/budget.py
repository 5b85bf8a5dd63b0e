"""The resource budget of the exact check: memory and time, estimated before allocating.

The exact check's cost is its fine nodes (:mod:`cagegrasp.kinematics.exact.core`):
the coarse grid is bounded (MAX_COARSE_NODES), the neck boxes and the pocket
boxes are not, since a box of ``n`` coarse cells per axis at subdivision ``k``
has ``(n k + 1)^d`` nodes and ``k`` grows as ``1 / tolerance``. So before every
fine box is laid, :class:`Tracker` checks the estimate

* memory: ``BASE_BYTES + BYTES_PER_NODE x (fine nodes alive at once)``
  against ``max_bytes`` (default :data:`DEFAULT_MAX_BYTES`, 2 GiB);
* time: ``SECONDS_PER_NODE x (fine nodes laid so far, the new box included)``
  against ``max_seconds`` (default :data:`DEFAULT_MAX_SECONDS`, 60 s).

A box that does not fit at the subdivision the tolerance asks for is laid at
the largest subdivision that fits (coarsening within the tolerance where it
can: the bound reached is checked afterwards). If the bound then misses the
tolerance, the check is refused with a
:class:`~cagegrasp.exceptions.ResourceLimitError` (exit 2) that names the
tolerance and the smallest one estimated to fit (the tolerance whose
subdivision is the one that fitted). The time estimate is backed by the clock:
past ``max_seconds`` the check stops with a
:class:`~cagegrasp.exceptions.BudgetExceededError` (exit 3).

The constants were measured on the bundled hands and the planar example
(peak resident memory over the largest number of fine nodes alive at once,
29-45 bytes; seconds over nodes laid, 0.3-0.9 us, on a shared 2-core machine),
with a margin; docs/limits.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

from cagegrasp.design.scalars import real
from cagegrasp.exceptions import BudgetExceededError, InvalidParameterError, ResourceLimitError

GIB = 2.0 ** 30
DEFAULT_MAX_BYTES = 2.0 * GIB   #: default memory budget of one exact check
DEFAULT_MAX_SECONDS = 60.0      #: default time budget of one exact check
BASE_BYTES = 0.3 * GIB          #: the process, the coarse grid and its graphs
BYTES_PER_NODE = 48.0           #: peak bytes per fine node alive (fields, labels, weights)
SECONDS_PER_NODE = 1.5e-6       #: seconds per fine node laid (evaluation, bisection)  # tol-ok: a measured cost
MIN_BYTES = 0.5 * GIB           #: the smallest memory budget accepted
MIN_SECONDS = 1.0               #: the smallest time budget accepted
MAX_BYTES = 1024.0 * GIB        #: the largest memory budget accepted (1 TiB)
MAX_SECONDS = 1.0e6             #: the largest time budget accepted (about 11 days)


@dataclass(frozen=True)
class Budget:
    """Memory (bytes) and time (s) one exact check may use (module docstring)."""

    max_bytes: float = DEFAULT_MAX_BYTES
    max_seconds: float = DEFAULT_MAX_SECONDS

    def __post_init__(self):
        b = real("max_memory", self.max_bytes)
        if not (math.isfinite(b) and MIN_BYTES <= b <= MAX_BYTES):
            raise InvalidParameterError("max_memory", self.max_bytes, "must be a number of bytes "
                                        f"from {MIN_BYTES / GIB:g} GiB to {MAX_BYTES / GIB:g} GiB")
        s = real("max_seconds", self.max_seconds)
        if not (math.isfinite(s) and MIN_SECONDS <= s <= MAX_SECONDS):
            raise InvalidParameterError("max_seconds", self.max_seconds,
                                        f"must be a number of seconds in [{MIN_SECONDS:g}, {MAX_SECONDS:g}]")
        object.__setattr__(self, "max_bytes", b)
        object.__setattr__(self, "max_seconds", s)

    @property
    def live_nodes(self) -> int:
        """Fine nodes that may be alive at once."""
        return int((self.max_bytes - BASE_BYTES) / BYTES_PER_NODE)

    @property
    def laid_nodes(self) -> int:
        """Fine nodes that may be laid in all."""
        return int(self.max_seconds / SECONDS_PER_NODE)


def make_budget(max_memory: float | None = None, max_seconds: float | None = None) -> Budget:
    """A :class:`Budget` from the library arguments (bytes, s; None: the defaults)."""
    return Budget(DEFAULT_MAX_BYTES if max_memory is None else max_memory,
                  DEFAULT_MAX_SECONDS if max_seconds is None else max_seconds)


def _round_up(x: float, digits: int = 2) -> float:
    """``x`` rounded up to ``digits`` significant digits."""
    if x <= 0 or not math.isfinite(x):
        return x
    e = math.floor(math.log10(x)) - digits + 1
    return math.ceil(x / 10.0 ** e * (1 - 1e-12)) * 10.0 ** e  # tol-ok: a value already round stays


class Tracker:
    """The nodes one exact check has laid and holds, against its :class:`Budget`.

    Args:
        budget: the budget; tolerance: the requested bound (mm); dim: 2 or 3.
        escape_factor: ``h_E / tolerance`` (the escape spacing per mm of tolerance).
    """

    def __init__(self, budget: Budget, tolerance: float, dim: int, escape_factor: float):
        self.budget, self.tolerance, self.dim = budget, tolerance, dim
        self.escape_factor = escape_factor
        self.t0 = time.perf_counter()
        self.laid = 0            # fine nodes laid so far
        self.peak = 0            # most fine nodes alive at once (estimate)
        self.smallest = None     # the smallest tolerance estimated to fit, after a block
        self.needed_live = 0     # the largest allocation asked for (alive at once)
        self.needed_laid = 0

    # -- checks --------------------------------------------------------------------
    def fits(self, alive_after: int, new: int) -> bool:
        """Whether laying ``new`` nodes, with ``alive_after`` alive then, stays in the budget."""
        return alive_after <= self.budget.live_nodes and self.laid + new <= self.budget.laid_nodes

    def lay(self, alive_after: int, new: int) -> None:
        """Record ``new`` nodes laid (the caller checked :meth:`fits`)."""
        self.laid += new
        self.peak = max(self.peak, alive_after)

    def _largest(self, ok, lo: int, hi: int) -> int:
        """The largest ``k`` in ``[lo, hi]`` with ``ok(k)``, ``ok`` monotone; ``lo - 1`` if none."""
        if not ok(lo):
            return lo - 1
        while hi > lo:
            mid = (lo + hi + 1) // 2
            lo, hi = (mid, hi) if ok(mid) else (lo, mid - 1)
        return lo

    def preflight(self, nodes_at: Callable[[int], int], k_want: int, alive_other: int, H: float,
                  base_laid: int) -> None:
        """Refuse now if boxes of ``nodes_at(k)`` nodes at ``k_want`` cannot fit a fresh budget.

        The estimate of a check before its fine boxes are laid: the neck boxes of
        the coarse grid at the subdivision the tolerance asks for, alive at once,
        and about twice their nodes laid (the first subdivision, then the
        refinement). Raises ResourceLimitError with the tolerance whose
        subdivision fits a fresh run (``base_laid``: the nodes its coarse stage lays).
        """
        ok = lambda k: (alive_other + nodes_at(k) <= self.budget.live_nodes  # noqa: E731
                        and 2 * nodes_at(k) <= self.budget.laid_nodes - self.laid)
        if ok(k_want):
            return
        self.needed_live = alive_other + nodes_at(k_want)
        self.needed_laid = self.laid + 2 * nodes_at(k_want)
        fresh = lambda k: (alive_other + nodes_at(k) <= self.budget.live_nodes  # noqa: E731
                           and base_laid + 2 * nodes_at(k) <= self.budget.laid_nodes)
        self._suggest(fresh, k_want, nodes_at, alive_other, H)
        raise self.refuse()

    def _suggest(self, fresh, k_want: int, nodes_at, alive_other: int, H: float) -> None:
        k_fit = self._largest(fresh, 1, k_want)
        if k_fit >= 1:
            self.block(H, k_fit)
        else:  # even one fine node per coarse one is too many: a coarser grid, by the excess
            over = (alive_other + nodes_at(1)) / max(self.budget.live_nodes, 1)
            self.need(H * max(over, 1.0) ** (1.0 / self.dim) / self.escape_factor)

    def subdivision(self, nodes_at: Callable[[int], int], k_now: int, k_want: int, alive_other: int, H: float) -> int:
        """The largest subdivision in ``[k_now, k_want]`` whose boxes fit now; records a block.

        ``nodes_at(k)``: the nodes the boxes would have at subdivision ``k``;
        ``alive_other``: nodes alive besides them. Returns ``k_now`` if none larger
        fits. After a block, the tolerance suggested is the one whose subdivision
        would fit a fresh budget with the same nodes alive besides.
        """
        ok = lambda k: self.fits(alive_other + nodes_at(k), nodes_at(k))  # noqa: E731
        if ok(k_want):
            return k_want
        self.needed_live = max(self.needed_live, alive_other + nodes_at(k_want))
        self.needed_laid = max(self.needed_laid, self.laid + nodes_at(k_want))
        fresh = lambda k: (alive_other + nodes_at(k) <= self.budget.live_nodes  # noqa: E731
                           and nodes_at(k) <= self.budget.laid_nodes)
        self._suggest(fresh, k_want, nodes_at, alive_other, H)
        return max(k_now, self._largest(ok, k_now, k_want))

    def block(self, H: float, k_fit: int) -> None:
        """A box could be laid only at ``k_fit``: the tolerance whose spacing is ``H / k_fit`` fits."""
        self.need(H / max(k_fit, 1) / self.escape_factor)

    def need(self, tolerance: float) -> None:
        """Record that the budget holds the check only at ``tolerance`` or above (mm)."""
        self.smallest = max(self.smallest or 0.0, tolerance)

    def clock(self, what: str = "the exact check") -> None:
        """Stop with BudgetExceededError past the time budget."""
        dt = time.perf_counter() - self.t0
        if dt > self.budget.max_seconds:
            raise BudgetExceededError(what, dt, self.budget.max_seconds)

    @property
    def blocked(self) -> bool:
        return self.smallest is not None

    def refuse(self) -> ResourceLimitError:
        """The error for a tolerance the budget could not meet (after :meth:`block`)."""
        smallest = _round_up(max(self.smallest, self.tolerance * 1.01))
        need_b = BASE_BYTES + BYTES_PER_NODE * max(self.needed_live, self.peak)
        need_s = SECONDS_PER_NODE * max(self.needed_laid, self.laid)
        return ResourceLimitError("tolerance", self.tolerance, need_b, need_s,
                                  self.budget.max_bytes, self.budget.max_seconds, smallest)

    def info(self) -> dict:
        return {"laid_nodes": self.laid, "peak_nodes": self.peak,
                "estimated_bytes": BASE_BYTES + BYTES_PER_NODE * self.peak,
                "estimated_seconds": SECONDS_PER_NODE * self.laid}
