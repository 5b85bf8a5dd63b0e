"""A 3-D scene of meshes in the hand frame, written as one offline HTML page or a ``.glb``.

The scene is a list of :class:`SceneItem`: a trimesh geometry (a ``Trimesh``
or a ``Path3D`` polyline) in its own frame, its 4x4 placement in the hand frame,
a colour and a legend label. Lengths are mm in the hand frame (``z`` the hand
axis, docs/geometry.md section 1); the glTF file (:func:`scene_glb`) is in
metres with ``y`` up, as the glTF specification asks, so Blender and other
viewers import it at its true size and upright: the one conversion is
:data:`TO_GLTF` (``cagegrasp.units.MM``, and the turn ``(x, y, z) -> (x, z, -y)``).

The HTML page (:func:`scene_html`) embeds the ``.glb`` as base64 and the
three.js library (r140, with its GLTFLoader and TrackballControls) that the
trimesh package ships inside its viewer template (``trimesh/resources/
templates/viewer.zip``): nothing is fetched at run time and the page opens in
any browser offline. Over the canvas: a legend (one entry per label), a title,
the units, and text labels pinned to 3-D points (:class:`Marker`). Orbit
(left drag), zoom (wheel) and pan (right drag) are the trackball's.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
import re
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from cagegrasp.exceptions import InvalidParameterError, ResourceNotFoundError
from cagegrasp.units import MM

if TYPE_CHECKING:
    import trimesh

FORMATS = (".html", ".glb")

#: hand frame (mm, z up) -> glTF (m, y up): (x, y, z) -> MM * (x, z, -y)
TO_GLTF = np.array([[MM, 0.0, 0.0, 0.0],
                    [0.0, 0.0, MM, 0.0],
                    [0.0, -MM, 0.0, 0.0],
                    [0.0, 0.0, 0.0, 1.0]])

#: the end of the library part of trimesh's viewer template (its own page script follows)
_LIBRARY_END = "var camera,controls,scene,renderer,tracklight"
#: strings of the minified library that spell a URL but fetch nothing; rewritten so that
#: the page holds no URL at all outside comments (an HTML document's createElement makes
#: XHTML elements, as createElementNS with that namespace does; a warning's link)
_URL_FREE = (('document.createElementNS("http://www.w3.org/1999/xhtml",t)', "document.createElement(t)"),
             ("https://github.com/mrdoob/three.js/pull/23228", "three.js pull request 23228"))


@dataclass(frozen=True)
class SceneItem:
    """One geometry of the scene.

    Attributes:
        geometry: a ``trimesh.Trimesh`` (its vertex colours are kept when
            ``colour`` is None) or a ``trimesh.path.Path3D`` (drawn as lines), in mm
            in its own frame; None for a legend entry alone.
        transform: (4, 4) its placement in the hand frame (mm).
        colour: RGBA in [0, 1] (alpha < 1: translucent), or None for vertex colours.
        label: the legend entry (items with the same label share it).
        legend: the legend's swatch colour (RGBA), default ``colour``.
    """

    geometry: Any
    transform: np.ndarray
    colour: tuple | None
    label: str
    legend: tuple | None = None


@dataclass(frozen=True)
class Marker:
    """A text label pinned to a point of the hand frame (mm)."""

    point: tuple
    text: str


def placed(geometry: Any, transform: np.ndarray | None = None, colour: Sequence[float] | None = None,
           label: str = "", legend: Sequence[float] | None = None) -> SceneItem:
    """A :class:`SceneItem` (the identity placement by default)."""
    t = np.eye(4) if transform is None else np.asarray(transform, float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise InvalidParameterError("transform", t.shape, "must be a finite 4x4 matrix")
    return SceneItem(geometry, t, None if colour is None else tuple(float(c) for c in colour),
                     label, legend)


def _rgba255(colour) -> np.ndarray:
    return np.clip(np.round(255 * np.asarray(colour, float)), 0, 255).astype(np.uint8)


def _coloured(item: SceneItem):
    """A copy of the item's geometry carrying its colour for the glTF exporter."""
    import trimesh
    from trimesh.visual.material import PBRMaterial

    geom = item.geometry.copy()
    if isinstance(geom, trimesh.Trimesh):
        if item.colour is not None:
            c = _rgba255(item.colour)
            mat = PBRMaterial(baseColorFactor=c, metallicFactor=0.0, roughnessFactor=0.7,
                              alphaMode="BLEND" if c[3] < 255 else "OPAQUE",
                              doubleSided=bool(c[3] < 255))
            geom.visual = trimesh.visual.TextureVisuals(material=mat)
    else:  # a path: one colour per entity
        c = _rgba255(item.colour if item.colour is not None else (0, 0, 0, 1))
        geom.colors = np.tile(c, (len(geom.entities), 1))
    return geom


