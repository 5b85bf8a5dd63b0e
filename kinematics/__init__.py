"""The hand's kinematics and the paper's quantities (docs/geometry.md sections 1-3).

The URDF and Pinocchio model of a design (:mod:`~cagegrasp.kinematics.urdf`,
:mod:`~cagegrasp.kinematics.hand_model`), the quantities written once for numpy
and CasADi (:mod:`~cagegrasp.kinematics.geometry`, :mod:`~cagegrasp.kinematics.fit`),
their public numeric face (:mod:`~cagegrasp.kinematics.quantities`), the
collision, palm and domain checks (:mod:`~cagegrasp.kinematics.pose_checks`)
and the exact check (:mod:`cagegrasp.kinematics.exact`).
"""
