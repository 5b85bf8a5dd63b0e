"""Validation at the library's entry points: real numbers, designs, physical bounds, design files."""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest
import tomli_w

from cagegrasp.design.hand import HandDesign, load_design
from cagegrasp.design.scalars import MAX_LENGTH_MM, finite, real
from cagegrasp.design.validate import as_design, entry, hand_size, max_object_radius
from cagegrasp.exceptions import InvalidParameterError, UnknownDesignError
from cagegrasp.kinematics.exact import exact_grasp_range, exact_grasp_range_2d
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize.optimizer import optimize
from cagegrasp.optimize.select import select_pose


@pytest.mark.parametrize("value, expected", [
    (3, 3.0), (2.5, 2.5), (np.float32(1.5), 1.5), (np.int64(7), 7.0), (np.float64(-2.0), -2.0),
    (np.array(4.0), 4.0), (Fraction(1, 4), 0.25), (float("nan"), None), (math.inf, math.inf),
])
def test_real_accepts_python_and_numpy_real_scalars(value, expected):
    x = real("x", value)
    assert isinstance(x, float)
    assert math.isnan(x) if expected is None else x == expected


@pytest.mark.parametrize("value, type_name", [
    ("42.5", "str"), (b"1", "bytes"), (True, "bool"), (np.bool_(False), "bool"), (None, "NoneType"),
    (1 + 2j, "complex"), ([1.0], "list"), (Decimal("1.5"), "Decimal"), (np.array([1.0, 2.0]), "ndarray"),
])
def test_real_rejects_everything_else_naming_the_field_and_the_type(value, type_name):
    with pytest.raises(InvalidParameterError) as err:
        real("radius", value)
    assert err.value.field == "radius" and type_name in str(err.value)


def test_finite():
    assert finite("q1", -3) == -3.0
    for v in (math.nan, math.inf, -math.inf):
        with pytest.raises(InvalidParameterError, match="finite"):
            finite("q1", v)


@pytest.fixture(scope="module")
def maeda():
    return load_design("maeda2012")


def test_hand_size_by_hand(maeda):
    # maeda2012: rho0 72.746 + links 40 + 45 + 35 + thickness 36 + foam up to 40 = 268.746 mm
    # (more than the palm plate's 100 mm)
    assert hand_size(maeda) == pytest.approx(268.746, abs=1e-9)
    assert max_object_radius(maeda) == pytest.approx(2687.46, abs=1e-9)


def test_designs_by_object_name_or_path(maeda, tmp_path):
    path = tmp_path / "m.toml"
    maeda.save(path)
    assert as_design(maeda) is maeda
    assert as_design("maeda2012") == maeda
    assert as_design(path) == maeda and as_design(str(path)) == maeda
    for bad, name in ((None, "NoneType"), (3, "int"), (maeda.to_dict(), "dict"), (b"maeda2012", "bytes")):
        with pytest.raises(InvalidParameterError) as err:
            as_design(bad)
        assert err.value.field == "design" and name in str(err.value)
    with pytest.raises(UnknownDesignError):
        as_design("no_such_design")


@pytest.mark.parametrize("bad", [None, 3, 4.5, ["maeda2012"]])
def test_load_design_rejects_non_paths(bad):
    with pytest.raises(InvalidParameterError) as err:
        load_design(bad)
    assert err.value.field == "design" and type(bad).__name__ in str(err.value)


@pytest.mark.parametrize("name", ["a\x00b", "x" * 5000])
def test_load_design_odd_names_are_unknown_designs(name):
    with pytest.raises(UnknownDesignError):
        load_design(name)


def test_select_pose_takes_a_bundled_name(maeda):
    by_name = select_pose("maeda2012", radius=42)
    by_object = select_pose(maeda, radius=42)
    assert (by_name.q1, by_name.q2, by_name.margin) == (by_object.q1, by_object.q2, by_object.margin)
    # numpy scalars are real numbers
    assert select_pose(maeda, radius=np.float64(42.0)).margin == by_object.margin


