"""The speed unit every benchmark quotes its absolute times in.

The median time (s), over ``n`` repetitions, of one small numpy step, the kind of work the
project's per-pose evaluations are made of: ``np.linalg.norm(np.broadcast_to(v, (64, 3)) - w,
axis=1).max()`` with ``v = np.arange(3.0)`` and ``w = np.ones((64, 3))``. Measured in the same
process and run as the figure, so that a figure in units compares across machines and loads.
"""

import statistics
import time

import numpy as np


def unit(n: int = 3000) -> float:
    """The speed unit (s): see the module docstring."""
    v, w = np.arange(3.0), np.ones((64, 3))
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        np.linalg.norm(np.broadcast_to(v, (64, 3)) - w, axis=1).max()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)
