"""Contour loading: CSV, SVG and DXF, placement, bad inputs and self-intersections."""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mmlib.design import DesignError, DrawingOptions, Placement
from mmlib.io.contour_io import (
    default_placement,
    load_contour,
    load_contours,
    read_contour,
    save_contour_csv,
)
from mmlib.model.params import RobotParams
from mmlib.stages.contour import Contour, ContourError, self_intersections

ASSETS = Path(__file__).resolve().parent.parent / "assets" / "contours"


MM_SVG = b'<svg xmlns="http://www.w3.org/2000/svg" width="1000mm" height="1000mm" viewBox="0 0 1000 1000">'
KEEP_ALL = DrawingOptions(min_length_m=0.0)


def csv(text: str) -> Contour:
    return load_contour(text.encode(), filetype="csv")


def err(data: bytes | str, **kw) -> str:
    if isinstance(data, str):
        data = data.encode()
    with pytest.raises(ContourError) as e:
        load_contour(data, **kw)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


# --- CSV ---------------------------------------------------------------------------------------
def test_csv_mm_and_m_headers_agree():
    a = csv("x_mm,y_mm\n900,0\n1000,0\n1000,100\n")
    b = csv("x_m,y_m\n0.9,0\n1.0,0\n1.0,0.1\n")
    np.testing.assert_allclose(a.points, b.points, atol=1e-15)
    assert not a.closed
    assert a.length == pytest.approx(0.2)


def test_csv_tolerates_bom_crlf_spaces_comments_quotes_and_semicolons():
    text = '\ufeff# a comment\r\n\r\n "x_mm" ; "y_mm" \r\n 900 ; 0 # end\r\n1000;0\r\n# more\r\n'
    c = load_contour(text.encode("utf-8"), filetype="csv")
    np.testing.assert_allclose(c.points, [[0.9, 0.0], [1.0, 0.0]])


def test_csv_last_row_equal_to_first_closes_the_contour():
    c = csv("x_mm,y_mm\n900,0\n1000,0\n1000,100\n900,0\n")
    assert c.closed and len(c.points) == 3
    assert c.length == pytest.approx(0.2 + math.hypot(0.1, 0.1))


def test_csv_round_trip_is_exact_open_and_closed():
    rng = np.random.default_rng(1)
    for closed in (False, True):
        c = Contour(rng.uniform(0.5, 1.2, size=(30, 2)), closed=closed, name="r")
        back = load_contour(save_contour_csv(c).encode(), filetype="csv")
        assert back.closed == closed
        np.testing.assert_array_equal(back.points, c.points)


def test_csv_file_path_name_and_closed_square_asset():
    c = load_contour(ASSETS / "closed_square.csv")
    assert c.name == "closed_square" and c.closed
    assert c.length == pytest.approx(0.6)
    lo, hi = c.bounds()
    np.testing.assert_allclose(0.5 * (lo + hi), [0.9, 0.0], atol=1e-12)
    r_in, r_out = RobotParams().macro.reach_m
    rad = np.linalg.norm(c.points, axis=1)
    assert np.all((rad > r_in) & (rad < r_out))
    # s = 0 is mid-edge, not a corner
    assert 0 not in c.corners()


