"""The exact check: the necessary and sufficient grasp range at one pose, with an error bound.

Where the paper's conditions (22)-(25) are sufficient, this subpackage computes
the range of object radii that the hand (or three disc robots) actually cages
and grasps, to within a stated bound (docs/geometry.md section 6). Modules, from
the bottom up:

* :mod:`~cagegrasp.kinematics.exact.distance`: signed distance fields of the
  hand's bodies (cuboids, cylinders, the palm plate) and of disc sets (mm).
* :mod:`~cagegrasp.kinematics.exact.grid`: regular grids and the box algebra of
  their nodes and faces.
* :mod:`~cagegrasp.kinematics.exact.escape`: the escape field (the bottleneck
  value of a path to infinity) on one grid.
* :mod:`~cagegrasp.kinematics.exact.composite`: coarse and fine grids glued into
  one graph, with the lower and upper bounds of the escape value.
* :mod:`~cagegrasp.kinematics.exact.core`: the cage problem and its solution
  (escape threshold, fit end, soft supremum), independent of the robot.
* :mod:`~cagegrasp.kinematics.exact.hand`: the three-fingered hand
  (:func:`exact_grasp_range`, :func:`conservatism`, :class:`ExactResult`).
* :mod:`~cagegrasp.kinematics.exact.planar`: three disc robots
  (:func:`exact_grasp_range_2d`).

Lengths in mm, angles in degrees.
"""

from cagegrasp.design.validate import check_tolerance
from cagegrasp.kinematics.exact.distance import (
                                                 BodySet,
                                                 DiscSet,
                                                 HandBodies,
                                                 Primitive,
                                                 box,
                                                 cylinder,
                                                 hand_bodies,
                                                 palm_plate,
)
from cagegrasp.kinematics.exact.hand import (
                                                 VERDICTS,
                                                 ExactResult,
                                                 conservatism,
                                                 exact_grasp_range,
                                                 hand_problem,
                                                 result_from_figures,
)
from cagegrasp.kinematics.exact.planar import disc_problem, exact_grasp_range_2d

__all__ = ["BodySet", "DiscSet", "ExactResult", "HandBodies", "Primitive", "VERDICTS", "box",
           "check_tolerance", "conservatism", "cylinder", "disc_problem", "exact_grasp_range",
           "exact_grasp_range_2d", "hand_bodies", "hand_problem", "palm_plate",
           "result_from_figures"]
