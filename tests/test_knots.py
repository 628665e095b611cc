"""Knots: automatic placement keeps P − P_M in the field; loading, checking and editing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mmlib.io.contour_io import load_contour
from mmlib.io.knots_file import load_knots, save_knots_csv
from mmlib.model.params import RobotParams
from mmlib.stages import knots
from mmlib.stages.contour import Contour, ContourError
from mmlib.stages.knots import (
    KnotError,
    auto_knots,
    insert_knot,
    move_knot,
    remove_knot,
    validate_knots,
)
from mmlib.stages.split import micro_residual, split_contour

ASSETS = Path(__file__).resolve().parent.parent / "assets" / "contours"
FIELD = min(RobotParams().micro.field_half_m)  # ≈ 12.7 mm

PAPER_LIKE = Contour(np.array([[0.8, -0.15], [0.8, 0.0], [0.95, 0.05], [0.95, 0.2]]))
SQUARE_AT_CORNER = Contour(
    np.array([[0.825, -0.075], [0.975, -0.075], [0.975, 0.075], [0.825, 0.075]]), closed=True
)


def star(n=5, R=0.1, r=0.04) -> Contour:
    a = np.arange(2 * n) * np.pi / n
    rad = np.where(np.arange(2 * n) % 2 == 0, R, r)
    return Contour(np.c_[0.9 + rad * np.cos(a), rad * np.sin(a)], closed=True)


def max_residual(contour: Contour, s: np.ndarray) -> float:
    spline = split_contour(contour, s)
    grid = contour.resample(2e-4)
    return float(np.linalg.norm(micro_residual(contour, spline, grid), axis=1).max())


def check_knots(contour: Contour, s: np.ndarray) -> None:
    assert s[0] == 0.0 and s[-1] == contour.length
    assert np.all(np.diff(s) > 0)
    validate_knots(s, contour)


# --- auto_knots --------------------------------------------------------------------------------
EXAMPLES = ["star.svg", "bracket.svg", "plate.dxf", "closed_square.csv", "paper_fig2.csv"]


@pytest.mark.parametrize("name", EXAMPLES)
def test_auto_knots_keep_the_micro_inside_the_field_on_the_examples(name):
    path = ASSETS / name
    if not path.exists():
        pytest.skip(f"{name} is not there yet")
    c = load_contour(path)
    s = auto_knots(c, FIELD)
    check_knots(c, s)
    assert max_residual(c, s) < 0.7 * FIELD


@pytest.mark.parametrize(
    "contour",
    [PAPER_LIKE, SQUARE_AT_CORNER, star()],
    ids=["paper-like", "square-from-corner", "star"],
)
def test_auto_knots_field_on_cornered_shapes(contour):
    s = auto_knots(contour, RobotParams())  # a RobotParams gives the field too
    check_knots(contour, s)
    assert max_residual(contour, s) < 0.7 * FIELD


def test_no_knot_sits_on_a_corner_and_knots_straddle_it():
    s = auto_knots(PAPER_LIKE, FIELD)
    for sc, phi in zip(
        PAPER_LIKE.corner_s(), np.abs(PAPER_LIKE.turn_angles[PAPER_LIKE.corners()]), strict=True
    ):
        d = 0.5 * FIELD / math.sin(phi / 2)
        before, after = s[s < sc].max(), s[s > sc].min()
        assert np.min(np.abs(s - sc)) > 2e-3
        assert sc - before == pytest.approx(d, rel=1e-9)
        assert after - sc == pytest.approx(d, rel=1e-9)
        # the chord between them cuts the corner by about d·sin(φ/2) = 0.5·field
        assert d * math.sin(phi / 2) == pytest.approx(0.5 * FIELD)


def test_corner_window_shrinks_with_a_sharper_turn():
    def window(turn_deg):
        a = math.radians(turn_deg)
        c = Contour(
            np.array([[0.8, 0.0], [0.9, 0.0], [0.9 + 0.1 * math.cos(a), 0.1 * math.sin(a)]])
        )
        s = auto_knots(c, FIELD)
        sc = c.corner_s()[0]
        return s[s > sc].min() - s[s < sc].max()

    assert window(30) > window(90) > window(170)


def test_closed_contour_with_corner_at_start_keeps_the_end_knot_on_it():
    s = auto_knots(SQUARE_AT_CORNER, FIELD)
    assert 0 in SQUARE_AT_CORNER.corners()
    # its neighbours are three times farther than an ordinary corner's
    d = 0.5 * FIELD / math.sin(math.pi / 4)
    assert s[1] == pytest.approx(3 * d)
    assert SQUARE_AT_CORNER.length - s[-2] == pytest.approx(3 * d)


def test_spacing_on_straight_parts_and_more_knots_on_tight_curves():
    line = Contour(np.array([[0.7, 0.0], [1.1, 0.0]]))
    s = auto_knots(line, FIELD, spacing_m=0.05)
    assert np.max(np.diff(s)) <= 0.05 + 1e-12 and len(s) == 9
    assert len(auto_knots(line, FIELD)) == 6  # default spacing 80 mm
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    wide = Contour(np.c_[0.9 + 0.1 * np.cos(t), 0.1 * np.sin(t)], closed=True)
    tight = Contour(np.c_[0.9 + 0.03 * np.cos(t), 0.03 * np.sin(t)], closed=True)
    assert len(wide.corners()) == 0 and len(tight.corners()) == 0
    per_m = [len(auto_knots(c, FIELD)) / c.length for c in (wide, tight)]
    assert per_m[1] > per_m[0]
    assert max_residual(tight, auto_knots(tight, FIELD)) < 0.05 * FIELD


def test_tessellated_arc_with_coarse_steps_is_not_a_row_of_corner_windows():
    # a 12-gon: every vertex turns 30°, corners 26 mm apart (their windows overlap)
    a = np.arange(12) * np.pi / 6
    c = Contour(np.c_[0.9 + 0.05 * np.cos(a), 0.05 * np.sin(a)], closed=True)
    assert len(c.corners()) == 12
    s = auto_knots(c, FIELD)
    check_knots(c, s)
    assert max_residual(c, s) < 0.5 * FIELD


def test_many_corners_close_together():
    x = np.linspace(0.8, 1.0, 41)
    zig = Contour(np.c_[x, 0.003 * (np.arange(41) % 2)])  # 39 corners 5 mm apart
    s = auto_knots(zig, FIELD)
    check_knots(zig, s)
    assert np.max(np.diff(s)) <= 0.080 + 1e-12
    assert max_residual(zig, s) < 0.7 * FIELD


def test_very_short_contours():
    tiny = Contour(np.array([[0.9, 0.0], [0.9005, 0.0]]))
    np.testing.assert_array_equal(auto_knots(tiny, FIELD), [0.0, tiny.length])
    tri = Contour(np.array([[0.9, 0.0], [0.901, 0.0], [0.9, 0.001]]), closed=True)
    s = auto_knots(tri, FIELD)
    assert len(s) == 4
    check_knots(tri, s)
    hook = Contour(np.array([[0.9, 0.0], [0.905, 0.0], [0.905, 0.005]]))
    s = auto_knots(hook, FIELD)
    check_knots(hook, s)
    assert max_residual(hook, s) < 0.7 * FIELD


def test_a_smaller_field_gives_tighter_corner_windows_and_still_fits():
    small = 0.004
    s = auto_knots(star(), small)
    check_knots(star(), s)
    assert max_residual(star(), s) < 0.7 * small
    assert len(s) > len(auto_knots(star(), FIELD))


def test_bad_auto_knot_parameters():
    with pytest.raises(KnotError, match="field half-size must be a positive"):
        auto_knots(PAPER_LIKE, 0.0)
    with pytest.raises(KnotError, match="spacing_m must be a positive"):
        auto_knots(PAPER_LIKE, FIELD, spacing_m=-1.0)


_prop = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def polylines(draw):
    n = draw(st.integers(2, 25))
    steps = draw(
        st.lists(
            st.tuples(st.floats(1e-3, 0.15), st.floats(-math.pi, math.pi)), min_size=n, max_size=n
        )
    )
    heading = 0.0
    p = [np.array([0.8, 0.0])]
    for length, turn in steps:
        heading += turn
        p.append(p[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
    closed = draw(st.booleans()) and n >= 3
    return np.array(p), closed


@_prop
@given(polylines(), st.floats(0.002, 0.02), st.floats(0.01, 0.2))
def test_auto_knots_properties(poly, field, spacing):
    pts, closed = poly
    try:
        c = Contour(pts, closed=closed)
    except ContourError:
        assume(False)
    s = auto_knots(c, field, spacing_m=spacing)
    assert s[0] == 0.0 and s[-1] == c.length
    assert np.all(np.diff(s) > 0)
    assert np.all((s >= 0) & (s <= c.length))
    if c.length > 8e-3:
        assert np.min(np.diff(s)) >= min(1e-3, c.length / 8) - 1e-12


# --- files -------------------------------------------------------------------------------------
def test_knots_csv_round_trip_exact():
    s = auto_knots(PAPER_LIKE, FIELD)
    back = load_knots(save_knots_csv(s).encode(), PAPER_LIKE)
    np.testing.assert_array_equal(back, s)


def test_load_knots_adds_missing_ends(tmp_path):
    p = tmp_path / "k.csv"
    p.write_text("# my knots\ns_m\n0.1\n0.3\n")
    np.testing.assert_allclose(load_knots(p, PAPER_LIKE), [0.0, 0.1, 0.3, PAPER_LIKE.length])


def test_points_snap_onto_the_contour():
    leg2 = math.hypot(0.15, 0.05)
    data = b"x_mm,y_mm\n802,-100\n875,26\n951,100\n"
    s = load_knots(data, PAPER_LIKE)
    assert s[0] == 0 and s[-1] == PAPER_LIKE.length
    np.testing.assert_allclose(s[1:4], [0.05, 0.15 + 0.5 * leg2, 0.15 + leg2 + 0.05], atol=4e-4)
    _, dist = PAPER_LIKE.project(PAPER_LIKE.at(s))
    assert np.max(dist) < 1e-12
    same = load_knots(b"x_m,y_m\n0.802,-0.1\n0.875,0.026\n0.951,0.1\n", PAPER_LIKE)
    np.testing.assert_allclose(same, s, atol=1e-15)


def test_closed_contour_point_list_may_end_where_it_started():
    sq = load_contour(ASSETS / "closed_square.csv")
    s = load_knots(b"x_mm,y_mm\n975,0\n975,75\n825,75\n825,-75\n975,0\n", sq)
    np.testing.assert_allclose(s, [0.0, 0.075, 0.225, 0.375, 0.6])


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"", "knots file is empty: it needs a header ('s_m' or 'x_mm,y_mm' or 'x_m,y_m')"),
        (b"s\n0.1\n", "knots header 's' is not accepted: use 's_m' or 'x_mm,y_mm' or 'x_m,y_m'"),
        (b"s_m\n", "has a header but no knots"),
        (b"s_m\n0.1\nabc\n", "knots line 3: 'abc' is not a number"),
        (b"s_m\n0.1\nnan\n", "knots line 3: nan is not a finite number"),
        (b"s_m\n0.1,0.2\n", "knots line 2: expected 1 value(s), found 2"),
        (b"s_m\n0.1\n9\n", "knot row 2 (line 3): s = 9 m lies off the contour"),
        (b"s_m\n0.2\n0.1\n", "knot row 2 (line 3) at s = 0.1 m comes before row 1"),
        (b"s_m\n0.2\n0.2\n", "knot row 2 (line 3) at s = 0.2 m is at the same place as row 1"),
        (b"x_mm,y_mm\n800,-100\n830,-50\n", "knot row 2 (line 3) is 30.00 mm from the contour, "),
        (b"\x00\x01", "binary data"),
    ],
)
def test_load_knots_bad_inputs(data, expected):
    with pytest.raises(KnotError) as e:
        load_knots(data, PAPER_LIKE)
    assert expected in str(e.value)
    assert "\n" not in str(e.value)


def test_snap_tolerance_is_a_parameter():
    data = b"x_mm,y_mm\n800,-100\n808,-50\n"
    with pytest.raises(KnotError, match=r"farther than the snap tolerance of 5\.00 mm"):
        load_knots(data, PAPER_LIKE)
    s = load_knots(data, PAPER_LIKE, snap_tol_m=0.01)
    assert len(s) == 4


@_prop
@given(st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(-0.004, 0.004)), min_size=1, max_size=8))
def test_snapped_knots_lie_on_the_contour(offsets):
    c = PAPER_LIKE
    # points near the contour: a point at s plus a small sideways offset
    s0 = np.sort(np.array([u for u, _ in offsets])) * c.length
    n = c.tangent(s0) @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    pts = c.at(s0) + np.array([v for _, v in offsets])[:, None] * n
    text = "x_m,y_m\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in pts)
    try:
        s = load_knots(text.encode(), c)
    except KnotError as e:
        assert "coincide" in str(e) or "comes before" in str(e) or "same place" in str(e)
        return
    assert s[0] == 0 and s[-1] == c.length and np.all(np.diff(s) > 0)
    _, dist = c.project(c.at(s))
    assert np.max(dist) < 1e-12
    _, d_in = c.project(pts)
    assert np.all(d_in <= 0.005)


# --- validate and edit -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("s", "expected"),
    [
        ([0.0], "at least two knots"),
        ([0.0, math.nan, 1.0], "knot 2 is not a finite number"),
        ([0.0, 0.1, 5.0], "knot 3 at s = 5000 mm lies off the contour"),
        ([0.0, 0.1, 0.3], "the contour's ends must be knots"),
        ([0.0, 0.3, 0.2, None], "knots 2 and 3 are out of order"),
        ([0.0, 0.2, 0.2, None], "knots 2 and 3 coincide (a zero chord)"),
    ],
)
def test_validate_knots_messages(s, expected):
    s = [PAPER_LIKE.length if v is None else v for v in s]
    with pytest.raises(KnotError) as e:
        validate_knots(s, PAPER_LIKE)
    assert expected in str(e.value)


def test_validate_knots_catches_a_zero_chord_on_a_self_touching_contour():
    # vertex 3 comes back to vertex 0: distinct arc lengths, same point
    loop = Contour(np.array([[0.8, 0.0], [0.9, 0.0], [0.9, 0.1], [0.8, 0.0], [0.7, 0.0]]))
    s3 = loop.vertex_s[3]
    with pytest.raises(KnotError, match=r"knots 1 and 2 coincide \(a zero chord\)"):
        validate_knots([0.0, s3, loop.length], loop)
    validate_knots([0.0, 0.05, s3, loop.length], loop)  # the same points, not neighbours
    with pytest.raises(KnotError, match="knots 1 and 2 coincide"):
        validate_knots([0.0, 1e-7, loop.length], loop)


def test_closed_contour_needs_three_distinct_knots():
    with pytest.raises(KnotError, match="at least three distinct knots"):
        validate_knots([0.0, 0.3, SQUARE_AT_CORNER.length], SQUARE_AT_CORNER)


def test_insert_remove_move():
    s = np.array([0.0, 0.1, 0.2, 0.4])
    np.testing.assert_allclose(insert_knot(s, 0.3), [0.0, 0.1, 0.2, 0.3, 0.4])
    with pytest.raises(KnotError, match="knot 1 is already within 1 mm"):
        insert_knot(s, 0.1005)
    with pytest.raises(KnotError, match="must lie inside the contour"):
        insert_knot(s, 0.4)
    np.testing.assert_allclose(remove_knot(s, 2), [0.0, 0.1, 0.4])
    for i in (0, 3, -1):
        with pytest.raises(KnotError, match="ends are always knots"):
            remove_knot(s, i)
    with pytest.raises(KnotError, match="there is no knot 7"):
        remove_knot(s, 7)
    np.testing.assert_allclose(move_knot(s, 1, 0.15), [0.0, 0.15, 0.2, 0.4])
    np.testing.assert_allclose(move_knot(s, 1, 0.5), [0.0, 0.199, 0.2, 0.4])
    np.testing.assert_allclose(move_knot(s, 1, -3.0), [0.0, 0.001, 0.2, 0.4])
    np.testing.assert_allclose(move_knot(s, 2, 0.0, min_gap_m=0.01), [0.0, 0.1, 0.11, 0.4])
    with pytest.raises(KnotError, match="cannot be moved"):
        move_knot(s, 0, 0.05)
    np.testing.assert_array_equal(s, [0.0, 0.1, 0.2, 0.4])  # inputs are not modified


@_prop
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=10), st.floats(-1.0, 2.0))
def test_move_knot_keeps_order_and_gap(inner, target):
    L = PAPER_LIKE.length
    s = np.unique(np.concatenate([[0.0], np.array(inner) * L, [L]]))
    assume(len(s) >= 3 and np.min(np.diff(s)) >= 2e-3)
    i = len(s) // 2
    out = move_knot(s, i, target * L)
    assert np.all(np.diff(out) >= 1e-3 - 1e-12)
    validate_knots(out, PAPER_LIKE)


def test_chord_deviation_in_plain_python_is_numpys(monkeypatch):
    """Chords over a few vertices are measured point by point; the numpy path gives the same."""
    rng = np.random.default_rng(3)
    shapes = [
        Contour(np.cumsum(rng.normal(size=(40, 2)), axis=0)),
        Contour(rng.normal(size=(9, 2)), closed=True),
        Contour(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])),  # on the chord: 0
    ]
    for c in shapes:
        for a, b in np.sort(rng.uniform(0, c.length, (100, 2)), axis=1):
            few = knots._chord_dev(c, a, b)
            monkeypatch.setattr(knots, "SCALAR_VERTICES", -1)
            many = knots._chord_dev(c, a, b)
            monkeypatch.undo()
            assert abs(few - many) <= 1e-14 * max(1.0, many), (a, b, few, many)
