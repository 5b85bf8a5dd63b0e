"""The named layouts of the design vector (kinematics/parametric.py), the NLP's ``x`` and ``p``
(optimize/nlp.py) and the co-design NLP's ``y`` (optimize/codesign_nlp.py).

Each named slot is checked against the quantity it names, read from an independent path: the
design's own fields, or its Pinocchio model (URDF -> Pinocchio, metres) through ``hand_model``.
The co-design rows are checked key by key: with each design key of ``V`` perturbed, every row of
the K-range NLP equals the single-range NLP's row at the perturbed design's OWN design vector
(built from its URDF, not from the affine map), the soft half-length rows equal the model's
half lengths and the manufacturing rows equal the constraints worked from the fields by hand.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cagegrasp.design.bounds import VECTOR_KEYS, base_vector, design_at
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.parametric import design_vector, layout, structure, template_key
from cagegrasp.optimize.codesign_nlp import PER_RANGE, V_INDEX, codesign_rows, pack_start
from cagegrasp.optimize.nlp import P_LAYOUT, X_INDEX, X_NAMES, nlp_problem, params, soft_half_lengths

BASE = load_design("maeda2012")


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_design_vector_slots_name_the_model_quantities(name):
    design = load_design(name)
    d = design_vector(design)
    st = structure(design)
    lay = layout(st)
    hm = hand_model(design)
    assert lay.size == d.size
    for (i, _, _), sl in zip(st.joints, lay.joints):
        assert np.array_equal(d[sl], np.asarray(hm.model.jointPlacements[i].translation))
    for ref in hm.refs:
        slots = lay.ref(ref.role)
        assert np.array_equal(d[slots.translation], np.asarray(ref.placement.translation))
        assert d[slots.half_along] == ref.half_along and d[slots.half_across] == ref.half_across
    assert d[lay.scalar("half_thickness")] == design.link_thickness / 2
    assert d[lay.scalar("link_width")] == design.link_width
    assert d[lay.scalar("finger_base_radius")] == design.finger_base_radius
    assert d[lay.scalar("l0")] == design.link_lengths[0]
    # the soft cylinders' half lengths by role (metres) are the model's (mm): 1000x
    for j in range(3):
        assert d[lay.ref(f"soft{j}").half_along] * 1000.0 == pytest.approx(soft_half_lengths(design)[j],
                                                                            rel=1e-15)


def test_param_layout_names_the_entries_params_writes():
    p = params(41.0, 44.0, 0.7, weights=(1, 0, 1, 0), floors=(0.0, 2.5, 0.0, 3.5))
    assert p.size == P_LAYOUT.size
    assert (p[P_LAYOUT.r_min], p[P_LAYOUT.r_max], p[P_LAYOUT.max_strain]) == (41.0, 44.0, 0.7)
    assert (p[P_LAYOUT.weight("side")], p[P_LAYOUT.floor("side")]) == (0.0, 2.5)
    assert (p[P_LAYOUT.weight("fit")], p[P_LAYOUT.floor("fit")]) == (0.0, 3.5)
    assert not p[P_LAYOUT.cuts].any()
    assert [X_NAMES[X_INDEX[n]] for n in PER_RANGE] == list(PER_RANGE)


def _rows_at(v, pose_deg, aux, t, r, max_strain=0.6):
    """(co-design rows, single-range rows at the design's own vector, design) at ``V = v``."""
    design = design_at(BASE, v)
    x1 = np.zeros(len(X_NAMES))
    x1[X_INDEX["q1"]], x1[X_INDEX["q2"]] = np.radians(pose_deg)
    x1[X_INDEX["foam"]], x1[X_INDEX["m"]] = v[V_INDEX["foam"]], t
    for name, value in aux.items():
        x1[X_INDEX[name]] = value
    g, lay = codesign_rows(BASE, 1)
    y = pack_start(v, t, [r], [x1])
    rows = np.asarray(g(y, max_strain)).ravel()
    nlp1, _ = nlp_problem(*template_key(design))
    g1 = ca.Function("g1", [nlp1["x"], nlp1["p"]], [nlp1["g"]])
    ref = np.asarray(g1(x1, np.concatenate([params(r[0], r[1], max_strain), design_vector(design)]))).ravel()
    return rows, ref, design, lay


def test_codesign_rows_follow_each_named_design_key():
    v0 = np.array(base_vector(BASE), float)
    aux = {"u": 60.0, "eta": 40.0, "rho_s": 30.0, "z": 50.0, "phi0": 0.3, "phi1": -0.2, "phi2": 0.1,
           "psi1": 0.4, "psi2": -0.5, "zc1": 10.0, "zc2": 30.0}
    base_rows, _, _, _ = _rows_at(v0, (5.0, 25.0), aux, 1.5, (40.0, 45.0))
    for key in VECTOR_KEYS:
        v = v0.copy()
        v[V_INDEX[key]] += 2.0
        rows, ref, design, lay = _rows_at(v, (5.0, 25.0), aux, 1.5, (40.0, 45.0))
        n1 = lay.n_g1
        # the range's block is the single-range NLP at the perturbed design (1e-9 mm)
        assert np.allclose(rows[:n1], ref, rtol=0, atol=1e-9), key
        # the soft half-length rows hs_j - s_j >= 0, hs_j + s_j >= 0, hs_j the model's (mm)
        hs = soft_half_lengths(design)
        for j in range(3):
            s = ref[lay.soft_s[j]]
            assert rows[n1 + 2 * j] == pytest.approx(hs[j] - s, abs=1e-9), key
            assert rows[n1 + 2 * j + 1] == pytest.approx(hs[j] + s, abs=1e-9), key
        # the manufacturing rows, by hand from the fields
        rho0, l0, th = design.finger_base_radius, design.link_lengths[0], design.link_thickness
        assert rows[n1 + 6] == pytest.approx(rho0 - th, abs=1e-12), key
        assert rows[n1 + 7] == pytest.approx(l0 - th / 2, abs=1e-12), key
        # and the key moves some row: the perturbation reached the rows
        assert np.abs(rows - base_rows).max() > 1e-6, key