def test_csv_is_used_as_given_unless_a_placement_is_asked():
    text = b"x_m,y_m\n0,0\n0.1,0\n0.1,0.1\n"
    np.testing.assert_allclose(load_contour(text, filetype="csv").points[0], [0, 0])
    c = load_contour(text, filetype="csv", placement=Placement((0.9, 0.0), 90.0))
    lo, hi = c.bounds()
    np.testing.assert_allclose(0.5 * (lo + hi), [0.9, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.points[1] - c.points[0], [0.0, 0.1], atol=1e-12)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ("", "file is empty"),
        ("   \n\n", "file is empty"),
        ("# only a comment\n", "only comments or blank lines"),
        ("x,y\n1,2\n", "header 'x,y' is not accepted: use 'x_mm,y_mm' or 'x_m,y_m'"),
        ("x_mm,y_m\n1,2\n", "is not accepted: use 'x_mm,y_mm' or 'x_m,y_m'"),
        ("900,0\n1000,0\n", "line 1 is data but a header must come first"),
        ("x_mm,y_mm\n", "has a header but no points"),
        ("x_mm,y_mm\n900,0\n1000,nan\n", "line 3: y is nan; every coordinate must be a finite"),
        ("x_mm,y_mm\n900,0\ninf,0\n", "line 3: x is inf"),
        ("x_mm,y_mm\n900,0\n1000,abc\n", "line 3: y value 'abc' is not a number"),
        ("x_mm,y_mm\n900,0,1\n", "line 2: expected 2 values (x, y), found 3"),
        ("x_mm,y_mm\n900,0\n900,0\n", "fewer than 2 distinct points"),
        ("x_mm,y_mm\n900,0\n", "fewer than 2 distinct points"),
        ("x_m,y_m\n0,0\n5000,0\n", "line 3: x = 5000 m is over 1000 m from the base"),
    ],
)
def test_csv_bad_inputs_name_the_problem(data, expected):
    assert expected in err(data, filetype="csv")


def test_binary_and_non_utf8_data_are_refused():
    assert "binary data, not text" in err(b"x_mm,y_mm\n\x00\x01\x02", filetype="csv")
    assert "not UTF-8 text" in err(b"x_mm,y_mm\n9\xff0,0\n", filetype="csv")


def test_limits_on_size_and_points():
    big = b"x_mm,y_mm\n" + b"".join(b"%d,0\n" % i for i in range(50))
    assert "over the limit of 100 bytes" in err(big, filetype="csv", max_bytes=100)
    assert "more than 10 points (the limit)" in err(big, filetype="csv", max_points=10)


def test_oversized_file_on_disk_is_refused_before_reading(tmp_path):
    p = tmp_path / "big.csv"
    p.write_bytes(b"x_mm,y_mm\n" + b"1,2\n" * 1000)
    with pytest.raises(ContourError, match=r"over the limit of 1,000 bytes"):
        load_contour(p, max_bytes=1000)


def test_unknown_type_and_missing_file(tmp_path):
    assert "unknown contour file type 'stl': supported are .csv, .svg and .dxf" in err(
        b"solid x", name="part.stl"
    )
    with pytest.raises(ContourError, match="contour file not found"):
        load_contour(tmp_path / "nope.csv")
    with pytest.raises(ContourError, match="give a path or bytes"):
        load_contour(12)  # type: ignore[arg-type]


def test_type_is_sniffed_from_bytes():
    svg = (ASSETS / "star.svg").read_bytes()
    assert len(load_contour(svg).points) == 11
    dxf = (ASSETS / "plate.dxf").read_bytes()
    # the rounded plate's true perimeter, its arcs as chords within the chord tolerance
    assert load_contour(dxf).length == pytest.approx(0.640 + 2 * math.pi * 0.020, abs=1e-5)
    assert load_contour(b"x_m,y_m\n0,0\n1,0\n").length == pytest.approx(1.0)


# --- SVG ---------------------------------------------------------------------------------------
def test_star_svg_keeps_its_size_and_is_placed_in_the_reach():
    r = read_contour(ASSETS / "star.svg")
    c = r.contour
    assert c.closed and len(c.corners()) == 10
    lo, hi = c.bounds()
    assert hi[1] - lo[1] == pytest.approx(0.1 + 0.1 * math.sin(math.radians(54)), abs=2e-6)
    assert hi[0] - lo[0] == pytest.approx(0.2 * math.cos(math.radians(18)), abs=2e-6)
    np.testing.assert_allclose(0.5 * (lo + hi), r.placement.offset_m, atol=1e-12)
    r_in, r_out = RobotParams().macro.reach_m
    rad = np.linalg.norm(c.points, axis=1)
    assert np.all((rad > r_in) & (rad < r_out))
    assert 0 not in c.corners()  # a loaded loop starts mid-segment
    assert any("placed with its centre" in n for n in r.notes)