@pytest.mark.parametrize("call, field, type_name", [
    (lambda d: select_pose(d, radius="42.5"), "radius", "str"),
    (lambda d: select_pose(d, radius=True), "radius", "bool"),
    (lambda d: select_pose(d, radius=42.0, tol=True), "tol", "bool"),
    (lambda d: select_pose(d, radius=42.0, foam="27"), "foam", "str"),
    (lambda d: optimize(d, r_min="40", r_max=45.0), "r_min", "str"),
    (lambda d: optimize(d, radius=42.0, foam_bounds=5.0), "foam_bounds", "float"),
    (lambda d: optimize(d, radius=42.0, foam_bounds=("0", 10.0)), "foam_bounds[0]", "str"),
    (lambda d: optimize(d, radius=42.0, max_strain=None or "0.5"), "max_strain", "str"),
    (lambda d: check_pose(d, "0", 30.0, radius=42.0), "q1", "str"),
    (lambda d: check_pose(d, 0.0, [30.0], radius=42.0), "q2", "list"),
    (lambda d: exact_grasp_range(d, 0.0, 30.0, tolerance=True), "tolerance", "bool"),
    (lambda d: exact_grasp_range(d, 0.0, 30.0, tolerance=None), "tolerance", "NoneType"),
    (lambda d: exact_grasp_range(d, 0.0, 30.0, foam=b"1"), "foam", "bytes"),
    (lambda d: exact_grasp_range_2d(d, 0.1), "system", "HandDesign"),
    (lambda d: select_pose(3, radius=42.0), "design", "int"),
    (lambda d: optimize(None, radius=42.0), "design", "NoneType"),
    (lambda d: check_pose(d.to_dict(), 0.0, 30.0, radius=42.0), "design", "dict"),
])
def test_entry_points_name_the_argument_and_the_type(maeda, call, field, type_name):
    with pytest.raises(InvalidParameterError) as err:
        call(maeda)
    assert err.value.field == field and type_name in str(err.value)


def test_object_radius_bound(maeda):
    limit = 2687.46  # 10 x 268.746 mm (test_hand_size_by_hand)
    assert check_pose(maeda, 0.0, 30.0, radius=limit).holds is False  # a valid, failing radius
    for call in (lambda r: check_pose(maeda, 0.0, 30.0, radius=r),
                 lambda r: optimize(maeda, radius=r),
                 lambda r: select_pose(maeda, radius=r),
                 lambda r: optimize(maeda, r_min=40.0, r_max=r)):
        for r in (limit * 1.001, 1e308):
            with pytest.raises(InvalidParameterError) as err:
                call(r)
            assert err.value.field in ("radius", "r_max") and "2687.46" in str(err.value)


def test_entry_returns_floats_in_order(maeda):
    d, a, b, c = entry("maeda2012", radius=np.float32(40.0), foam=None, foam_bounds=np.array([0, 10]))
    assert d == maeda and a == 40.0 and type(a) is float and b is None and c == (0.0, 10.0)


# ----------------------------------------------------------------- design files
def _file(tmp_path, maeda, key, text) -> str:
    """maeda2012's design file with ``key = text`` (raw TOML) in place of its value."""
    others = {k: v for k, v in maeda.to_dict().items() if k != key}
    path = tmp_path / "d.toml"
    path.write_text(tomli_w.dumps(others) + f"{key} = {text}\n")
    return str(path)


@pytest.mark.parametrize("key, text, fragment", [
    ("link_thickness", '"36"', "str"),
    ("link_width", "1e308", "at most 1e+06"),
    ("link_width", "inf", "finite"),
    ("palm_thickness", "true", "bool"),
    ("foam", "1979-05-27", "date"),
    ("link_lengths", '[40.0, "45", 35.0]', "str"),
    ("link_lengths", "[40.0, [45.0], 35.0]", "list"),
    ("q1_limits", '"-20, 60"', "pair"),
    ("foam_bounds", "[0.0, 1e308]", "within"),
    ("max_strain", "{ a = 1 }", "dict"),
    ("name", "5", "non-empty string"),
])
def test_design_file_values_of_the_wrong_type_or_size_name_the_key(tmp_path, maeda, key, text, fragment):
    with pytest.raises(InvalidParameterError) as err:
        load_design(_file(tmp_path, maeda, key, text))
    assert err.value.field.split("[")[0] == key and fragment in str(err.value)


def test_design_file_not_utf8_or_unreadable(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes('name = "Maeda à Yokohama"\n'.encode("latin-1"))
    with pytest.raises(InvalidParameterError) as err:
        load_design(bad)
    assert err.value.field == "design file" and "not UTF-8" in str(err.value)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(UnknownDesignError):  # not a file
        load_design(folder)


def test_lengths_bound_in_the_dataclass(maeda):
    with pytest.raises(InvalidParameterError) as err:
        maeda.replace(link_width=MAX_LENGTH_MM * 1.5)
    assert err.value.field == "link_width"
    assert maeda.replace(palm_plate_radius=1e5).palm_plate_radius == 1e5  # large but valid
    with pytest.raises(InvalidParameterError):
        HandDesign.from_dict({**maeda.to_dict(), "finger_base_radius": "72.746"})
