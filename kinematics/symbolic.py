"""Symbolic (CasADi) forward kinematics of a Pinocchio model, and example-robot-data loading.

The pip wheel of Pinocchio (``pin``) has no ``pinocchio.casadi``, so this module walks
the Pinocchio joint tree itself and builds CasADi ``SX`` expressions of the world
placements that :func:`pinocchio.forwardKinematics` / :func:`pinocchio.framesForwardKinematics`
compute numerically. Pinocchio models are in metres and radians; so is everything here.

A placement ``M = (R, p)`` (rotation 3x3, translation 3x1, metres) composes as

    M_a M_b = (R_a R_b, p_a + R_a p_b),

and the tree walk is the one of Pinocchio::

    oM_i = oM_{parent(i)} · ( jointPlacements[i] · M_J(q) ),    oM_0 = identity
    oM_f = oM_{parentJoint(f)} · frames[f].placement.

Fixed URDF joints are frames in Pinocchio, so they need no special treatment.
"""

from __future__ import annotations

import difflib
import importlib.metadata
import importlib.util
import weakref
from pathlib import Path
from typing import Callable, Iterable

import casadi as ca
import numpy as np
import pinocchio as pin

from cagegrasp.exceptions import InvalidParameterError, ResourceNotFoundError

__all__ = [
    "ERD_ROBOTS",
    "clear_cache",
    "frame_placements_function",
    "joint_placements_function",
    "load_erd_robot",
    "robots_dir",
]

_ERD_SUBDIR = ("share", "example-robot-data", "robots")

#: Robots that :func:`load_erd_robot` knows: name -> URDF path relative to :func:`robots_dir`.
ERD_ROBOTS: dict[str, str] = {
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "allegro_right": "allegro_hand_description/urdf/allegro_right_hand.urdf",
    "allegro_left": "allegro_hand_description/urdf/allegro_left_hand.urdf",
}


def robots_dir() -> Path:
    """Locate the ``robots`` folder of the installed example-robot-data.

    Version 6 ships data only (no ``example_robot_data`` module), in
    ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``. The folder is found
    from the distribution's RECORD; older versions are found from the location of the
    ``example_robot_data`` module, whose ancestors contain ``share/example-robot-data/robots``.

    Returns:
        The absolute path of the folder holding ``*_description`` subfolders.

    Raises:
        ResourceNotFoundError: example-robot-data is not installed or has no robots folder.
    """
    searched: list[str] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
        searched.append("distribution 'example-robot-data' (not installed)")
    if dist is not None:
        candidates = [Path("cmeel.prefix", *_ERD_SUBDIR)]
        for rec in dist.files or ():
            hits = [k for k in range(len(rec.parts) - 2) if rec.parts[k : k + 3] == _ERD_SUBDIR]
            if hits:
                candidates.append(Path(*rec.parts[: hits[0] + 3]))
                break
        for rel in candidates:
            path = Path(str(dist.locate_file(rel))).resolve()
            if path.is_dir():
                return path
            searched.append(str(path))
    spec = importlib.util.find_spec("example_robot_data")
    if spec is not None and spec.origin:
        for parent in Path(spec.origin).resolve().parents:
            if parent.joinpath(*_ERD_SUBDIR).is_dir():
                return parent.joinpath(*_ERD_SUBDIR)
        searched.append(f"ancestors of {spec.origin}")
    raise ResourceNotFoundError("example-robot-data robots folder", searched)


def load_erd_robot(name: str) -> pin.Model:
    """Build the kinematic model (no geometry) of an example-robot-data robot.

    Args:
        name: a key of :data:`ERD_ROBOTS` (``finger_edu``, ``ur5``, ``panda``,
            ``allegro_right``, ``allegro_left``).

    Returns:
        A fresh ``pinocchio.Model`` (metres, radians), from ``pinocchio.buildModelFromUrdf``.

    Raises:
        InvalidParameterError: ``name`` is not a known robot.
        ResourceNotFoundError: the URDF file is missing from the installed data.
    """
    if name not in ERD_ROBOTS:
        raise InvalidParameterError("robot", name, f"one of {', '.join(sorted(ERD_ROBOTS))}")
    root = robots_dir()
    path = root / ERD_ROBOTS[name]
    if not path.is_file():  # the file may move between releases: look for it in its package
        package, file_name = ERD_ROBOTS[name].split("/")[0], Path(ERD_ROBOTS[name]).name
        found = sorted((root / package).rglob(file_name))
        if not found:
            raise ResourceNotFoundError(f"URDF of robot '{name}'", [path, root / package])
        path = found[0]
    return pin.buildModelFromUrdf(str(path))


# ---------------------------------------------------------------- SE3 algebra on SX

