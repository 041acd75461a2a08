"""Length units (blendcore.units): --units names and factors, snapping a found unit to a named one,
the unit a fit's scale or a mesh's size implies, and how the report says it."""

import math

import numpy as np
import pytest

from blendcore import units


@pytest.mark.parametrize("text, expected", [
    ("um", 1e-6), ("µm", 1e-6), ("μm", 1e-6), ("micrometres", 1e-6), ("mm", 1e-3), ("CM", 1e-2), ("dm", 0.1),
    ("m", 1.0), ("metres", 1.0), ("in", 0.0254), ("inches", 0.0254), ("ft", 0.3048), ("1e-6", 1e-6),
    ("0.0254", 0.0254), ("3", 3.0),
])
def test_parse_units_takes_names_and_metres_per_unit(text, expected):
    assert math.isclose(units.parse_units(text), expected, rel_tol=1e-15)


@pytest.mark.parametrize("text", ["furlong", "", "0", "-0.01", "inf", "nan", "1e-6m"])
def test_parse_units_refuses_what_is_not_a_unit(text):
    with pytest.raises(ValueError, match="--units"):
        units.parse_units(text)


def test_snap_within_30_percent_of_a_named_unit_else_the_factor():
    assert units.snap(0.0125) == (0.01, True)          # a 25 % bigger face in cm
    assert units.snap(0.008) == (0.01, True)            # a 20 % smaller one
    assert units.snap(0.006) == (0.006, False)         # 1.67x: no unit is that near
    assert units.snap(1.1e-6) == (1e-6, True)
    assert units.snap(1e-5) == (1e-5, False)           # between µm and mm
    assert units.snap(0.027) == (0.0254, True)         # inches, not centimetres


def test_the_unit_from_a_fits_scale():
    found = units.unit_from_scale(9897.0, 0.01)        # the sample head in µm onto ICT in cm
    assert found.meters_per_unit == 1e-6 and found.origin == "fit"
    assert found.sentence() == "micrometres (from the fit's scale 9,897 units per cm; --units to override)"
    assert units.unit_from_scale(0.9894, 0.01).meters_per_unit == 0.01
    assert units.unit_from_scale(0.009894, 0.01).meters_per_unit == 1.0
    assert units.unit_from_scale(98.94, 1.0).meters_per_unit == 0.01      # a reference in metres
    odd = units.unit_from_scale(3.0, 0.01)
    assert not math.isclose(odd.meters_per_unit, 0.01) and "units of 3.33 mm" in odd.sentence()
    with pytest.raises(ValueError, match="scale must be a positive number"):
        units.unit_from_scale(0.0, 0.01)


def test_the_unit_from_a_size_is_a_power_of_ten():
    face = np.array([[0, 0, 0], [18, 28, 17]], dtype=float)   # an 37 cm diagonal
    assert units.unit_from_size(face).meters_per_unit == 0.01
    assert math.isclose(units.unit_from_size(face * 1e4).meters_per_unit, 1e-6)
    assert units.unit_from_size(face / 100).meters_per_unit == 1.0
    assert "from its size, 37" in units.unit_from_size(face).sentence()
    with pytest.raises(ValueError):
        units.unit_from_size(np.ones((3, 3)))


def test_describe_unit():
    assert units.describe_unit(0.01) == "centimetres"
    assert units.describe_unit(0.3048) == "feet"
    assert units.describe_unit(2e-5) == "units of 20 µm"
    assert units.describe_unit(0.002) == "units of 2 mm"
    assert units.describe_unit(2.0) == "units of 2 m"
