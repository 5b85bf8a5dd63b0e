"""The design optimiser and grasp pose selection.

``optimize`` (global optimum of docs/geometry.md section 5), ``select_pose``
(the same with the foam fixed, solver cached per design) and
``optimize_planar`` (Section III, closed form) all return a
:class:`~cagegrasp.optimize.result.Result`. Imports are lazy so that the CLI
stays quick to start.
"""

from __future__ import annotations

__all__ = ["optimize", "select_pose", "optimize_planar", "Result"]


def __getattr__(name):
    if name == "optimize":
        from cagegrasp.optimize.optimizer import optimize
        return optimize
    if name == "select_pose":
        from cagegrasp.optimize.select import select_pose
        return select_pose
    if name == "optimize_planar":
        from cagegrasp.optimize.planar import optimize_planar
        return optimize_planar
    if name == "Result":
        from cagegrasp.optimize.result import Result
        return Result
    raise AttributeError(name)