_SE3 = tuple  # (R: SX 3x3, p: SX 3x1)


def identity() -> _SE3:
    return ca.SX.eye(3), ca.SX.zeros(3, 1)


def _constant(M: pin.SE3) -> _SE3:
    return ca.SX(np.asarray(M.rotation)), ca.SX(np.asarray(M.translation).reshape(3, 1))


def compose(a: _SE3, b: _SE3) -> _SE3:
    """``(R_a, p_a)(R_b, p_b) = (R_a R_b, p_a + R_a p_b)``."""
    return ca.mtimes(a[0], b[0]), a[1] + ca.mtimes(a[0], b[1])


def _axis_rotation(u: np.ndarray, c, s) -> ca.SX:
    """Rodrigues' formula ``R = c I + s [u]x + (1 - c) u u^T`` for a unit axis ``u``.

    Written entry-wise with numeric ``u`` (as Pinocchio does) so that zero terms vanish
    and an aligned axis gives exact 0/1 entries.
    """
    skew = ((0.0, -u[2], u[1]), (u[2], 0.0, -u[0]), (-u[1], u[0], 0.0))
    R = ca.SX(3, 3)
    for i in range(3):
        R[i, i] = u[i] ** 2 + (1.0 - u[i] ** 2) * c
        for j in range(3):
            if i != j:
                R[i, j] = u[i] * u[j] * (1.0 - c) + skew[i][j] * s
    return R


def _quaternion_rotation(x, y, z, w) -> ca.SX:
    """Rotation of the quaternion ``(x, y, z, w)``, as Eigen's ``toRotationMatrix`` (unnormalised)."""
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


# Joints with one bounded coordinate theta (rad or m): M_J = (R(w, theta), v theta), where
# S = [v; w] is the constant motion subspace (revolute: v = 0; prismatic: w = 0; helical: v = h w).
SCREW = {f"JointModel{k}" for k in ("RX", "RY", "RZ", "RevoluteUnaligned", "PX", "PY", "PZ",
                                     "PrismaticUnaligned", "HX", "HY", "HZ", "HelicalUnaligned")}
# Unbounded revolute joints: two coordinates (cos theta, sin theta), used as given.
UNBOUNDED = {f"JointModel{k}" for k in ("RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned")}
_OTHER = {"JointModelTranslation", "JointModelSpherical", "JointModelFreeFlyer", "JointModelComposite"}
SUPPORTED_JOINTS = frozenset(SCREW | UNBOUNDED | _OTHER)


def motion_subspace(model: pin.Model, jmodel: pin.JointModel) -> tuple[np.ndarray, np.ndarray]:
    """Angular and linear parts ``(w, v)`` of a 1-DoF joint's constant motion subspace ``S``.

    Read from joint data because the Python bindings do not expose every joint's axis
    (e.g. ``JointModelRevoluteUnboundedUnaligned`` has no ``axis`` attribute).
    """
    jdata = jmodel.createData()
    jmodel.calc(jdata, pin.neutral(model))
    S = np.asarray(jdata.S, dtype=float).reshape(6)
    return S[3:], S[:3]


def joint_motion(model: pin.Model, jmodel: pin.JointModel, q: ca.SX, name: str) -> _SE3:
    """Placement ``M_J(q)`` of a joint's child frame in its parent frame (after ``jointPlacements``)."""
    kind, i = jmodel.shortname(), jmodel.idx_q
    if kind in SCREW:
        w, v = motion_subspace(model, jmodel)
        theta = q[i]
        R = _axis_rotation(w, ca.cos(theta), ca.sin(theta)) if w.any() else ca.SX.eye(3)
        return R, ca.SX(v.reshape(3, 1)) * theta
    if kind in UNBOUNDED:
        w, _ = motion_subspace(model, jmodel)
        return _axis_rotation(w, q[i], q[i + 1]), ca.SX.zeros(3, 1)
    if kind == "JointModelTranslation":
        return ca.SX.eye(3), q[i : i + 3]
    if kind == "JointModelSpherical":
        return _quaternion_rotation(*(q[i + k] for k in range(4))), ca.SX.zeros(3, 1)
    if kind == "JointModelFreeFlyer":
        return _quaternion_rotation(*(q[i + 3 + k] for k in range(4))), q[i : i + 3]
    if kind == "JointModelComposite":  # M = P_0 J_0 P_1 J_1 ... (sub-joints use absolute idx_q)
        comp, M = jmodel.extract(), identity()
        for sub, placement in zip(comp.joints, comp.jointPlacements):
            M = compose(M, compose(_constant(placement), joint_motion(model, sub, q, name)))
        return M
    raise InvalidParameterError(
        f"joint '{name}' type", kind,
        f"the symbolic FK supports {', '.join(sorted(SUPPORTED_JOINTS))}",
    )


