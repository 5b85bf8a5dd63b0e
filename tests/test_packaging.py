"""One distribution, one import namespace: a normal (non-editable) install works too."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                           "-q", "-w", str(out), str(ROOT)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"pip wheel failed: {proc.stderr[-2000:]}")
    (whl,) = out.glob("cagegrasp-*.whl")
    return whl


def test_wheel_has_one_namespace(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.startswith("cagegrasp-")}
    assert top == {"cagegrasp"}, top
    for must in ("cagegrasp/design/hand.py", "cagegrasp/design/designs/maeda2012.toml",
                 "cagegrasp/kinematics/geometry.py", "cagegrasp/optimize/__init__.py",
                 "cagegrasp/cli/__init__.py", "cagegrasp/kinematics/exact/__init__.py"):
        assert must in names


def test_normal_install_imports(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); "
            "import cagegrasp.design.hand as h, cagegrasp.kinematics.quantities as q, cagegrasp.optimize; "
            "assert h.__file__.startswith(sys.argv[1]), h.__file__; "
            "d = h.load_design('maeda2012'); print(round(q.pose_quantities(d, 0, 30).L, 3))")
    proc = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "76.823"
