"""The studies over the library: figures (:mod:`~cagegrasp.studies.figures`,
:mod:`~cagegrasp.studies.figures_hand`, :mod:`~cagegrasp.studies.figures_maps`) over drawable
sections of the hand (:mod:`~cagegrasp.studies.sections`), the 3-D view
(:mod:`~cagegrasp.studies.view`, :mod:`~cagegrasp.studies.view_scene`), design sweeps
(:mod:`~cagegrasp.studies.sweep` and its case, file and solver modules), URDF/SRDF export
(:mod:`~cagegrasp.studies.export`) and the output folders of ``codesign --out`` and
``simulate --out`` (:mod:`~cagegrasp.studies.codesign_output`,
:mod:`~cagegrasp.studies.simulation_output`). Only the command line imports this package.
"""