def test_svg_y_axis_is_flipped_and_viewbox_units_are_honoured():
    svg = (
        b'<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
        b'viewBox="0 0 200 200"><path d="M 0 0 L 100 0 L 100 50"/></svg>'
    )
    r = read_contour(svg, filetype="svg", placement=Placement((0.9, 0.0)))
    assert r.unit_m == pytest.approx(5e-4)
    p = r.contour.points
    assert r.contour.length == pytest.approx(0.075)
    # drawn going right then down the page: in the base frame that is right then -y
    assert p[1, 0] > p[0, 0] and p[2, 1] < p[1, 1]
    plain = read_contour(svg.replace(b'width="100mm" height="100mm" ', b""), filetype="svg")
    assert plain.unit_m == pytest.approx(0.0254 / 96)  # no width: 1 user unit = 1 px, as CSS


def test_svg_arc_and_bezier_are_discretised_within_the_chord_tolerance():
    c = load_contour(ASSETS / "bracket.svg")
    assert c.closed and len(c.corners()) == 4
    # the R20 fillet: every vertex on it within 0.05 mm of the true circle
    lo, _ = c.bounds()
    centre = lo + np.array([0.060, 0.160 - 0.060])  # SVG (60, 60) mm after the y flip
    seg_mid = 0.5 * (c.path_points[1:] + c.path_points[:-1])
    d = np.linalg.norm(seg_mid - centre, axis=1)
    on_arc = np.abs(np.linalg.norm(c.path_points[1:] - centre, axis=1) - 0.020) < 1e-6
    on_arc &= np.abs(np.linalg.norm(c.path_points[:-1] - centre, axis=1) - 0.020) < 1e-6
    assert on_arc.sum() >= 8
    assert np.all(0.020 - d[on_arc] <= 5e-5 + 1e-12)
    # the outline's length: straight parts + quarter circle + the bezier, each curve short of
    # its true length by at most (chord tolerance / 3R) of it
    t = np.linspace(0, 1, 200_001)[:, None]
    ctrl = np.array([[40, 140], [40, 152], [32, 160], [20, 160]]) * 1e-3
    bez = sum(
        w * p
        for w, p in zip(
            [(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3], ctrl, strict=True
        )
    )
    bez_len = np.linalg.norm(np.diff(bez, axis=0), axis=1).sum()
    exact = 0.640 + 0.25 * 2 * math.pi * 0.020 + bez_len
    assert exact - 2e-4 < c.length <= exact + 1e-12


def test_finer_tolerance_gives_more_points_and_a_longer_circle():
    svg = MM_SVG + b'<circle cx="0" cy="0" r="50"/></svg>'
    coarse = load_contour(svg, filetype="svg", chord_tol_m=1e-3)
    fine = load_contour(svg, filetype="svg", chord_tol_m=1e-6)
    assert len(fine.points) > len(coarse.points)
    assert abs(fine.length - 2 * math.pi * 0.05) < abs(coarse.length - 2 * math.pi * 0.05)
    # a polygon inscribed with sagitta e is short of the circle by about e / (3R)
    assert fine.length == pytest.approx(2 * math.pi * 0.05, rel=1e-6 / 0.05)
    assert coarse.length == pytest.approx(2 * math.pi * 0.05, rel=1.1e-3 / (3 * 0.05))


def test_placement_scale_tightens_the_chord_tolerance_in_drawing_units():
    svg = MM_SVG + b'<circle cx="0" cy="0" r="5"/></svg>'
    c = load_contour(svg, filetype="svg", placement=Placement((0.9, 0.0), 0.0, 10.0))
    tol = DrawingOptions().chord_tol_m
    R = 0.05
    p = c.path_points
    a, b, q = p[1], p[len(p) // 3], p[2 * len(p) // 3]
    A = 2 * np.array([b - a, q - a])
    centre = np.linalg.solve(A, [b @ b - a @ a, q @ q - a @ a])
    mid = 0.5 * (p[1:] + p[:-1]) - centre
    assert np.max(R - np.linalg.norm(mid, axis=1)) <= tol + 1e-10
    assert np.max(R - np.linalg.norm(mid, axis=1)) > 0.2 * tol  # not needlessly fine either
    assert c.length == pytest.approx(2 * math.pi * R, rel=1e-3)


def test_several_paths_in_file_order_the_longest_taken_with_a_note():
    r = read_contour(ASSETS / "bracket.svg")
    assert r.n_paths == 2
    assert any("2 separate paths: took the longest, contour 0 (path" in n for n in r.notes)
    cs = load_contours(ASSETS / "bracket.svg")
    assert [c.name for c in cs] == ["bracket#0", "bracket#1"]  # contour k is #k
    assert cs[0].length > cs[1].length
    assert cs[1].length == pytest.approx(2 * math.pi * 0.008, rel=1.1 * 4e-6 / (3 * 0.008))
    assert cs[0].length == pytest.approx(r.contour.length)
    # placed together: the hole stays inside the outline's box
    lo, hi = cs[0].bounds()
    hlo, hhi = cs[1].bounds()
    assert np.all(hlo > lo) and np.all(hhi < hi)


def test_svg_open_path_made_of_joined_segments_is_one_open_contour():
    svg = (
        MM_SVG
        + b'<path d="M 0 0 L 50 0"/><path d="M 50 0 L 50 50"/><path d="M 0 0 L -30 0"/></svg>'
    )
    r = read_contour(svg, filetype="svg")
    assert r.n_paths == 1 and not r.contour.closed
    assert r.contour.length == pytest.approx(0.130)


def test_branching_drawing_is_split_and_said_so():
    svg = (
        MM_SVG
        + b'<path d="M 0 0 L 50 0"/><path d="M 50 0 L 100 0"/><path d="M 50 0 L 50 80"/></svg>'
    )
    r = read_contour(svg, filetype="svg")
    assert r.n_paths == 3 and any("branches at 1 point" in n for n in r.notes)
    assert r.contour.length == pytest.approx(0.080)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (
            b"<svg xmlns='http://www.w3.org/2000/svg'><path d='M 0 0 L 1 1'",
            "not valid XML at line 1",
        ),
        (b"<html><body/></html>", "root element is <html>, not <svg>"),
        (b"<svg xmlns='http://www.w3.org/2000/svg'></svg>", "holds no lines, arcs or curves"),
        (
            b"<?xml version='1.0'?><!DOCTYPE svg [<!ENTITY a 'b'>]><svg/>",
            "declares XML entities",
        ),
    ],
)
def test_svg_bad_inputs(data, expected):
    assert expected in err(data, filetype="svg")


