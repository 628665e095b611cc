"""mmdesigner.numbers: what a typed text means (no browser)."""

from __future__ import annotations

import pytest
from mmdesigner.numbers import format_number, parse_number


@pytest.mark.parametrize(
    ("text", "value"),
    [("1.5e5", 1.5e5), ("2.5e-1", 0.25), ("-3", -3.0), ("1e9", 1e9), (" 0,53 ", 0.53),
     ("−2", -2.0), ("+4", 4.0), ("1_000", 1000.0), (".5", 0.5)],
)  # fmt: skip
def test_numbers_people_type(text, value):
    assert parse_number(text) == value


@pytest.mark.parametrize("text", ["abc", "1.5e", "-", "", "  ", "nan", "inf", "1e999", "2.5e-"])
def test_not_numbers_name_the_field_and_the_text(text):
    with pytest.raises(ValueError, match="Process speed") as e:
        parse_number(text, "Process speed (m/s)")
    assert "Traceback" not in str(e.value)


@pytest.mark.parametrize("v", [0.53, 150000.0, 1e-6, -3.0, 984.1900000001, 2.5e-1, 1e9, 0.0])
def test_format_reads_back(v):
    assert parse_number(format_number(v)) == pytest.approx(v, rel=1e-12)
    assert format_number(150000.0) == "150000" and format_number(0.53) == "0.53"


@pytest.mark.parametrize(("text", "means"), [("2,000", "2000 or 2"), ("10,000", "10000 or 10"),
                                             ("1,000,000", "1000000"), ("-1,500", "-1500")])  # fmt: skip
def test_a_comma_before_three_digits_is_refused_as_ambiguous(text, means):
    """ "2,000" pasted into a jerk limit is two thousand to one person and 2.0 to another:
    read as a decimal comma it cut the limit a thousandfold without a word. It is refused,
    naming both readings; a decimal comma that is not (0,4, 1,5, 2,5e3, 1,2345) still reads."""
    with pytest.raises(ValueError, match="Jerk limits") as e:
        parse_number(text, "Jerk limits (rad/s³) · joint 1")
    assert means in str(e.value)
    assert parse_number("0,4") == 0.4 and parse_number("2,5e3") == 2500.0
    assert parse_number("1,2345") == 1.2345


def test_the_command_lines_none_typed_into_a_field_points_to_its_box():
    with pytest.raises(ValueError, match="“No …” box") as e:
        parse_number("none", "Jerk limits (rad/s³) · joint 1")
    assert str(e.value).startswith("Jerk limits (rad/s³) · joint 1: 'none'")
