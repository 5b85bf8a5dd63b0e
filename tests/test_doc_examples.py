"""The sample outputs of the README and docs/ are what the commands print today.

``docs/make_examples.py`` writes every example; here the quick ones (no solver, no
simulation) are run again and compared with what the page shows, each number to its printed
precision (times are not compared). A failure means a sample went stale: run
``python docs/make_examples.py`` and commit the pages.
"""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("make_examples", ROOT / "docs" / "make_examples.py")
mk = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mk)

EXAMPLES = [(name, cmd, kind, m.group("body")) for name in mk.FILES
            for m, cmd, kind in mk.examples((ROOT / name).read_text(encoding="utf-8"))]


def test_every_page_has_examples_and_each_block_is_filled():
    assert {name for name, *_ in EXAMPLES} >= {"README.md", "docs/cli.md"}
    assert all(body.strip() for *_, body in EXAMPLES), [cmd for _, cmd, _, body in EXAMPLES if not body.strip()]


def test_the_comparison_sees_a_changed_digit():
    shown = "  d_tip  68.689 mm\n  time  1.2 s\n"
    assert mk.same(shown, "  d_tip  68.6894 mm\n  time  9.9 s\n") == []      # within the printed precision
    assert mk.same(shown, "  d_tip  68.699 mm\n  time  1.2 s\n") != []


@pytest.mark.parametrize("name, cmd, kind, body", [e for e in EXAMPLES if mk.quick(e[1])],
                         ids=lambda v: v if isinstance(v, str) and v.startswith("cagegrasp") else None)
def test_quick_example_is_current(name, cmd, kind, body):
    assert mk.same(body, mk.run(cmd, kind)) == [], f"{name}: {cmd} (python docs/make_examples.py)"