def build_scene(items: Sequence[SceneItem]) -> trimesh.Scene:
    """The ``trimesh.Scene`` of ``items`` in glTF's frame (:data:`TO_GLTF`)."""
    import trimesh

    scene = trimesh.Scene()
    for k, item in enumerate(items):
        if item.geometry is None:  # a legend entry only
            continue
        name = f"{k:03d} {item.label}".strip()
        scene.add_geometry(_coloured(item), node_name=name, geom_name=name,
                           transform=TO_GLTF @ item.transform)
    return scene


def scene_glb(items: Sequence[SceneItem]) -> bytes:
    """The binary glTF of ``items`` (metres, y up; module docstring)."""
    return build_scene(items).export(file_type="glb")


@lru_cache(maxsize=1)
def three_library() -> str:
    """three.js with GLTFLoader and TrackballControls, from trimesh's viewer template.

    Raises:
        ResourceNotFoundError: the installed trimesh has no viewer template, or one
            this module does not recognise (the library part could not be cut out).
    """
    import trimesh.resources

    try:
        raw = trimesh.resources.get_bytes("templates/viewer.zip")
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            text = z.read("viewer.html.template").decode("utf-8")
    except (OSError, KeyError, zipfile.BadZipFile) as exc:
        raise ResourceNotFoundError("trimesh viewer template", [str(exc)]) from None
    start, end = text.find("<script>"), text.find(_LIBRARY_END)
    if start < 0 or end < 0:
        raise ResourceNotFoundError("trimesh viewer template",
                                    ["its three.js part was not found (an unknown trimesh version)"])
    lib = text[start + len("<script>"):end]
    for old, new in _URL_FREE:
        lib = lib.replace(old, new)
    if urls_outside_comments(lib):
        raise ResourceNotFoundError("trimesh viewer template",
                                    [f"it holds a URL: {urls_outside_comments(lib)[0]}"])
    return lib


def urls_outside_comments(text: str) -> list[str]:
    """The ``http://`` and ``https://`` strings of ``text`` outside ``/* */``, ``<!-- -->`` comments
    and ``//`` line comments (a line comment starts at ``//`` after a space or a line start)."""
    stripped = re.sub(r"/\*.*?\*/|<!--.*?-->", " ", text, flags=re.S)
    stripped = re.sub(r"(^|[\s;{}])//[^\n]*", r"\1", stripped)
    return re.findall(r"https?://[^\s\"'<>)]*", stripped)


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; overflow: hidden; font: 12px sans-serif; background: #fff; }}
#legend {{ position: absolute; top: 8px; left: 8px; background: rgba(255,255,255,0.85);
  padding: 6px 9px; border: 1px solid #ccc; border-radius: 4px; max-width: 46%; }}
#legend h1 {{ font-size: 14px; margin: 0 0 4px 0; }}
#legend div.row {{ margin: 2px 0; }}
#legend span.sw {{ display: inline-block; width: 12px; height: 12px; margin-right: 6px;
  vertical-align: -2px; border: 1px solid #555; }}
#legend p {{ margin: 4px 0 0 0; color: #444; font-size: 11px; }}
.marker {{ position: absolute; font-size: 12px; color: #111; white-space: nowrap;
  pointer-events: none; transform: translate(6px, -50%); }}
