"""cagegrasp: caging-based grasping by robot hands with rigid and soft parts.

Subpackages:
    cagegrasp.design      the hand's parameters, the planar system, the closed-form conditions
    cagegrasp.kinematics  URDF, Pinocchio and CasADi kinematics, the paper's quantities
    cagegrasp.optimize    the design optimiser and grasp-pose selection
    cagegrasp.cli         the command line (nothing else imports it)

Modules of this folder (figures, sweeps, URDF export) are the studies layer:
they use the library and are used by the command line.
"""

__version__ = "0.1.0"
