"""The notebooks: stored with their outputs, produced from the current generator, and they all run.

``make notebooks`` runs every notebook in full and stores its outputs; each
stored notebook carries the hash of the generator's cells it was made from
(``metadata.cagegrasp.source_sha256``, recomputed here from
``notebooks/make_notebooks.py``), so a notebook whose cells changed without a
new run is caught. The suite itself runs each notebook's quick
parameterisation (``CAGEGRASP_QUICK=1``: smaller grids, fewer cases; every cell
still runs) with nbclient on a kernel of this very interpreter (a kernelspec
in a temporary folder put first on JUPYTER_PATH). Run times are measured by
``tests/benchmarks/bench_notebooks.py``, not here.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "notebooks"
NOTEBOOKS = sorted(FOLDER.glob("*.ipynb"))


@pytest.fixture(scope="module")
def generator():
    sys.path.insert(0, str(FOLDER))
    try:
        import make_notebooks
    finally:
        sys.path.remove(str(FOLDER))
    return make_notebooks


def test_every_generated_notebook_is_stored(generator):
    assert sorted(generator.NOTEBOOKS) == [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_stored_from_the_current_generator(path, generator):
    cells = generator.NOTEBOOKS[path.name]
    stored = nbformat.read(path, as_version=4)
    # the hash, recomputed here without the generator's function
    digest = hashlib.sha256(json.dumps([[k, s] for k, s in cells]).encode("utf-8")).hexdigest()
    meta = stored.metadata.get("cagegrasp", {})
    assert meta.get("source_sha256") == digest, f"{path.name}: run `make notebooks`"
    assert [c.source for c in stored.cells] == [src for _, src in cells], path.name


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_stored_with_outputs(path):
    """Every code cell was run (in order, once) without error; the figures are stored."""
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    counts = [c.execution_count for c in code]
    assert counts == list(range(1, len(code) + 1)), f"{path.name}: run `make notebooks`"
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"], path.name
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 1, path.name


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    """A ``python3`` kernelspec of ``sys.executable``, first on JUPYTER_PATH; the quick switch on."""
    base = tmp_path_factory.mktemp("jupyter")
    spec = base / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "cagegrasp test kernel", "language": "python"}))
    mp = pytest.MonkeyPatch()
    mp.setenv("JUPYTER_PATH", str(base))
    mp.setenv("MPLBACKEND", "Agg")
    mp.setenv("CAGEGRASP_QUICK", "1")
    yield "python3"
    mp.undo()


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_quick(path, kernel, generator):
    from nbclient import NotebookClient

    nb = generator.build(generator.NOTEBOOKS[path.name])  # the cells, no stored outputs
    nb.cells.append(nbformat.v4.new_code_cell("assert QUICK, 'the quick switch was not read'"))
    NotebookClient(nb, timeout=600, kernel_name=kernel,
                   resources={"metadata": {"path": str(FOLDER)}}).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code), "every cell ran"
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors
    images = sum("image/png" in o.get("data", {}) for c in code for o in c.outputs)
    assert images >= 1, "every notebook shows at least one figure"