# --- DXF ---------------------------------------------------------------------------------------
def test_plate_dxf_rounded_rectangle_and_slot():
    r = read_contour(ASSETS / "plate.dxf")
    c = r.contour
    assert r.unit_m == 1e-3 and c.closed and r.n_paths == 2
    assert len(c.corners()) == 0  # tangent arcs: no corner
    arcs = 2 * math.pi * 0.020
    assert c.length == pytest.approx(0.640 + arcs, abs=arcs * 1.1 * 5e-5 / (3 * 0.020))
    lo, hi = c.bounds()
    np.testing.assert_allclose(hi - lo, [0.240, 0.160], atol=1e-9)
    slot = load_contours(ASSETS / "plate.dxf")[1]
    arcs = 2 * math.pi * 0.010
    assert slot.length == pytest.approx(0.160 + arcs, abs=arcs * 1.1 * 5e-5 / (3 * 0.010))


def _dxf_lines(segments, insunits: int | None) -> bytes:
    head = ["0", "SECTION", "2", "HEADER"]
    if insunits is not None:
        head += ["9", "$INSUNITS", "70", str(insunits)]
    out = [*head, "0", "ENDSEC", "0", "SECTION", "2", "ENTITIES"]
    for (x0, y0), (x1, y1) in segments:
        out += ["0", "LINE", "8", "0", "10", str(x0), "20", str(y0), "30", "0"]
        out += ["11", str(x1), "21", str(y1), "31", "0"]
    out += ["0", "ENDSEC", "0", "EOF"]
    return ("\n".join(out) + "\n").encode()


