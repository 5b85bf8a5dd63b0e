"""Every numerical tolerance of cagegrasp, named once, with its meaning and its value's reason.

Lengths in mm, angles in degrees unless a name says otherwise. The modules that
use a tolerance import it from here (docs/geometry.md section 12); a literal that
stays in a module says why on its line (``# tol-ok: <reason>``, tests/test_layout.py
checks both). Grouped by topic: the geometry of the reference path, the optimiser,
the exact check, the certification, the physics check, the objects.
"""

from __future__ import annotations

# ------------------------------------------------------------------ geometry
#: Two values of ``gap`` (mm) within this count as equal when ``h_star`` is chosen
#: (docs/geometry.md section 3.1). Far above the rounding error of a gap of a few
#: hundred mm in double precision (~1e-13 mm), far below any length that matters.
TIE_TOL = 1e-9

#: A height or radius (mm) within this of an edge's end still counts as on the
#: edge when a part is cut by ``z = h``, and two corners within it of the same
#: ``r`` are a tie for the tip corner. Same scale argument as :data:`TIE_TOL`:
#: it absorbs the rounding of the forward kinematics, nothing physical.
SECTION_EPS = 1e-9

#: ``safe_div`` of the geometry backends treats a denominator below this as 0
#: (an edge parallel to the plane ``z = h``, parallel lines): a direction
#: component of a unit vector below 1e-12 is rounding, not a slope.
DIV_EPS = 1e-12

#: A knuckle disc counts as cut by ``z = h`` while ``radius^2 - (h - c_z)^2`` is
#: above ``-DISC_EPS_MM2`` (mm^2): the square of a rounding error of ~1e-6 mm.
DISC_EPS_MM2 = 1e-12

#: A part whose lowest point is above ``-PALM_TOL`` (mm) does not pass through the
#: palm plane: a part resting exactly on the palm (``z = 0``, e.g. a vertical link
#: at its base) must not be rejected for the rounding of its kinematics.
PALM_TOL = 1e-9

#: A joint angle (deg) within this of a joint limit is within the limit: a value
#: printed and read back (or converted deg -> rad -> deg) is never rejected.
LIMIT_TOL_DEG = 1e-9

#: Two lengths (mm) within this are equal, and a length below it is zero (a foam
#: core of no thickness, a zero-length direction, a clearance that did not grow):
#: the rounding of lengths of a few hundred mm (~1e-13 mm), nothing physical.
LENGTH_EPS = 1e-9

#: Added to a grid's stop so that ``numpy.arange`` keeps its end point, and taken
#: off a periodic end (120 deg is 0 deg) so that it is dropped; a grid value within
#: it of an end is that end. In the grid's own unit (mm or deg), or times the step
#: where the grid's step varies: a sum of steps rounds by ~1e-13 of the span.
GRID_END_EPS = 1e-9

#: A grid cell's foam thickness (mm) within this of a foam bound is inside it: the
#: cell's value and the bound are the same number after different arithmetic.
BOUND_EPS = 1e-12

# ------------------------------------------------------------------ the optimiser
#: Margins (mm) within this of the design margin are reported *active*. The
#: optimiser's answers agree with the reference to :data:`AGREE`; 1e-4 mm is ten
#: times that, and a hundredth of the smallest length a user states (0.01 mm).
ACTIVE_TOL = 1e-4

#: An NLP solution counts only if its margin and the reference path's margin at
#: the same pose agree within this (mm). IPOPT's tolerance on the rows is ~1e-8;
#: 1e-5 mm leaves room for the smooth rows' conservatism (STRICT) and the fit
#: sphere's sampling on the reference path.
AGREE = 1e-5

#: Solutions within this (mm) of the best ``m`` are equally optimal and go to the
#: tie-break. Below :data:`AGREE`, so a tie is never decided by evaluation noise.
TIE = 1e-6

#: How much (mm) a margin fixed in one stage of the tie-break may give up in a
#: later stage: small enough to be invisible in any reported figure (3 decimals),
#: large enough for IPOPT to keep the fixed rows feasible.
LEX_SLACK = 1e-7

#: A margin whose share of the constraint multipliers exceeds this blocks ``m``
#: and is fixed in the next stage of the tie-break (a relative threshold: the
#: shares sum to 1; IPOPT's multipliers of inactive rows are ~1e-9).
SHARE_TOL = 1e-6

#: A row or bound with a multiplier above this is strongly active: it pins the
#: pose in the test whether a later stage can still move it. Same scale as
#: :data:`SHARE_TOL`.
PIN_LAM = 1e-6

#: A later tie-break stage that could gain less than this (mm, to second order)
#: is skipped: half the optimiser's default 0.01 mm tolerance, the gain worth
#: spending :data:`LEX_SLACK` of the fixed margins for.
SKIP_TOL = 5e-3

#: The NLP's peak point of ``L`` is above every other candidate point by at least
#: this (mm), so ``h_star`` cannot jump to another point between the NLP and the
#: reference; it costs at most ``sqrt(3) STRICT / 2`` ~ 9e-6 mm of margin.
STRICT = 1e-5

