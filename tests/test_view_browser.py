"""The 3-D view in a real browser: headless Chromium with software WebGL takes a screenshot.

Skipped, with the reason, where no Chromium is installed (``make test`` installs
Debian's ``chromium`` when it runs as root). The screenshot of maeda2012 at
(0, 30) deg with a 42.5 mm ball and its cage pocket must not be blank, and the
colours of the rigid parts, the foam, the ball and the pocket must each cover a
share of the pixels; the compact gripper's view must differ from it.

Pixel classes (hue in degrees, saturation and value in [0, 1]) follow from the
scene's colours and alpha blending over a white page: the rigid parts are the
dark slate of the links, alone or seen through the translucent orange foam
(dark, at most moderately saturated, not blue-green); the foam is orange (hue
20-50) and light; the ball is translucent blue over white or over the palm
(hue 195-235, light); the pocket is green, seen through the blue ball as a
dark teal (hue 150-205, saturated, dark).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.studies.view import hand_view
from cagegrasp.studies.view_scene import chromium, screenshot

if chromium() is None and os.environ.get("CI"):
    # CI installs the browser (the Makefile's `browser` target): its absence there is a failure
    raise RuntimeError("CI is set but there is no chromium on PATH: `make test` should have installed "
                       "Debian's chromium (the Makefile's browser target)")
pytestmark = pytest.mark.skipif(chromium() is None, reason="no chromium on PATH (Debian package "
                                "`chromium`; `make test` installs it when run as root)")


def shot(page, png) -> np.ndarray:
    """The page rendered by headless Chromium at 1024 x 768, as an ``(h, w, 3)`` array in [0, 1]."""
    from matplotlib.image import imread

    return imread(screenshot(page, png, 1024, 768))[..., :3]


def classes(img: np.ndarray) -> dict[str, float]:
    """The share of the pixels in each class (module docstring)."""
    from matplotlib.colors import rgb_to_hsv

    hsv = rgb_to_hsv(np.clip(img, 0, 1))
    h, s, v = 360 * hsv[..., 0], hsv[..., 1], hsv[..., 2]
    blue_green = (h >= 150) & (h <= 235)
    return {"background": float(np.mean((v > 0.97) & (s < 0.03))),
            "rigid": float(np.mean((v < 0.6) & (s < 0.6) & ~blue_green)),
            "foam": float(np.mean((h >= 20) & (h <= 50) & (s >= 0.3) & (v >= 0.65))),
            "ball": float(np.mean((h >= 195) & (h <= 235) & (s >= 0.15) & (v >= 0.55))),
            "pocket": float(np.mean((h >= 150) & (h <= 205) & (s >= 0.4) & (v <= 0.5)))}


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("browser")
    m = tmp / "maeda.html"
    hand_view(load_design("maeda2012"), 0.0, 30.0, m, radius=42.5, pocket=True)
    c = tmp / "compact.html"
    hand_view(load_design("compact_gripper"), 0.0, 30.0, c, radius=21.0, pocket=True)
    return shot(m, tmp / "maeda.png"), shot(c, tmp / "compact.png")


def test_the_view_renders_every_part(shots):
    img, _ = shots
    assert img.shape == (768, 1024, 3)
    share = classes(img)
    assert 0.2 < share["background"] < 0.9, share  # neither blank nor all hand
    assert share["rigid"] > 0.04, share
    assert share["foam"] > 0.04, share
    assert share["ball"] > 0.003, share
    assert share["pocket"] > 0.005, share


def test_the_compact_gripper_looks_different(shots):
    a, b = shots
    differ = np.mean(np.abs(a - b).max(axis=2) > 0.1)
    assert differ > 0.05, differ
    assert classes(b)["pocket"] > 0.002  # its pocket is drawn too
