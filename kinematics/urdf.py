"""URDF of the symmetric three-fingered hand, generated from a :class:`HandDesign`.

A :class:`HandDesign` is in millimetres and degrees, the URDF (and so every
Pinocchio model) in metres and radians; the conversion uses
:mod:`cagegrasp.units`, the one place that defines it.

Structure (docs/geometry.md section 1), for finger ``i`` at azimuth
``phi_i = 2 pi i / 3``::

    palm --(fixed f{i}_base: at rho0 e_r, rotated by Rz(phi_i))--> f{i}_link0
         --(revolute f{i}_q1: at (0, 0, l0), axis -y)--> f{i}_link1
         --(revolute f{i}_q2: at (0, 0, l1), axis -y)--> f{i}_link2
         --(fixed f{i}_tip:   at (0, 0, l2))--> f{i}_fingertip

In a finger's frame ``x = e_r``, ``y = e_t`` and ``z = e_z``. A positive angle
about ``-y`` turns the link axis ``+z`` towards ``-x``, the hand axis, so a
positive joint angle closes the hand, as the inclination ``beta`` of the
geometry page. Collision geometry, per link: a box ``f{i}_link{k}``
(thickness x width x length, centred on the link axis), per joint a knuckle
cylinder ``f{i}_knuckle{k}`` coaxial with the joint, and per link the soft part
``f{i}_link{k}_soft``, a cylinder of radius ``thickness/2 + foam`` coaxial with
the link axis. The palm is a cylinder ``palm_plate`` below ``z = 0``.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from cagegrasp.design.hand import HandDesign
from cagegrasp.units import DEG, MM

N_FINGERS = 3
JOINT_EFFORT_NM = 10.0  #: each finger joint's effort limit (N m), the URDF's ``<limit effort>``


def joint_name(finger: int, k: int) -> str:
    """The URDF name of finger ``finger``'s joint ``k`` (1: the base joint, 2: the distal one)."""
    return f"f{finger}_q{k}"


#: ``(finger, k)`` of every finger joint, in the URDF's order, by its name.
JOINT_ROLES = {joint_name(i, k): (i, k) for i in range(N_FINGERS) for k in (1, 2)}


def finger_azimuth(i: int) -> float:
    """Azimuth ``phi_i = 2 pi i / 3`` of finger ``i`` (rad)."""
    return 2.0 * math.pi * i / N_FINGERS


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> str:
    return ('<origin xyz="%.17g %.17g %.17g" rpy="%.17g %.17g %.17g"/>' % (*xyz, *rpy))


def _inertial(mass_kg: float, box_m: tuple[float, float, float]) -> str:
    a, b, c = box_m
    ixx = mass_kg * (b * b + c * c) / 12.0
    iyy = mass_kg * (a * a + c * c) / 12.0
    izz = mass_kg * (a * a + b * b) / 12.0
    return (f'<inertial><mass value="{mass_kg:.6g}"/>'
            f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/>'
            '</inertial>')


def _geometry(tag: str, name: str, shape: str, origin: str, material: str | None = None) -> str:
    mat = f'<material name="{material}"/>' if material else ""
    return f'<{tag} name="{name}">{origin}<geometry>{shape}</geometry>{mat}</{tag}>'


def hand_urdf(design: HandDesign, foam: float | None = None, *, visuals: bool = True) -> str:
    """The URDF (metres, radians) of ``design`` with the given foam thickness (mm).

    Args:
        design: the hand.
        foam: foam thickness in mm (default: ``design.foam``); sets the soft cylinders.
        visuals: also write visual elements (the collision elements are always written).

    Returns:
        The URDF document as a string.
    """
    foam_mm = design.foam if foam is None else float(foam)
    th, w = design.link_thickness * MM, design.link_width * MM
    rho0 = design.finger_base_radius * MM
    lengths = [length * MM for length in design.link_lengths]
    r_soft = design.soft_radius(foam_mm) * MM
    q_limits = [design.q1_limits, design.q2_limits]

    out = ['<?xml version="1.0"?>', f'<robot name={quoteattr(design.name)}>',
           '<material name="rigid"><color rgba="0.35 0.38 0.45 1"/></material>',
           '<material name="foam"><color rgba="0.95 0.75 0.3 0.45"/></material>']
    palm_r, palm_t = design.palm_plate_radius * MM, design.palm_thickness * MM
    palm_shape = f'<cylinder radius="{palm_r:.17g}" length="{palm_t:.17g}"/>'
    palm_origin = _origin((0.0, 0.0, -0.5 * palm_t))
    out.append('<link name="palm">' + _inertial(0.5, (2 * palm_r, 2 * palm_r, palm_t))
               + _geometry("collision", "palm_plate", palm_shape, palm_origin)
               + (_geometry("visual", "palm_plate", palm_shape, palm_origin, "rigid") if visuals else "")
               + '</link>')
    for i in range(N_FINGERS):
        phi = finger_azimuth(i)
        for k, length in enumerate(lengths):
            name = f"f{i}_link{k}"
            box = f'<box size="{th:.17g} {w:.17g} {length:.17g}"/>'
            mid = _origin((0.0, 0.0, 0.5 * length))
            soft = f'<cylinder radius="{r_soft:.17g}" length="{length:.17g}"/>'
            parts = [_geometry("collision", name, box, mid),
                     _geometry("collision", f"{name}_soft", soft, mid)]
            if visuals:
                parts += [_geometry("visual", name, box, mid, "rigid"),
                          _geometry("visual", f"{name}_soft", soft, mid, "foam")]
            if k >= 1:  # the knuckle of joint k sits at the origin of link k
                knuckle = f'<cylinder radius="{0.5 * th:.17g}" length="{w:.17g}"/>'
                axis_y = _origin(rpy=(0.5 * math.pi, 0.0, 0.0))
                parts.append(_geometry("collision", f"f{i}_knuckle{k}", knuckle, axis_y))
                if visuals:
                    parts.append(_geometry("visual", f"f{i}_knuckle{k}", knuckle, axis_y, "rigid"))
            out.append(f'<link name="{name}">' + _inertial(0.05, (th, w, length))
                       + "".join(parts) + '</link>')
        out.append(f'<link name="f{i}_fingertip"/>')
        out.append(f'<joint name="f{i}_base" type="fixed"><parent link="palm"/>'
                   f'<child link="f{i}_link0"/>'
                   + _origin((rho0 * math.cos(phi), rho0 * math.sin(phi), 0.0), (0.0, 0.0, phi))
                   + '</joint>')
        for k in (1, 2):
            lo, hi = q_limits[k - 1]
            out.append(f'<joint name="{joint_name(i, k)}" type="revolute"><parent link="f{i}_link{k - 1}"/>'
                       f'<child link="f{i}_link{k}"/>' + _origin((0.0, 0.0, lengths[k - 1]))
                       + '<axis xyz="0 -1 0"/>'
                       f'<limit lower="{lo * DEG:.17g}" upper="{hi * DEG:.17g}" effort="{JOINT_EFFORT_NM:g}" '
                       'velocity="5"/></joint>')
        out.append(f'<joint name="f{i}_tip" type="fixed"><parent link="f{i}_link2"/>'
                   f'<child link="f{i}_fingertip"/>' + _origin((0.0, 0.0, lengths[2])) + '</joint>')
    out.append('</robot>')
    return "\n".join(out) + "\n"