#: In the regions where the fingertip's upper corner is nearest the axis the NLP
#: asks ``beta2 >= BETA_EPS`` (rad): ``beta2 = 0`` is a tie that goes to the lower
#: corner (docs/geometry.md section 3.1); 1e-7 rad moves a corner by ~1e-5 mm.
BETA_EPS = 1e-7

#: Default certified suboptimality (mm) of ``select_pose``'s fast path: the
#: returned margin is within this of the optimum, or the exact path answers.
SELECT_TOL = 0.01

#: A solution IPOPT calls successful counts only if its rows and bounds hold within
#: this (mm, or the row's unit): a thousand times IPOPT's ``constr_viol_tol``
#: (1e-9), far below the 0.001 mm any figure prints.
ROW_VIOL = 1e-6

#: A design key within this fraction of its range (at least 1 unit) of a bound is
#: reported at that bound: an interior-point solution ends a rounding-sized distance
#: inside an active bound, and a millionth of the range is invisible in the report.
AT_BOUND_REL = 1e-6

#: The parametric design vector is affine in the design keys when a test point's
#: prediction agrees to this, relative to the vector's largest entry: some thousands
#: of float steps (2.2e-16 each), so rounding passes and any nonlinearity does not.
AFFINE_REL = 1e-12

#: Margins (mm) compared for the lexicographic order are rounded to this: the
#: tie-break's :data:`TIE`, so two solutions equal to within noise share a key.
LEX_KEY_MM = TIE

#: A singular value below this fraction of the largest one is zero (the rank of an
#: active-row Jacobian, a nearly singular one counts as singular): far above the
#: ~1e-16 relative rounding of an SVD.
RANK_REL = 1e-9

#: Jacobian entries below this (mm per unit of the variable) are zero: the rounding
#: of a derivative that vanishes, not a dependence of the row on the variable.
JAC_ZERO = 1e-12

#: A reduced Hessian counts as positive definite when its smallest eigenvalue is
#: above this (mm per unit^2): the second-order test of a later tie-break stage;
#: same scale argument as :data:`RANK_REL`.
CURVATURE_MIN = 1e-9

# ------------------------------------------------------------------ the exact check
#: Default error bound (mm) of the exact check of the hand: a quarter millimetre
#: resolves the conservatism of (25), typically several mm, in about a second.
EXACT_TOLERANCE = 0.25

#: Default error bound (mm) of the exact check of the three disc robots (2-D:
#: grids are cheap, so the default is finer).
EXACT_TOLERANCE_2D = 0.1

#: The smallest error bound (mm) the exact check accepts: the fine nodes grow as
#: the tolerance to the power -3 (3-D) and are capped (``MAX_FINE_NODES``), so a
#: much finer request could not be met anyway.
EXACT_TOLERANCE_MIN = 0.01

#: Allowance (mm) for the rounding of a distance-field value, added to the exact
#: check's error bounds: a float32 value of a few hundred mm rounds by ~2e-5 mm per
#: operation, 2e-3 mm covers a chain of them with a wide margin; float64 ~1e-13.
#: Keyed by the dtype's name (``numpy.dtype(x).name``: the foundation imports no numpy).
FP_SLACK = {"float32": 2e-3, "float64": 1e-9}

#: Bisection width (mm) of the escape threshold's brackets: well below the
#: smallest tolerance (:data:`EXACT_TOLERANCE_MIN`), so it never limits a bound.
BISECT_EPS = 2e-3

#: The fine spacing is chosen so that each bound reaches this fraction of the
#: tolerance: the 5% left absorbs :data:`FP_SLACK` and the bisection width.
SAFETY = 0.95

#: A ratio of lengths (a spacing over a spacing, a fine index over the
#: subdivision) within this of an integer is that integer when it is rounded to a
#: node count or a grid index: the float error of such a ratio is ~1e-15, and a
#: ratio that is an integer on paper must not gain a node (or lose one).
INDEX_ROUND = 1e-9

#: Relative: an error bound within ``tolerance * (1 + BOUND_RTOL)`` meets the
#: tolerance (the bound and the tolerance are computed by different float
#: expressions of the same spacing; a real miss is percents, not 1e-6).
BOUND_RTOL = 1e-6

#: mm: the escape threshold's bracket starts this far above the anchor's own
#: weight, so the anchor is not connected at the bracket's open end; far below
#: :data:`BISECT_EPS`, so it never widens a bound.
ANCHOR_ABOVE = 1e-6

#: mm: with one grid (no neck box) the upper end of ``E``'s bracket is this far
#: above its bound ``e* + b + FP_SLACK``: the bracket is half-open, and 1e-4 mm is
#: well inside the 5 % of the tolerance that :data:`SAFETY` leaves.
OPEN_END = 1e-4

# ------------------------------------------------------------------ certification
#: mm: the finest tolerance the certification's one automatic tightening goes to
#: (an undecided verdict at EXACT_TOLERANCE is checked once more at
#: max(CERTIFY_FLOOR, tolerance / 2.5)); 0.1 mm keeps the check near a second.
CERTIFY_FLOOR = 0.1
#: mm: an exact-check witness becomes a cut only if its clearance beats the smooth
#: sound row by this much (else the failure is the check's resolution, not a pocket
#: the row misses, and a cut would repeat the row).
CUT_MIN = 1e-3

