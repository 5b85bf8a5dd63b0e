"""Finger 0's parts as CasADi expressions of the joint angles AND the design's numbers.

The design parameters are explicit inputs: the
symbolic kinematics of the hand's Pinocchio model are built once per hand
*structure* (its joint tree, joint types and axes, and the rotations of the
joint and collision-object placements) with every length a symbol of a design
vector ``d``; a design of that structure is then a numeric ``d``
(:func:`design_vector`), and no expression graph, Function or solver is built
per design. The optimiser's NLP (:mod:`cagegrasp.optimize.nlp`) and the
feature Function of :mod:`cagegrasp.optimize.pieces` are built on these
parts, so a new design costs its Pinocchio model and one numeric vector.

The tree walk is :mod:`cagegrasp.kinematics.symbolic`'s (the one of
Pinocchio), restricted to the joints that carry finger 0's objects::

    oM_i = oM_{parent(i)} · ( (R_i, t_i) · M_J(q) ),    oM_g = oM_{parent(g)} · (R_g, t_g)

with the rotations ``R_i``, ``R_g`` numeric (part of the :class:`Structure`, the
cache key) and the translations ``t_i``, ``t_g`` (metres) entries of ``d``; the
objects' half sizes (metres) and the design scalars the NLP needs (mm:
``half_thickness``, ``link_width``, ``finger_base_radius``, ``l0``) complete ``d``.
:func:`parametric_parts` at a design's ``d`` equals
:func:`cagegrasp.kinematics.casadi_quantities.symbolic_parts` (tested).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.hand_model import Parts, hand_model, project_parts
from cagegrasp.kinematics.symbolic import SCREW, UNBOUNDED, compose, identity, joint_motion, motion_subspace

#: Design scalars at the end of ``d`` (mm), in this order.
SCALARS = ("half_thickness", "link_width", "finger_base_radius", "l0")
_ROT_DIGITS = 12   #: rotations are part of the structure, rounded to this many decimals


@dataclass(frozen=True)
class Structure:
    """What the symbolic parts depend on besides ``d``: hashable, the cache key.

    ``joints``: finger 0's chain, per joint ``(id, parent id, rotation of its
    placement)``; ``refs``: per collision object ``(role, parent joint,
    rotation of its placement)``; ``q_index``: finger 0's ``(q1, q2)`` indices.
    """

    model_key: tuple
    joints: tuple
    refs: tuple
    q_index: tuple


@dataclass(frozen=True)
class RefSlots:
    """Where one collision object's numbers sit in ``d``: its placement's translation
    (3 entries, metres) and its half sizes along and across (metres)."""

    translation: slice
    half_along: int
    half_across: int


@dataclass(frozen=True)
class DesignLayout:
    """The named layout of the design vector ``d`` (module docstring), the one source of
    every index into it: per joint of :attr:`Structure.joints` its placement's
    translation (metres), per collision object its :class:`RefSlots` by role
    (``link0``.., ``knuckle1``.., ``soft0``..), then the :data:`SCALARS` (mm)."""

    joints: tuple[slice, ...]
    refs: tuple[tuple[str, RefSlots], ...]
    scalars: tuple[tuple[str, int], ...]
    size: int

    def ref(self, role: str) -> RefSlots:
        """The slots of the collision object ``role``."""
        return dict(self.refs)[role]

    def scalar(self, name: str) -> int:
        """The index of the design scalar ``name`` (one of :data:`SCALARS`, mm)."""
        return dict(self.scalars)[name]


@functools.lru_cache(maxsize=64)
def layout(st: Structure) -> DesignLayout:
    """The :class:`DesignLayout` of a structure's design vector."""
    k = 0
    joints = []
    for _ in st.joints:
        joints.append(slice(k, k + 3))
        k += 3
    refs = []
    for role, _, _ in st.refs:
        refs.append((role, RefSlots(slice(k, k + 3), k + 3, k + 4)))
        k += 5
    scalars = tuple((name, k + i) for i, name in enumerate(SCALARS))
    return DesignLayout(tuple(joints), tuple(refs), scalars, k + len(SCALARS))


@dataclass(frozen=True)
class ScalarSymbols:
    """The design scalars as symbols, duck-typing the few :class:`HandDesign` fields used."""

    half_thickness: ca.SX
    link_width: ca.SX
    finger_base_radius: ca.SX
    link_lengths: tuple


@dataclass(frozen=True)
class _Ref:
    role: str
    half_along: ca.SX
    half_across: ca.SX


def _rot(M) -> tuple:
    return tuple(np.round(np.asarray(M.rotation, float), _ROT_DIGITS).ravel().tolist())


