"""The command line starts light: parsing imports none of the heavy libraries.

Each check runs in a fresh interpreter (``sys.modules`` of this test process
already holds everything) and reads ``sys.modules``: which modules are loaded,
not how long they took, so it cannot flake on a loaded machine.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: modules a command's own work needs, never the parser (``cagegrasp --help``)
HEAVY = ("casadi", "pinocchio", "scipy", "mujoco", "distributed", "dask", "matplotlib", "skimage", "cc3d",
         "tqdm", "numpy", "cagegrasp.kinematics.exact", "cagegrasp.kinematics.quantities",
         "cagegrasp.optimize", "cagegrasp.sim.simulation", "cagegrasp.sim.mjcf")


def _loaded(code: str) -> list[str]:
    """The modules of :data:`HEAVY` loaded after ``code`` runs in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120,
                         cwd="/")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_cli_package_imports_nothing_heavy():
    assert _loaded("import cagegrasp.cli") == []


def test_building_the_whole_parser_imports_nothing_heavy():
    """Every command group's ``register`` (help texts, defaults, choices) stays light."""
    assert _loaded("from cagegrasp.cli import build_parser\nbuild_parser()") == []


@pytest.mark.parametrize("module", ["cagegrasp", "cagegrasp.exceptions", "cagegrasp.units",
                                    "cagegrasp.tolerances", "cagegrasp.design.conditions"])
def test_the_foundation_imports_nothing_heavy(module):
    assert _loaded(f"import {module}") == []


def test_designs_needs_no_solver():
    """``cagegrasp designs`` reads the bundled TOML files: no numpy, CasADi, Pinocchio or SciPy."""
    loaded = _loaded("import contextlib, io\nfrom cagegrasp.cli import main\n"
                     "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['designs']) == 0")
    assert loaded == [], loaded


def test_python_dash_m_cagegrasp_runs_the_cli():
    out = subprocess.run([sys.executable, "-m", "cagegrasp", "--version"], capture_output=True,
                         text=True, timeout=120, cwd="/")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("cagegrasp ")
