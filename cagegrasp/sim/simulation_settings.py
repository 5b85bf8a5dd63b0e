"""The physics check's fixed settings that the command line shows before it imports MuJoCo.

The tests a run can ask for, the trial counts it accepts and the simulated time
of one caging direction (docs/simulation.md). Plain numbers and names only: the
``simulate`` parser builds its help from them without importing the simulation
(:mod:`cagegrasp.sim.simulation` re-exports them).
"""

CAGE_SECONDS = 4.0  #: simulated time per caging direction (s)
MIN_TRIALS, MAX_TRIALS = 8, 256  #: caging directions a run accepts
TESTS = ("cage", "grasp", "both")  #: what ``simulate`` can run