@pytest.mark.parametrize(
    ("code", "unit"), [(None, 1e-3), (0, 1e-3), (1, 0.0254), (4, 1e-3), (6, 1.0)]
)
def test_dxf_insunits(code, unit):
    data = _dxf_lines([((0, 0), (0.1, 0)), ((0.1, 0), (0.1, 0.1))], code)
    r = read_contour(data, filetype="dxf", placement=Placement((0.9, 0.0)), drawing=KEEP_ALL)
    assert r.unit_m == unit
    assert r.contour.length == pytest.approx(0.2 * unit)


def test_dxf_exported_by_trimesh_loads_back():
    circle = trimesh.path.creation.circle(radius=40.0)
    square = trimesh.load_path(np.array([[[0, 0], [60, 0]], [[60, 0], [60, 60]]], dtype=float))
    for path, length, rel in ((circle, 2 * math.pi * 0.040, 5e-4), (square, 0.120, 1e-12)):
        data = trimesh.path.exchange.dxf.export_dxf(path).encode()
        c = load_contour(data, filetype="dxf", unit_m=1e-3)
        assert c.length == pytest.approx(length, rel=rel)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"AutoCAD Binary DXF\r\n\x1a\x00\x00", "binary DXF is not supported"),
        (b"0\nSECTION\n2\nHEADER\n0\nENDSEC\n0\nEOF\n", "no ENTITIES section"),
        (b"0\nSECTION\n2\nENTITIES\n0\nENDSEC\n0\nEOF\n", "DXF holds no lines, arcs or curves"),
        (b"0\nSECTION\n2\nENTITIES\n0\nLINE\n10\nabc\n0\nENDSEC\n", "malformed DXF"),
    ],
)
def test_dxf_bad_inputs(data, expected):
    assert expected in err(data, filetype="dxf")


def test_drawing_point_limit():
    svg = b'<svg xmlns="http://www.w3.org/2000/svg"><circle cx="0" cy="0" r="50000"/></svg>'
    assert "over the point limit" in err(svg, filetype="svg", max_points=1000)


def test_svg_lengths_with_css_units_are_read():
    svg = (
        MM_SVG
        + b"<line x1='0' y1='0' x2='3in' y2='0'/><line x1='3in' y1='0' x2='3in' y2='20mm'/></svg>"
    )
    c = load_contour(svg, filetype="svg", drawing=KEEP_ALL)
    # the viewBox maps 1 user unit onto 1 mm; 3in is 288 px = 288 user units
    # (svgelements converts an element's mm with 3.7795296 px, 6e-7 over 96 / 25.4)
    assert c.length == pytest.approx((3 * 96 + 20 * 96 / 25.4) * 1e-3, rel=1e-6)


# --- placement ---------------------------------------------------------------------------------
def test_default_placement_fits_the_reach_and_prefers_the_best_radius():
    robot = RobotParams()
    r_in, r_out = robot.macro.reach_m
    best = math.hypot(robot.macro.l1_m, robot.macro.l2_m)
    small = default_placement((np.array([0, 0]), np.array([0.2, 0.2])), robot)
    assert small.offset_m == pytest.approx((best, 0.0))
    big = default_placement((np.array([0, 0]), np.array([0.9, 0.3])), robot)
    x = big.offset_m[0]
    assert math.hypot(x + 0.45, 0.15) <= r_out and x - 0.45 >= r_in
    assert x < best
    huge = default_placement((np.array([0, 0]), np.array([5.0, 5.0])), robot)
    assert huge.offset_m[0] == pytest.approx(0.5 * (r_in + r_out))


def test_placement_rotation_and_validation():
    p = Placement((1.0, 2.0), 90.0, 2.0)
    out = p.apply(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(out, [[1.0, 4.0], [1.0, 2.0]], atol=1e-12)
    with pytest.raises(DesignError, match=r"scale must lie in \(0, 1e\+06\]"):
        Placement(scale=0.0)
    with pytest.raises(DesignError, match="offset · x must lie in"):
        Placement(offset_m=(math.nan, 0.0))


# --- self-intersections ------------------------------------------------------------------------
def test_self_intersections():
    fig8 = Contour(np.array([[0, 0], [1, 1], [1, 0], [0, 1]]), closed=True)
    np.testing.assert_allclose(self_intersections(fig8), [[0.5, 0.5]])
    square = Contour(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]), closed=True)
    assert len(self_intersections(square)) == 0
    fold = Contour(np.array([[0, 0], [1, 0], [0.5, 0]]))  # runs back over itself
    assert len(self_intersections(fold)) == 2
    for name in ("star.svg", "bracket.svg", "plate.dxf", "closed_square.csv"):
        assert len(self_intersections(load_contour(ASSETS / name))) == 0