def _joint_tree(model: pin.Model, q: ca.SX) -> list[_SE3]:
    """World placements ``oM_i`` of all joints (index 0 = universe = identity)."""
    oMi = [identity()]
    for i in range(1, model.njoints):
        local = compose(_constant(model.jointPlacements[i]),
                         joint_motion(model, model.joints[i], q, model.names[i]))
        oMi.append(compose(oMi[model.parents[i]], local))
    return oMi


# ---------------------------------------------------------------- cached public functions

# id(model) -> {key: Function}. An entry is dropped when its model is garbage-collected
# (weakref.finalize), so a recycled id() never serves a stale Function.
_CACHE: dict[int, dict[tuple, ca.Function]] = {}
_PINNED: dict[int, pin.Model] = {}  # models that cannot be weak-referenced are kept alive


def _cached(model: pin.Model, key: tuple, build: Callable[[], ca.Function]) -> ca.Function:
    per_model = _CACHE.get(id(model))
    if per_model is None:
        per_model = _CACHE[id(model)] = {}
        try:
            weakref.finalize(model, _CACHE.pop, id(model), None)
        except TypeError:
            _PINNED[id(model)] = model
    if key not in per_model:
        per_model[key] = build()
    return per_model[key]


def clear_cache() -> None:
    """Forget every cached Function (needed only after mutating a model in place)."""
    _CACHE.clear()
    _PINNED.clear()


def _frame_ids(model: pin.Model, frame_names: Iterable[str] | str | None) -> dict[str, int]:
    first: dict[str, int] = {}
    for fid, frame in enumerate(model.frames):
        first.setdefault(frame.name, fid)
    if frame_names is None:
        return first
    names = (frame_names,) if isinstance(frame_names, str) else tuple(frame_names)
    for n in names:
        if n not in first:
            close = difflib.get_close_matches(n, list(first), n=3)
            raise InvalidParameterError(
                "frame_names", n, f"not a frame of model '{model.name}'"
                + (f"; close: {', '.join(close)}" if close else ""))
    return {n: first[n] for n in dict.fromkeys(names)}


def frame_placements_function(
    model: pin.Model, frame_names: Iterable[str] | str | None = None
) -> ca.Function:
    """CasADi Function of the world placements ``data.oMf`` of frames.

    Contract: ``f = frame_placements_function(model, names)`` is an ``SX`` Function named
    ``"frame_placements"`` with one input ``q`` (``model.nq`` x 1; radians / metres, with
    ``(cos, sin)`` pairs for unbounded joints and ``(x, y, z, w)`` quaternions, as in
    Pinocchio) and, for each frame name ``n`` in order, two outputs ``R_<n>`` (3x3 rotation)
    and ``p_<n>`` (3x1 translation, metres) such that ``oMf = (R, p)``. So
    ``f(q)[2k]``/``f(q)[2k + 1]`` are frame ``k``'s, and ``f(q=q)["p_tool0"]`` works.

    A name shared by several frames means the first one (lowest id); duplicates in
    ``frame_names`` are dropped. ``frame_names=None`` means every distinct name, in frame-id
    order. Functions are cached per model object and frame list (see :func:`clear_cache`):
    calling twice returns the same object, so do not mutate a model after the first call.

    Raises:
        InvalidParameterError: an unknown frame name, or a joint type that is not supported.
    """
    ids = _frame_ids(model, frame_names)

    def build() -> ca.Function:
        q = ca.SX.sym("q", model.nq)
        oMi, outputs, names = _joint_tree(model, q), [], []
        for n, fid in ids.items():
            frame = model.frames[fid]
            outputs += compose(oMi[frame.parentJoint], _constant(frame.placement))
            names += [f"R_{n}", f"p_{n}"]
        return ca.Function("frame_placements", [q], outputs, ["q"], names)

    return _cached(model, ("frames", tuple(ids)), build)


def joint_placements_function(model: pin.Model) -> ca.Function:
    """CasADi Function of the world placements ``data.oMi`` of all joints but the universe.

    Same contract as :func:`frame_placements_function` (input ``q``; outputs ``R_<joint>``,
    ``p_<joint>`` for joints ``1 .. njoints - 1`` in id order), named ``"joint_placements"``.
    """
    def build() -> ca.Function:
        q = ca.SX.sym("q", model.nq)
        outputs, names = [], []
        for i, M in enumerate(_joint_tree(model, q)[1:], start=1):
            outputs += M
            names += [f"R_{model.names[i]}", f"p_{model.names[i]}"]
        return ca.Function("joint_placements", [q], outputs, ["q"], names)

    return _cached(model, ("joints",), build)
