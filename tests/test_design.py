"""HandDesign, design files and their validation (docs/geometry.md sections 1, 2, 8)."""

import math

import pytest

from cagegrasp.design.hand import DESIGN_KEYS, HandDesign, bundled_designs, load_design
from cagegrasp.exceptions import (
    InvalidParameterError,
    MissingKeyError,
    UnknownDesignError,
    UnknownKeyError,
)


def maeda_dict():
    return load_design("maeda2012").to_dict()


def test_bundled_designs_load_and_match_section_7():
    names = set(bundled_designs())
    assert {"maeda2012", "compact_gripper"} <= names
    d = load_design("maeda2012")
    # docs/geometry.md section 7, figure by figure
    assert d.finger_base_radius == pytest.approx(126 / math.sqrt(3), abs=1e-3)
    assert d.link_lengths == (40.0, 45.0, 35.0)
    assert (d.link_thickness, d.link_width, d.foam, d.max_strain) == (36.0, 36.0, 27.0, 0.8)
    assert d.q1_limits == (-20.0, 60.0) and d.q2_limits == (0.0, 60.0)
    assert d.foam_bounds == (0.0, 40.0)
    assert d.soft_radius() == 45.0  # a = 18 + 27 for a vertical link
    assert d.effective_radius() == pytest.approx(18 + 0.2 * 27, abs=1e-12)


def test_toml_round_trip(tmp_path):
    d = load_design("compact_gripper")
    path = tmp_path / "hand.toml"
    d.save(path)
    assert HandDesign.load(path) == d
    assert load_design(str(path)) == d


def test_max_strain_is_optional(tmp_path):
    data = maeda_dict()
    del data["max_strain"]
    assert HandDesign.from_dict(data).max_strain == 1.0


@pytest.mark.parametrize("key,value,fragment", [
    ("link_thickness", 0.0, "positive"),
    ("link_width", -3.0, "positive"),
    ("palm_thickness", float("nan"), "finite"),
    ("finger_base_radius", float("inf"), "finite"),
    ("link_lengths", [40.0, 0.0, 35.0], "positive"),
    ("link_lengths", [40.0, 45.0], "three lengths"),
    ("foam", 41.0, "foam_bounds"),
    ("foam", -1.0, "foam_bounds"),
    ("max_strain", 0.0, "(0, 1]"),
    ("max_strain", 1.2, "(0, 1]"),
    ("q1_limits", [60.0, -20.0], "reversed"),
    ("foam_bounds", [40.0, 0.0], "reversed"),
    ("foam_bounds", [-1.0, 10.0], "non-negative"),
    ("q2_limits", [0.0, float("nan")], "finite"),
    ("q1_limits", [0.0, 270.0], "within"),
    ("link_lengths", [10.0, 45.0, 35.0], "link_thickness / 2"),
    ("palm_plate_radius", 50.0, "finger_base_radius"),
])
def test_invalid_field_names_field_value_and_rule(key, value, fragment):
    data = maeda_dict()
    data[key] = value
    with pytest.raises(InvalidParameterError) as exc:
        HandDesign.from_dict(data)
    msg = str(exc.value)
    assert exc.value.field.split("[")[0] == key or key in msg
    assert fragment in msg


def test_unknown_key_suggests_nearest():
    data = maeda_dict()
    data["link_thicknes"] = data.pop("link_thickness")
    with pytest.raises(UnknownKeyError) as exc:
        HandDesign.from_dict(data)
    assert exc.value.suggestion == "link_thickness"
    assert "did you mean 'link_thickness'" in str(exc.value)


def test_missing_key():
    data = maeda_dict()
    del data["foam"]
    with pytest.raises(MissingKeyError, match="'foam'"):
        HandDesign.from_dict(data)


def test_bad_toml_and_unknown_design(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(InvalidParameterError, match="not valid TOML"):
        load_design(str(bad))
    with pytest.raises(UnknownDesignError, match="maeda2012"):
        load_design("maeda2013")


def test_design_keys_are_the_documented_ones():
    assert DESIGN_KEYS == ("name", "finger_base_radius", "palm_plate_radius", "palm_thickness",
                           "link_lengths", "link_thickness", "link_width", "q1_limits",
                           "q2_limits", "foam", "foam_bounds", "max_strain", "foam_stiffness")