# --- properties --------------------------------------------------------------------------------
_fuzz = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_fuzz
@given(st.binary(max_size=400), st.sampled_from(["csv", "svg", "dxf", None]))
def test_random_bytes_raise_only_contour_error(data, ftype):
    try:
        c = load_contour(data, filetype=ftype)
    except ContourError:
        return
    assert np.all(np.isfinite(c.points)) and c.length > 0


_cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**6), 10**6).map(str),
    st.sampled_from(["", " ", "x", "1e999", "-0", "nan", "1,2", "#", '"3"', "\t"]),
)


@_fuzz
@given(
    st.sampled_from(["x_mm,y_mm", "x_m,y_m", "x_mm;y_mm", "s_m", "", "x_mm,y_mm,z"]),
    st.lists(st.lists(_cell, min_size=0, max_size=3), max_size=12),
    st.sampled_from(["\n", "\r\n"]),
)
def test_random_csv_text_raises_only_contour_error(header, rows, eol):
    text = eol.join([header, *(",".join(r) for r in rows)])
    try:
        c = load_contour(text.encode(), filetype="csv")
    except ContourError:
        return
    assert np.all(np.isfinite(c.points)) and c.length > 0


@_fuzz
@given(
    st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500)), min_size=1, max_size=10),
    st.booleans(),
)
def test_random_svg_polylines_load_or_raise_contour_error(pts, close):
    d = "M " + " L ".join(f"{x!r} {y!r}" for x, y in pts) + (" Z" if close else "")
    svg = f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{d}"/></svg>'.encode()
    try:
        c = load_contour(svg, filetype="svg")
    except ContourError:
        return
    assert np.all(np.isfinite(c.points))


def test_text_stream_is_not_a_source():
    with pytest.raises(ContourError, match="give a path or bytes"):
        load_contour(io.BytesIO(b"x_m,y_m\n0,0\n1,0\n"))  # type: ignore[arg-type]


# --- malformed files: the problem in the user's terms, never the library's text ----------------
SVG_NS = "xmlns='http://www.w3.org/2000/svg'"
# phrases of numpy, lxml, trimesh, svg.path and Python that used to reach the user
LIBRARY_TEXT = (
    "could not convert", "out of bounds", "reshape", "np.str_", "<string>", "invalid path element",
    "cannot convert float", "division by zero", "assertionerror", "codec", "concatenat",
    "invalid literal", "dimension", "object has no attribute", "traceback", "keyerror",
    "unmatched data",
)  # fmt: skip


def _svg(body: str) -> bytes:
    return f"<svg {SVG_NS}>\n{body}\n</svg>\n".encode()


def _dxf(body: str) -> bytes:
    return ("0\nSECTION\n2\nENTITIES\n" + body + "0\nENDSEC\n0\nEOF\n").encode()


