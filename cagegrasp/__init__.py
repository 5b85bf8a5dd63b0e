"""cagegrasp: caging-based grasping by robot hands with rigid and soft parts.

Subpackages:
    cagegrasp.design      the hand's parameters, the planar system, the closed-form conditions
    cagegrasp.kinematics  URDF, Pinocchio and CasADi kinematics, the paper's quantities
    cagegrasp.optimize    the design optimiser and grasp-pose selection
    cagegrasp.studies     figures, the 3-D view, sweeps, export, output folders (the studies layer)
    cagegrasp.sim         the physics check in MuJoCo (the ``sim`` extra)
    cagegrasp.cli         the command line (nothing else imports it)

The modules of this folder are the foundation every layer uses: the exception hierarchy
(``exceptions``), the unit conversions (``units``) and the named tolerances (``tolerances``).
"""

__version__ = "0.1.0"