# ------------------------------------------------------------------ the physics check
#: The grasp test holds a ball in a direction while its displacement from its rest
#: position stays within this (mm): above the sag of a held ball under 1.5 g (the
#: gravity plus the shake's peak; hundredths of a mm at the bundled designs), below
#: the free room of a caged ball that the foam does not hold (several mm; it falls
#: through its pocket). docs/simulation.md section 5.
HOLD_TOLERANCE_MM = 5.0

#: The grasp test's fingers reach the pose when every joint is within this of its
#: target at rest (deg): the position servos (500 N m/rad, 10 N m) yield up to
#: about 0.7 deg under the foam's forces on balls that fit; a ball that does not fit
#: stops them degrees short. docs/simulation.md sections 5 and 7.
POSE_TOLERANCE_DEG = 1.0

#: Default width (mm) of the caging test's bisection's final bracket (``simulate
#: --bisect``): a tenth of a millimetre, far below the ball sizes the test tells
#: apart, at about log2(range / 0.1) simulations.
BISECT_TOLERANCE_MM = 0.1

#: The bisection stops at a bracket of this fraction of the radius (a few float
#: steps above 2.2e-16): a smaller tolerance is refused, never an endless loop.
BISECT_FLOOR = 1e-9

# ------------------------------------------------------------------ objects
#: Subtracted (mm) from every distance coal reports between an object and a rigid part
#: (docs/objects.md section 3): GJK stops within its own tolerance (1e-6 of the shapes'
#: scale, a few 1e-6 mm for a hand of 100 mm), so a reported clearance could exceed the
#: true one by that much; 1e-4 mm makes the clearance a lower bound with a wide margin
#: and is far below any length that matters for a grasp.
COAL_DISTANCE_TOL = 1e-4

#: A vertex (mm) within this of a cut height belongs to both slabs of a bundled solid
#: of revolution (its ring of vertices is shared): the rounding of ``cos``/``sin`` of
#: the revolved profile (~1e-13 mm), with a wide margin.
SLAB_EPS = 1e-6

#: A mesh volume (mm^3) below this is zero: a flat mesh.
MIN_VOLUME_MM3 = 1e-9

#: A mesh face whose doubled area is below this times the squared largest coordinate
#: (at least 1 mm^2) is degenerate and has no normal: the cross product's rounding.
DEGENERATE_FACE_REL = 1e-12

#: The linear programme's optimality tolerance (mm), taken as the error bound of a
#: convex mesh's inscribed radius: ten times HiGHS's default primal and dual
#: feasibility tolerances (1e-7).
LP_BOUND = 1e-6

#: Default target error bound (mm) of the branch and bound on a non-convex mesh: a
#: twentieth of a millimetre, below any size a user states to 0.1 mm.
GRID_TOLERANCE = 0.05

#: An object's room (mm) along an axis inside its sphere (the slack of a box's or
#: cylinder's half side) below this is none, and a certain sphere's radius is floored
#: to it: a nanometre, far below any size a user states (0.01 mm).
ROOM_EPS = 1e-6

#: A box's contact point lies on a face plane (for its corner, edge or face label)
#: within this fraction of the box's largest half side plus :data:`ROOM_EPS`: a label
#: in the report only, generous beside coal's own tolerance (~1e-6 of the scale).
FEATURE_REL = 1e-3

#: The axis-aligned bounds of a meshed primitive are padded by this fraction of their
#: largest coordinate: the mesh is inscribed in the primitive, so its box may be a
#: little smaller than the primitive's.
MESH_BOUNDS_PAD = 1e-3

#: A clearance (mm) at or below this is a contact on the closing path
#: (kinematics/placement.py): the steps ``c / (2 V)`` shrink with the clearance ``c``,
#: so a floor ends the walk in a bounded number of steps; 0.05 mm is a contact for a grasp.
CLOSING_MIN = 0.05

# ------------------------------------------------------------------ select_pose / fast path
#: The on-axis certificate's regula falsi (:func:`~cagegrasp.kinematics.soft_sound.axis_certificate`,
#: and its compiled copy in :mod:`cagegrasp.optimize.pose_function`) takes a secant step only
#: where ``|d_a - d_b|`` differs by more than this (mm) across the bracket, else it
#: bisects: a guard against dividing by an underflowed difference, not a length; any
#: value far below the distances' rounding (~1e-13 mm) gives the same steps.
FALSI_DEN_EPS = 1e-300

#: Two neighbouring table nodes whose optima have the same mode and poses within this
#: (deg, each angle) are one branch: a refined node between them is continued from the
#: left one only (:meth:`cagegrasp.optimize.select.Selector._continue`). A fiftieth of a
#: degree is far below the table's node spacing in pose and far above IPOPT's noise.
SELECT_SAME_BRANCH_DEG = 0.02