MALFORMED = [
    (_svg("<path d='M 0 0 L nan 0 L 10 10'/>"), "svg", ("<path> at line 2", "finite")),
    (_svg("<path d='M 0 0 L 1e308 0 L 10 10'/>"), "svg", ("1e308", "far larger")),
    (_svg("<path d='M 0 0 A 1e-300 1e-300 0 0 1 1e-300 0'/>"), "svg", ("1e-300", "too small")),
    (_svg("<path d='M 0 0 L 10 0 C 1 2 3'/>"), "svg", ("'C' command", "cut short")),
    (_svg("<path d='M 0 0 A 5 5 0 2 1 9 9'/>"), "svg", ("arc flag", "not 0 or 1")),
    (_svg("<path d='1 2 3 4'/>"), "svg", ("starts with '1 2 3 4'", "move")),
    (_svg("<path d='Z'/>"), "svg", ("must start with a move",)),
    (_svg("<circle cx='5' cy='5' r='nan'/>"), "svg", ("<circle>", "r is 'nan'", "finite")),
    (_svg("<circle cx='5' cy='5'/>"), "svg", ("<circle>", "no r")),
    (_svg("<rect x='a' y='0' width='5' height='5'/>"), "svg", ("<rect>", "x is 'a'")),
    (_svg("<line x1='0' y1='0' x2='3furlong' y2='0'/>"), "svg", ("x2 is '3furlong'", "CSS unit")),
    (_svg("<polyline points='0,0 a,b 5,5'/>"), "svg", ("<polyline>", "'a', not a number")),
    (_svg("<polygon points='0,0 5'/>"), "svg", ("<polygon>", "3 numbers", "pairs")),
    (_svg("<path transform='rotate(abc)' d='M 0 0 L 9 0'/>"), "svg", ("rotate(…)", "'abc'")),
    (_svg("<path transform='scale(nan)' d='M 0 0 L 9 0'/>"), "svg", ("scale(…)", "finite")),
    (_svg("<path transform='matrix(1,2)' d='M 0 0 L 9 0'/>"), "svg", ("2 numbers, expected 6",)),
    (b"<svg><path d='M 0", "svg", ("not valid xml at line 1", "attribute")),
    (b"<svg><path></svg>", "svg", ("closing tag does not match",)),
    (b"<svg>&x</svg>", "svg", ("bare '&'",)),
    (b"<svg/><x/>", "svg", ("more after the last closing tag",)),
    (b"<?xml vers", "svg", ("declaration is malformed",)),
    (b"0\nSECTION\n2\nENTITIES\n0\nLINE\n10\n", "dxf", ("odd number of lines",)),
    (b"0\nSECTION\n2\nENTITIES\n0\nLINE\n10\n0\n20\n0\n", "dxf", ("not closed by endsec",)),
    (_dxf("0\nLINE\n10\ninf\n20\n0\n11\n9\n21\n0\n"), "dxf", ("line 8", "finite")),
    (_dxf("0\nCIRCLE\n10\n0\n20\n0\n40\n1e300\n"), "dxf", ("radius (group 40)", "far larger")),
    (_dxf("0\nCIRCLE\n10\n0\n20\n0\n"), "dxf", ("circle at line 6", "no radius")),
    (_dxf("0\nARC\n10\n0\n20\n0\n40\n5\n50\nnan\n51\n9\n"), "dxf", ("start angle", "finite")),
    (_dxf("0\nLWPOLYLINE\n90\n2\n70\nabc\n10\n0\n20\n0\n"), "dxf", ("flags", "whole number")),
    (_dxf("0\nLWPOLYLINE\n90\n2\n10\n0\n20\n0\n42\nabc\n10\n5\n20\n0\n"), "dxf", ("bulge",)),
    (_dxf("0\nLWPOLYLINE\n90\n3\n10\n0\n20\n0\n10\n5\n"), "dxf", ("2 x values but 1 y",)),
    (_dxf("0\nSPLINE\n71\n3\n"), "dxf", ("spline at line 6", "control points")),
    (
        _dxf(
            "0\nSPLINE\n71\n3\n"
            + "40\n0\n" * 4
            + "40\n1\n" * 3
            + "10\n0\n20\n0\n10\n1\n20\n2\n10\n2\n20\n-1\n"
        ),
        "dxf",
        ("7 knots for 3 control points",),
    ),
    (
        _dxf("0\nLWPOLYLINE\n90\n2\n70\n0\n10\n0\n20\n0\n42\n1e300\n10\n5\n20\n0\n"),
        "dxf",
        ("bulge (group 42)", "far larger"),
    ),
    (
        b"0\nSECTION\n2\nHEADER\n9\n$INSUNITS\n70\nabc\n0\nENDSEC\n"
        + _dxf("0\nLINE\n10\n0\n20\n0\n11\n9\n21\n0\n"),
        "dxf",
        ("$insunits is 'abc'",),
    ),
    (_dxf("abc\nLINE\n10\n0\n"), "dxf", ("line 5", "group code 'abc'")),
]