</style>
</head>
<body>
<div id="legend"><h1>{title}</h1>{rows}{notes}<p>units: mm &middot; drag: orbit &middot;
wheel: zoom &middot; right drag: pan</p></div>
<script>{library}</script>
<script>
var SCENE_GLB = "{glb}";
var MARKERS = {markers};
var VIEW = {view};
var camera, controls, scene, renderer, light, labels = [];
function toGltf(p) {{ return new THREE.Vector3(p[0] / 1000, p[2] / 1000, -p[1] / 1000); }}
function init() {{
  scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  scene.add(new THREE.AmbientLight(0xffffff, 0.45));
  light = new THREE.DirectionalLight(0xffffff, 0.65);
  scene.add(light);
  var top = new THREE.DirectionalLight(0xffffff, 0.35);
  top.position.set(0.3, 1.0, 0.2);
  scene.add(top);
  renderer = new THREE.WebGLRenderer({{antialias: true, preserveDrawingBuffer: true}});
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(window.innerWidth, window.innerHeight);
  document.body.appendChild(renderer.domElement);
  MARKERS.forEach(function (m) {{
    var d = document.createElement("div");
    d.className = "marker"; d.textContent = m.text; document.body.appendChild(d);
    labels.push({{el: d, at: toGltf(m.point)}});
  }});
  new THREE.GLTFLoader().load("data:application/octet-stream;base64," + SCENE_GLB, function (gltf) {{
    gltf.scene.traverse(function (o) {{
      if (o.material && o.material.transparent) {{
        // translucent parts: drawn after the opaque ones, and pulled towards the eye by a
        // depth offset so that a face coplanar with an opaque one (a foam cap on the palm) wins
        o.material.depthWrite = false; o.renderOrder = 1;
        o.material.polygonOffset = true; o.material.polygonOffsetFactor = -1; o.material.polygonOffsetUnits = -4;
      }}
    }});
    scene.add(gltf.scene);
    var box = new THREE.Box3().setFromObject(gltf.scene);
    var sphere = box.getBoundingSphere(new THREE.Sphere());
    var centre = VIEW.target ? toGltf(VIEW.target) : sphere.center;
    var r = VIEW.radius ? VIEW.radius / 1000 : sphere.radius;
    camera = new THREE.PerspectiveCamera(30, window.innerWidth / window.innerHeight, r / 50, r * 50);
    var e = VIEW.elev * Math.PI / 180, a = VIEW.azim * Math.PI / 180;
    var dir = toGltf([Math.cos(e) * Math.cos(a), Math.cos(e) * Math.sin(a), Math.sin(e)]).normalize();
    var dist = r / Math.sin(15 * Math.PI / 180) * (VIEW.zoom || 1.0);
    camera.position.copy(centre).addScaledVector(dir, dist);
    camera.up.set(0, 1, 0);
    camera.lookAt(centre);
    controls = new THREE.TrackballControls(camera, renderer.domElement);
    controls.rotateSpeed = 2.0; controls.zoomSpeed = 1.2; controls.panSpeed = 0.8;
    controls.staticMoving = true;
    controls.target.copy(centre);
    controls.addEventListener("change", render);
    window.addEventListener("resize", onResize, false);
    onResize();
    animate();
  }});
}}
function onResize() {{
  if (!camera) return;
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  controls.handleResize();
  render();
}}
function animate() {{ requestAnimationFrame(animate); controls.update(); }}
function render() {{
  light.position.copy(camera.position);
  renderer.render(scene, camera);
  labels.forEach(function (l) {{
    var p = l.at.clone().project(camera);
    l.el.style.left = ((p.x + 1) / 2 * window.innerWidth) + "px";
    l.el.style.top = ((1 - p.y) / 2 * window.innerHeight) + "px";
  }});
}}
init();
</script>
</body>
</html>
"""


def _css(colour) -> str:
    r, g, b, a = (list(colour) + [1.0])[:4]
    return f"rgba({round(255 * r)},{round(255 * g)},{round(255 * b)},{max(a, 0.35):.2f})"


def scene_html(items: Sequence[SceneItem], title: str, *, markers: Sequence[Marker] = (),
               notes: Sequence[str] = (), view: dict | None = None) -> str:
    """The self-contained page of ``items`` (module docstring).

    Args:
        items: the scene.
        title: the legend's heading.
        markers: text labels at points of the hand frame (mm).
        notes: lines under the legend's entries.
        view: the opening camera: ``elev``, ``azim`` (deg, about the hand axis from
            ``x``), optional ``target`` (a point, mm), ``radius`` (mm, what must fit
            in the view) and ``zoom`` (a factor on the distance).
    """
    seen, rows = set(), []
    for item in items:
        if not item.label or item.label in seen:
            continue
        seen.add(item.label)
        sw = item.legend or item.colour or (0.5, 0.5, 0.5, 1.0)
        rows.append(f'<div class="row"><span class="sw" style="background:{_css(sw)}"></span>'
                    f"{html.escape(item.label)}</div>")
    note_html = "".join(f"<p>{html.escape(n)}</p>" for n in notes)
    v = {"elev": 25.0, "azim": -60.0} | (view or {})
    glb = base64.b64encode(scene_glb(items)).decode("ascii")
    marks = [{"point": [float(x) for x in m.point], "text": m.text} for m in markers]
    return _PAGE.format(title=html.escape(title), rows="".join(rows), notes=note_html,
                        library=three_library(), glb=glb,
                        markers=json.dumps(marks).replace("</", "<\\/"),
                        view=json.dumps({k: (list(map(float, x)) if isinstance(x, (list, tuple, np.ndarray)) else x)
                                         for k, x in v.items()}))


def output_path(path: str | Path, field: str = "path") -> Path:
    """``path`` as a view file: ``.html`` or ``.glb`` in an existing folder, else an error naming ``field``."""
    out = Path(path)
    if out.suffix.lower() not in FORMATS:
        raise InvalidParameterError(field, str(path), "must end in .html or .glb")
    if out.is_dir():
        raise InvalidParameterError(field, str(path), "is a folder, not a file")
    if not out.parent.is_dir():
        raise InvalidParameterError(field, str(path), f"folder {out.parent} does not exist")
    return out


def write_scene(items: Sequence[SceneItem], path: str | Path, title: str, **page: Any) -> Path:
    """Write ``items`` to ``path``: ``.html`` (:func:`scene_html`) or ``.glb`` (:func:`scene_glb`)."""
    out = output_path(path)
    if out.suffix.lower() == ".glb":
        out.write_bytes(scene_glb(items))
    else:
        out.write_text(scene_html(items, title, **page), encoding="utf-8")
    return out


#: headless Chromium with software WebGL (SwiftShader), no network, no profile state
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--virtual-time-budget=5000", "--hide-scrollbars",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--no-first-run", "--disable-default-apps", "--mute-audio")


def chromium() -> str | None:
    """The path of a Chromium executable on PATH, or None."""
    import shutil

    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(page: str | Path, png: str | Path, width: int = 1024, height: int = 768,
               timeout: float = 120.0) -> Path:
    """Render ``page`` in headless Chromium (software WebGL) and save a ``width x height`` PNG.

    Raises:
        ResourceNotFoundError: no Chromium on PATH (Debian's package ``chromium``).
        StorageError: Chromium wrote no screenshot (its last output lines in the message).
    """
    import subprocess
    import tempfile

    from cagegrasp.exceptions import StorageError

    exe = chromium()
    if exe is None:
        raise ResourceNotFoundError("chromium (Debian package `chromium`)", ["PATH"])
    png = Path(png).resolve()
    if png.exists():
        png.unlink()
    with tempfile.TemporaryDirectory() as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--window-size={int(width)},{int(height)}",
               f"--user-data-dir={profile}", f"--screenshot={png}", Path(page).resolve().as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              env=os.environ | {"HOME": profile})
    if not png.exists():
        tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
        raise StorageError("png", str(png), f"chromium exited {proc.returncode}: {tail}")
    return png
