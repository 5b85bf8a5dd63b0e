"""A validated optimisation request (mm, deg): the design, the object range, the foam bounds."""

from __future__ import annotations

from dataclasses import dataclass

from cagegrasp.design.conditions import DEFAULT_CONDITION
from cagegrasp.design.hand import HandDesign, check_finite, check_foam, check_max_strain
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.quantities import check_condition, validate_range


@dataclass(frozen=True)
class Request:
    """What to optimise, validated on construction.

    Attributes:
        design: the hand.
        r_min, r_max: the object radius range (mm), ``0 < r_min <= r_max``.
        foam_bounds: the foam thicknesses allowed (mm), inside the design's
            ``foam_bounds``; equal ends fix the foam (grasp pose selection).
        max_strain: compressible fraction of the foam, in (0, 1].
        condition: the soft condition maximised: ``"sound"`` (``soft_sound``) or
            ``"paper"`` ((24) at ``h_star``).
        cuts: the exact check's witnesses turned into rows
            (:class:`~cagegrasp.kinematics.soft_sound.Cut`; sound condition only).
    """

    design: HandDesign
    r_min: float
    r_max: float
    foam_bounds: tuple[float, float]
    max_strain: float
    condition: str = DEFAULT_CONDITION
    cuts: tuple = ()

    @property
    def foam_fixed(self) -> bool:
        return self.foam_bounds[0] == self.foam_bounds[1]


def make_request(design: HandDesign, radius: float | None = None, r_min: float | None = None,
                 r_max: float | None = None, foam: float | None = None,
                 foam_bounds: tuple[float, float] | None = None, max_strain: float | None = None,
                 condition: str = DEFAULT_CONDITION) -> Request:
    """Validate the inputs (raising :class:`InvalidParameterError`) into a :class:`Request`.

    ``foam`` fixes the foam; ``foam_bounds`` narrows the range it may take;
    neither: the design's ``foam_bounds``. Both may not be given.
    """
    lo, hi = validate_range(radius, r_min, r_max)
    dlo, dhi = design.foam_bounds
    allowed = f"must lie within the design's foam_bounds [{dlo:g}, {dhi:g}] mm"
    if foam is not None and foam_bounds is not None:
        raise InvalidParameterError("foam", foam, "give either foam or foam_bounds, not both")
    if foam is not None:
        f = check_foam("foam", foam, design.foam_bounds)
        fb = (f, f)
    elif foam_bounds is not None:
        if len(foam_bounds) != 2:
            raise InvalidParameterError("foam_bounds", foam_bounds, "must be two values MIN MAX (mm)")
        fb = (check_finite("foam_bounds[0]", foam_bounds[0]), check_finite("foam_bounds[1]", foam_bounds[1]))
        if fb[0] > fb[1]:
            raise InvalidParameterError("foam_bounds", list(fb), "MIN must not exceed MAX")
        if fb[0] < dlo or fb[1] > dhi:
            raise InvalidParameterError("foam_bounds", list(fb), allowed)
    else:
        fb = (dlo, dhi)
    ms = design.max_strain if max_strain is None else check_max_strain(max_strain)
    return Request(design, lo, hi, fb, ms, check_condition(condition))