@pytest.mark.parametrize(("data", "ftype", "words"), MALFORMED, ids=lambda v: str(v)[:40])
def test_malformed_drawing_names_the_problem_not_the_library(data, ftype, words):
    msg = err(data, filetype=ftype, name="part")  # the designer's way: the stem and the type
    assert msg.startswith(f"part.{ftype}: "), msg
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)
    for t in LIBRARY_TEXT:
        assert t not in msg.lower(), (t, msg)
    assert len(msg) < 350, msg


def test_messages_start_with_the_file_name(tmp_path):
    p = tmp_path / "bad part.csv"
    p.write_text("x_mm,y_mm\n800,0\nabc,0\n")
    with pytest.raises(ContourError, match=r"^bad part\.csv: CSV line 3: x value 'abc'"):
        load_contour(p)
    with pytest.raises(ContourError, match=r"^upload\.CSV: CSV line 3"):
        load_contour(p.read_bytes(), name="upload.CSV")
    assert err(p.read_bytes(), filetype="csv").startswith("CSV line 3")  # no name: none given
    with pytest.raises(ContourError, match=r"contour file not found: .*missing\.csv$"):
        load_contour(tmp_path / "missing.csv")  # named once
    with pytest.raises(ContourError, match="is a folder, not a contour file"):
        load_contour(tmp_path)


@pytest.mark.parametrize(
    ("data", "ftype", "says"),
    [
        ("x_mm,y_mm\n800,0\n".encode("utf-16"), "csv", "UTF-16 text"),
        ("x_mm,y_mm\n800,0\n".encode("utf-16-le"), "csv", "UTF-16 text"),  # no byte-order mark
        ("x_mm,y_mm\n800,0\n9\xe9,0\n".encode("latin-1"), "csv", "not UTF-8 text (line 3"),
        (_svg("<title>caf\xe9</title>").decode().encode("latin-1"), "svg", "not UTF-8"),
        (bytes(64), "csv", "binary data"),  # zeros are binary, not UTF-16
        (b"x_mm,y_mm\n800,0\n" + b"9" * 5000 + b",0\n", "csv", "999…; every coordinate"),
    ],
)
def test_encodings_and_long_cells_are_named_briefly(data, ftype, says):
    msg = err(data, filetype=ftype)
    assert says in msg and len(msg) < 300, msg


def test_bad_drawings_print_nothing_and_warn_nothing(capsys):
    import warnings

    cases = [
        (_dxf("0\nINSERT\n2\nNOPE\n10\n0\n20\n0\n"), "dxf"),  # trimesh logs a traceback
        (_svg("<path d='M 0 0 A 0 0 0 0 1 10 10'/>"), "svg"),  # numpy: invalid value in divide
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for data, ftype in cases:
            with contextlib.suppress(ContourError):
                load_contour(data, filetype=ftype)
    out = capsys.readouterr()
    assert out.err == "" and out.out == ""


@pytest.mark.parametrize(
    ("insunits", "measurement", "unit", "note"),
    [
        (None, 0, 0.0254, "$MEASUREMENT = 0"),  # imperial: inches (as single_arc.dxf)
        (None, 1, 1e-3, "$MEASUREMENT = 1"),  # metric: millimetres
        (None, None, 1e-3, "read in mm"),  # nothing said: millimetres, and a note says so
        (4, 0, 1e-3, None),  # $INSUNITS first
    ],
)
def test_dxf_units_insunits_then_measurement_then_mm_with_a_note(insunits, measurement, unit, note):
    data = _dxf_lines([((0, 0), (2, 0)), ((2, 0), (2, 5))], insunits)
    if measurement is not None:
        data = data.replace(
            b"HEADER\n", f"HEADER\n9\n$MEASUREMENT\n70\n{measurement}\n".encode(), 1
        )
    r = read_contour(data, filetype="dxf", placement=Placement((0.9, 0.0)), drawing=KEEP_ALL)
    assert r.unit_m == unit and r.contour.length == pytest.approx(7 * unit)
    units = [n for n in r.notes if "unit" in n.lower() or "MEASUREMENT" in n or "INSUNITS" in n]
    if note is None:
        assert not any("$MEASUREMENT" in n for n in r.notes), r.notes
    else:
        assert any(note in n for n in units), r.notes
