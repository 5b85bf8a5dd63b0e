"""The physics check in MuJoCo (the ``sim`` extra): the model of the hand and an object built
from the project's URDF (:mod:`~cagegrasp.sim.mjcf`), the caging and grasp tests of a ball
(:mod:`~cagegrasp.sim.simulation`) and of an object's real shape
(:mod:`~cagegrasp.sim.simulation_objects`), the planar check of Section III
(:mod:`~cagegrasp.sim.simulation2d`) and the settings the command line shows before it imports
MuJoCo (:mod:`~cagegrasp.sim.simulation_settings`). docs/simulation.md.

It uses the library and nothing of the studies (:mod:`cagegrasp.studies` writes its files and
figures); nothing below the command line imports it.
"""
