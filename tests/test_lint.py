"""The linter's verdict on the whole tree: ruff with the configuration of pyproject.toml
(pyflakes, pycodestyle, import order, bugbear). A finding fails the suite with ruff's own lines."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_check_finds_nothing():
    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    assert ruff, "ruff is in the test extra: pip install -e '.[test]'"
    run = subprocess.run([ruff, "check", "--no-cache", "--output-format", "concise", "."], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def test_the_package_says_it_is_typed():
    assert (ROOT / "cagegrasp" / "py.typed").is_file()
