"""Export the hand as URDF (and, for a pose, an SRDF sidecar) for other tools.

The URDF is :func:`cagegrasp.kinematics.urdf.hand_urdf`, unchanged: per link a
box (visual and collision), per joint a knuckle cylinder, per link a separate
soft-part cylinder named ``f{i}_link{k}_soft``, joint limits from the design;
metres and radians. A URDF describes a robot, not a configuration, so a pose is
written beside it, never baked into the kinematics:

* a comment at the top of the URDF states the design, the foam and the pose;
* ``<stem>.srdf`` next to the URDF holds the group ``hand`` (the six joints)
  and the group state ``grasp`` with every finger at ``(q1, q2)`` in radians,
  the form MoveIt and Pinocchio (``pinocchio.loadReferenceConfigurations``)
  read named configurations from.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.quantities import pose_quantities, validate_foam
from cagegrasp.kinematics.urdf import JOINT_ROLES, N_FINGERS, hand_urdf
from cagegrasp.units import deg_to_rad

GROUP, STATE = "hand", "grasp"


@dataclass(frozen=True)
class Export:
    """What :func:`export_urdf` wrote: the URDF, the SRDF (or None), the foam (mm), the pose (deg)."""

    urdf: Path
    srdf: Path | None
    foam: float
    pose: tuple[float, float] | None


def joint_names() -> list[str]:
    """The hand's revolute joints, ``f{i}_q{k}``, in URDF order."""
    return list(JOINT_ROLES)


def adjacent_links() -> list[tuple[str, str]]:
    """The link pairs joined by a joint: the palm and each base link, consecutive links, the tip.

    These always touch: a knuckle overlaps the link below it, each soft part
    overlaps its own cuboid (in the same link) and the cuboids, knuckles and soft
    parts of the neighbouring links, and the base links stand on the palm. Every
    other pair is clear at some pose, so only these are disabled.
    """
    pairs = []
    for i in range(N_FINGERS):
        pairs += [("palm", f"f{i}_link0"), (f"f{i}_link0", f"f{i}_link1"),
                  (f"f{i}_link1", f"f{i}_link2"), (f"f{i}_link2", f"f{i}_fingertip")]
    return pairs


def srdf(design: HandDesign, q1_deg: float, q2_deg: float) -> str:
    """An SRDF: the group ``hand``, its state ``grasp`` at ``(q1, q2)`` (deg in, rad out) and
    ``disable_collisions`` for the pairs that always touch (:func:`adjacent_links`), so that
    MoveIt-style checkers do not report a self-collision at every pose."""
    joints = "".join(f'    <joint name="{j}"/>\n' for j in joint_names())
    values = {1: deg_to_rad(q1_deg), 2: deg_to_rad(q2_deg)}
    state = "".join(f'    <joint name="{j}" value="{values[int(j[-1])]:.17g}"/>\n'
                    for j in joint_names())
    disabled = "".join(f'  <disable_collisions link1="{a}" link2="{b}" reason="Adjacent"/>\n'
                       for a, b in adjacent_links())
    return (f'<?xml version="1.0"?>\n<!-- cagegrasp: grasp pose q1 = {q1_deg:g} deg, '
            f'q2 = {q2_deg:g} deg of design {design.name} (radians below) -->\n'
            f'<robot name="{design.name}">\n  <group name="{GROUP}">\n{joints}  </group>\n'
            f'  <group_state name="{STATE}" group="{GROUP}">\n{state}  </group_state>\n'
            f'{disabled}</robot>\n')


def export_urdf(design: HandDesign, out: str | Path, *, foam: float | None = None,
                q1: float | None = None, q2: float | None = None) -> Export:
    """Write the hand's URDF to ``out`` and, with a pose, the SRDF beside it.

    Args:
        design: the hand.
        out: the URDF path (``.urdf``); its folder must exist.
        foam: foam thickness (mm; default the design's), sets the soft cylinders.
        q1, q2: the pose (deg), both or neither; validated against the joint
            limits and the collision checks.

    Raises:
        InvalidParameterError: a bad path, foam, or only one of q1 and q2.
        PoseOutOfLimitsError, CollisionError: a pose the hand cannot take.
    """
    out = Path(out)
    if out.suffix.lower() != ".urdf":
        raise InvalidParameterError("out", str(out), "must end in .urdf")
    if not out.parent.is_dir():
        raise InvalidParameterError("out", str(out), f"folder {out.parent} does not exist")
    f = validate_foam(design, foam)
    if (q1 is None) != (q2 is None):
        raise InvalidParameterError("q1/q2", (q1, q2), "give both joint angles or neither")
    pose = None
    if q1 is not None:
        q = pose_quantities(design, q1, q2, f)
        pose = (q.q1, q.q2)
    head = (f"<!-- cagegrasp export-urdf: design {design.name}, foam {f:g} mm (soft cylinders "
            f"f*_link*_soft of radius {design.soft_radius(f):g} mm); metres and radians; ")
    head += ("joints at zero here, grasp pose q1 = %g deg, q2 = %g deg in %s -->"
             % (pose[0], pose[1], out.with_suffix(".srdf").name) if pose else "no pose given -->")
    text = hand_urdf(design, f)
    first, rest = text.split("\n", 1)
    out.write_text(f"{first}\n{head}\n{rest}")
    side = None
    if pose:
        side = out.with_suffix(".srdf")
        side.write_text(srdf(design, *pose))
    return Export(out, side, f, pose)
