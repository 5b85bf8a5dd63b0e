"""Make the README's pictures of the 3-D view: ``python docs/make_pictures.py``.

* ``docs/hand.png`` (the README's first picture): ``cagegrasp view maeda2012
  --q1 0 --q2 30 --radius 42.5 --pocket``, rendered by headless Chromium with
  software WebGL at 1200 x 800;
* ``docs/escape_paths.png``: the ``view.html`` of ``cagegrasp simulate maeda2012
  --q1 0 --q2 30 --radius 39 --test cage --out DIR`` (MuJoCo, the ``sim`` extra):
  the eight caging trials' ball paths, the one through the tip opening in red.

Needs Debian's ``chromium`` on PATH (``make browser`` installs it as root).
Prints each picture's pixel shares by colour class (those of the browser test).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))


def main() -> None:
    from matplotlib.image import imread
    from test_view_browser import classes

    from cagegrasp.design.hand import load_design
    from cagegrasp.studies.view import hand_view, simulation_view
    from cagegrasp.studies.view_scene import screenshot

    design = load_design("maeda2012")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "hand.html"
        hand_view(design, 0.0, 30.0, page, radius=42.5, pocket=True)
        out = screenshot(page, HERE / "hand.png", 1200, 800)
        print(out, {k: round(v, 4) for k, v in classes(imread(out)[..., :3]).items()})
        from cagegrasp.sim.simulation import simulate

        res = simulate(design, 0.0, 30.0, 39.0, test="cage", record=True)
        page = Path(tmp) / "escape.html"
        simulation_view(design, res, page)
        out = screenshot(page, HERE / "escape_paths.png", 1024, 768)
        print(out, {k: round(v, 4) for k, v in classes(imread(out)[..., :3]).items()})


if __name__ == "__main__":
    main()