def _chain(model, parents_of: set[int]) -> list[int]:
    """The joints on the paths from the universe to ``parents_of``, in id (= tree) order."""
    need = set()
    for j in parents_of:
        while j > 0 and j not in need:
            need.add(j)
            j = model.parents[j]
    return sorted(need)


@functools.lru_cache(maxsize=64)
def structure(design: HandDesign) -> Structure:
    """The :class:`Structure` of a design's hand model (cheap: no symbolic work)."""
    hm = hand_model(design)
    model = hm.model
    chain = _chain(model, {ref.parent_joint for ref in hm.refs})
    mkey = [model.nq]
    for i in chain:
        jm = model.joints[i]
        kind = jm.shortname()
        if kind not in SCREW | UNBOUNDED:  # no sharing: the structure is this model's own
            mkey.append(("model", id(model)))
            axis = ()
        else:
            axis = tuple(np.round(np.concatenate(motion_subspace(model, jm)), _ROT_DIGITS).tolist())
        mkey.append((kind, jm.idx_q, model.parents[i], axis))
    mkey = tuple(mkey)
    joints = tuple((i, model.parents[i], _rot(model.jointPlacements[i])) for i in chain)
    refs = tuple((ref.role, ref.parent_joint, _rot(ref.placement)) for ref in hm.refs)
    return Structure(mkey, joints, refs, tuple(hm.q_index[0]))


@functools.lru_cache(maxsize=64)
def design_vector(design: HandDesign) -> np.ndarray:
    """The numeric ``d`` of a design (module docstring): translations and half sizes in
    metres, then :data:`SCALARS` in mm."""
    hm = hand_model(design)
    st = structure(design)
    lay = layout(st)
    out = np.empty(lay.size)
    for (i, _, _), sl in zip(st.joints, lay.joints):
        out[sl] = np.asarray(hm.model.jointPlacements[i].translation, float)
    for ref in hm.refs:
        slots = lay.ref(ref.role)
        out[slots.translation] = np.asarray(ref.placement.translation, float)
        out[slots.half_along], out[slots.half_across] = ref.half_along, ref.half_across
    scalars = {"half_thickness": design.half_thickness, "link_width": design.link_width,
               "finger_base_radius": design.finger_base_radius, "l0": design.link_lengths[0]}
    for name, i in lay.scalars:
        out[i] = scalars[name]
    out.setflags(write=False)
    return out


def _placement(rot: tuple, t) -> tuple:
    return ca.SX(np.array(rot, float).reshape(3, 3)), t


@functools.lru_cache(maxsize=8)
def _parametric(st: Structure, model_of: HandDesign):
    q = ca.SX.sym("q", 2)
    lay = layout(st)
    d = ca.SX.sym("d", lay.size)
    model = hand_model(model_of).model
    qfull = ca.SX.zeros(model.nq)
    qfull[st.q_index[0]], qfull[st.q_index[1]] = q[0], q[1]
    oMi = {0: identity()}
    for (i, parent, rot), sl in zip(st.joints, lay.joints):
        local = compose(_placement(rot, d[sl]),
                         joint_motion(model, model.joints[i], qfull, model.names[i]))
        oMi[i] = compose(oMi[parent], local)
    placements, refs = [], []
    for role, parent, rot in st.refs:
        slots = lay.ref(role)
        placements.append(compose(oMi[parent], _placement(rot, d[slots.translation])))
        refs.append(_Ref(role, d[slots.half_along], d[slots.half_across]))
    sc = ScalarSymbols(d[lay.scalar("half_thickness")], d[lay.scalar("link_width")],
                       d[lay.scalar("finger_base_radius")], (d[lay.scalar("l0")],))
    return q, d, project_parts(placements, refs), sc


def template_key(design: HandDesign) -> tuple[Structure, HandDesign]:
    """``(structure, representative)``: the key of every per-structure cache.

    The representative is the first design seen with this structure; the
    symbolic work is done on its model (joint types and axes, which the
    structure fixes), never again for another design of the structure.
    """
    st = structure(design)
    return st, _FIRST.setdefault(st, design)


def parametric_parts(design: HandDesign) -> tuple[ca.SX, ca.SX, Parts, ScalarSymbols]:
    """``(q, d, parts, scalars)`` for the structure of ``design`` (cached per structure).

    ``parts`` (mm) and ``scalars`` are SX expressions of ``q = (q1, q2)`` (rad) and
    ``d``; evaluate them at :func:`design_vector` of any design with the same
    :func:`structure`.
    """
    return _parametric(*template_key(design))


_FIRST: dict[Structure, HandDesign] = {}


def clear_cache() -> None:
    """Forget the per-structure symbolic parts (to measure a first call)."""
    _parametric.cache_clear()
    _FIRST.clear()
