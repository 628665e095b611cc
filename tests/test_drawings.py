"""Drawings read as they were drawn (docs/drawings.md): SVG sizes as CSS defines them, every
element's transforms, every entity or its name, the chord tolerance, strays skipped and named,
layers, the unit override. The fixtures are our own (tests/data/drawings/, see its
make_fixtures.py); the exact sizes below are worked out by hand from each file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mmlib.design import DrawingOptions, DrawingUnits
from mmlib.io.contour_io import read_contours
from mmlib.stages.contour import ContourError

DATA = Path(__file__).parent / "data" / "drawings"
PX_MM = 25.4 / 96
ALL = DrawingOptions(min_length_m=0.0)
TOL_MM = DrawingOptions().chord_tol_m * 1e3


def _read(name: str, drawing: DrawingOptions | None = None):
    return read_contours(DATA / name, as_drawn=True, drawing=drawing)


def _size_mm(c) -> np.ndarray:
    lo, hi = c.bounds()
    return (hi - lo) * 1e3


@pytest.mark.parametrize(
    ("name", "size_mm", "why"),
    [
        ("px_viewbox.svg", (100 * 756 / 100 * PX_MM, 50 * 756 / 100 * PX_MM), 'width="756px"'),
        ("px_no_viewbox.svg", (378 * PX_MM, 378 * PX_MM), "no viewBox: user units are px"),
        ("unitless.svg", (460 * 2 * PX_MM, 220 * 2 * PX_MM), "unitless: px, 96 px/in"),
        ("meet.svg", (80.0, 80.0), "1 user unit = 1 mm"),
        ("aspect.svg", (200.0, 100.0), "2 mm across, 1 mm down"),
        ("width_only.svg", (50.0, 30.0), "1 user unit = 0.5 mm"),
    ],
)
def test_svg_sizes_as_css_defines_them(name, size_mm, why):
    cs, r = _read(name)
    np.testing.assert_allclose(_size_mm(cs[0]), size_mm, atol=1e-6)
    assert r.notes[0].startswith("drawing ") and why in r.notes[0], r.notes[0]


@pytest.mark.parametrize(
    ("size", "why"),
    [
        ('width="100mm" height="20mm"', 'from height="20mm" (mm) over a viewBox 10 tall: 1 user unit = 2 mm'),
        ('height="20mm"', 'from height="20mm" (mm) over a viewBox 10 tall: 1 user unit = 2 mm'),
        ('width="100mm"', 'from width="100mm" (mm) over a viewBox 10 wide: 1 user unit = 10 mm'),
        ('width="1e308mm" height="10mm"', 'from height="10mm" (mm) over a viewBox 10 tall'),
    ],
)  # fmt: skip
def test_the_size_note_names_the_side_the_viewbox_takes_its_scale_from(tmp_path, size, why):
    """meet takes the smaller of the two scales: the note named the width where the height
    set it, and a viewBox "wide" where it was its height."""
    f = tmp_path / "u.svg"
    f.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" {size} viewBox="0 0 10 10">'
                 '<rect x="1" y="1" width="5" height="5" stroke="red" fill="none"/></svg>')  # fmt: skip
    _, r = read_contours(f, as_drawn=True, drawing=ALL)
    assert any(why in n for n in r.notes), r.notes


def test_every_element_kind_under_nested_transforms():
    cs, _ = _read("transforms.svg")
    by = {c.source: c for c in cs}
    want = {
        "circle id=flat": (120.0, 40.0),  # r 40 under scale(1.5, 0.5): an ellipse
        "ellipse id=tilted": (
            2 * math.hypot(30 * math.cos(math.pi / 6), 10 * math.sin(math.pi / 6)),
            2 * math.hypot(30 * math.sin(math.pi / 6), 10 * math.cos(math.pi / 6)),
        ),
        "rect id=sheared": (40 + 20 * math.tan(math.radians(20)), 20.0),
        "polygon id=turned": (10.0, 30.0),  # turned by a quarter
        "polyline id=zig": (30.0, 20.0),
        "line id=bar": (50.0, 0.0),
    }
    for src, size in want.items():
        # curves as chords within the chord tolerance (4 µm): a box short by at most that
        np.testing.assert_allclose(_size_mm(by[src]), size, atol=2 * TOL_MM, err_msg=src)
    # the flattened circle's perimeter is the ellipse's (Ramanujan's second formula, 1e-7)
    a, b = 60.0, 20.0
    h = ((a - b) / (a + b)) ** 2
    ellipse = math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))
    assert by["circle id=flat"].length * 1e3 == pytest.approx(ellipse, rel=1e-5)


def test_unit_override_reads_user_units_as_given():
    cs, r = _read("unitless.svg", DrawingOptions(units=DrawingUnits.MM))
    np.testing.assert_allclose(_size_mm(cs[0]), (460.0, 220.0), atol=1e-9)
    assert "the unit given, 1 unit = 1 mm (the file's width" in r.notes[0], r.notes[0]
    cs, r = _read("unitless.svg", DrawingOptions(units=DrawingUnits.PX72))
    assert "the unit given, 1 unit = 0.352778 mm (px72)" in r.notes[0], r.notes[0]
    np.testing.assert_allclose(_size_mm(cs[0]), (460 * 25.4 / 72, 220 * 25.4 / 72), atol=1e-9)
    cs, _ = _read("strays.dxf", DrawingOptions(units=DrawingUnits.MM))  # inches said: mm used
    np.testing.assert_allclose(_size_mm(cs[0]), (100 / 25.4, 60 / 25.4), atol=1e-9)


def test_svg_layers_not_marked_kinds_and_a_stray():
    cs, r = _read("entities.svg")
    assert [(c.source, c.layer) for c in cs] == [
        ("ellipse id=oval", "#ff0000"),
        ("path id=slot", "#ff0000"),
        ("path id=wave", "#0000ff"),
    ]
    assert "not marked (no lines to follow): 2 text, 1 image" in r.notes
    stray = next(n for n in r.notes if n.startswith("skipped"))
    assert "1 contour shorter than 1 mm: path id=dot at (170.2, -100.0) mm, 0.400 mm" in stray
    np.testing.assert_allclose(_size_mm(cs[0]), (60.0, 30.0), atol=1e-6)
    # an inscribed polygon of sagitta e is short of an arc of radius R by about e / 3R of it
    assert cs[1].length * 1e3 == pytest.approx(80 + 2 * math.pi * 10, abs=2e-2)


def test_dxf_entities_layers_and_not_marked():
    cs, r = _read("entities.dxf")
    assert [(c.source.split(" #")[0], c.layer) for c in cs] == [
        ("CIRCLE", "CUT"),
        ("ELLIPSE", "CUT"),
        ("ELLIPSE", "ENGRAVE"),
        ("ARC", "ENGRAVE"),
        ("LWPOLYLINE", "CUT"),
        ("SPLINE", "ENGRAVE"),
    ]
    assert "not marked (no lines to follow): 1 HATCH, 1 POINT, 2 TEXT" in r.notes
    circle, ellipse, half, _, slot, _ = cs
    a, b = math.hypot(30, 10), 0.4 * math.hypot(30, 10)
    t = math.atan2(10, 30)
    np.testing.assert_allclose(
        _size_mm(ellipse),
        (2 * math.hypot(a * math.cos(t), b * math.sin(t)),
         2 * math.hypot(a * math.sin(t), b * math.cos(t))),
        atol=2 * TOL_MM,
    )  # fmt: skip
    np.testing.assert_allclose(_size_mm(half), (12.5, 50.0), atol=1e-3)  # half of 25 × 12.5
    assert circle.closed and ellipse.closed and not half.closed
    assert slot.closed and slot.length * 1e3 == pytest.approx(80 + 2 * math.pi * 10, abs=2e-2)
    np.testing.assert_allclose(_size_mm(slot), (60.0, 20.0), atol=1e-4)


def test_blocks_inserted_with_their_transforms():
    cs, _ = _read("block.dxf")
    np.testing.assert_allclose(_size_mm(cs[0]), (20.0, 20.0), atol=1e-9)
    c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    np.testing.assert_allclose(
        _size_mm(cs[1]), (40 * c30 + 10 * s30, 40 * s30 + 10 * c30), atol=1e-9
    )
    assert cs[1].length == pytest.approx(0.100)
    assert cs[1].source.startswith("LWPOLYLINE in INSERT #")


def test_what_cad_hides_is_not_marked_and_is_named():
    """Layers that are off or frozen and invisible entities are neither shown nor plotted by
    CAD: construction lines were marked. A block's layer-"0" entities take the layer of the
    INSERT that places it (and hide with it when that layer is off), its entities on layers of
    their own keep them; a block placed on a frozen layer hides whole."""
    cs, r = _read("hidden.dxf")
    got = sorted((c.source.split(" #")[0], c.layer) for c in cs)
    assert got == sorted([("LWPOLYLINE", "CUT"), ("CIRCLE in INSERT", "CUT"),
                          ("LWPOLYLINE in INSERT", "MARK"), ("LWPOLYLINE in INSERT", "MARK")])  # fmt: skip
    lo, hi = (
        np.min([c.bounds()[0] for c in cs], axis=0),
        np.max([c.bounds()[1] for c in cs], axis=0),
    )
    np.testing.assert_allclose((hi - lo) * 1e3, (100.0, 60.0), atol=1e-9)  # not the off line's
    note = next(n for n in r.notes if n.startswith("not marked (hidden in the drawing"))
    for part in ("1 LINE on the off layer 'CONSTR'", "1 CIRCLE on the off layer 'CONSTR'",
                 "1 CIRCLE on the frozen layer 'FROZEN'", "1 INSERT on the frozen layer 'FROZEN'",
                 "1 invisible CIRCLE"):  # fmt: skip
        assert part in note, note


def test_an_svg_symbol_is_drawn_where_it_is_used_and_hidden_shapes_are_counted():
    """A <symbol> is drawn only where a <use> places it: an unused one was marked, a used one
    twice (once where it stands). Shapes hidden by display none on a group (which svgelements
    leaves out without a word), opacity 0 and visibility hidden are all counted."""
    cs, r = _read("symbols.svg")
    assert len(cs) == 2
    square, hole = sorted(cs, key=lambda c: -c.length)
    np.testing.assert_allclose(_size_mm(square), (80.0, 80.0), atol=1e-6)
    np.testing.assert_allclose(_size_mm(hole), (8.0, 8.0), atol=2 * TOL_MM)
    np.testing.assert_allclose(np.mean(hole.bounds(), axis=0) - square.bounds()[0],
                               (0.040, 0.040), atol=1e-6)  # fmt: skip  # at (50, 50) mm
    assert "not marked (no lines to follow): 3 hidden shape" in r.notes


def test_strays_are_skipped_and_named_not_a_refusal():
    cs, r = _read("strays.dxf")
    assert len(cs) == 2  # the plate and its hole
    np.testing.assert_allclose(_size_mm(cs[0]), (100.0, 60.0), atol=1e-9)
    note = next(n for n in r.notes if n.startswith("skipped"))
    assert note.startswith("skipped 2 contours shorter than 1 mm: LINE #")
    assert "0.500 mm" in note and "ARC #" in note and "0.200 mm" in note
    assert len(_read("strays.dxf", ALL)[0]) == 4  # --min-length 0 keeps them
    assert len(_read("strays.dxf", DrawingOptions(min_length_m=0.4e-3))[0]) == 3


def test_a_drawing_of_strays_only_is_refused_with_the_way_out():
    data = (DATA / "entities.svg").read_bytes()
    with pytest.raises(ContourError, match="every contour of the drawing is shorter than"):
        read_contours(data, filetype="svg", drawing=DrawingOptions(min_length_m=0.5))


@pytest.mark.parametrize("tol_m", [4e-6, 1e-5, 1e-4])
def test_curves_within_the_chord_tolerance_and_the_deviation_said(tol_m):
    cs, _ = _read("entities.dxf", DrawingOptions(chord_tol_m=tol_m))
    circle = cs[0]  # r 20 mm at (0, 0)
    p = circle.path_points
    mid = 0.5 * (p[1:] + p[:-1])
    dev = 0.020 - np.linalg.norm(mid, axis=1)
    assert dev.max() <= tol_m * (1 + 1e-9)
    assert 0.2 * tol_m < circle.chord_dev_m <= tol_m
    assert circle.chord_dev_m == pytest.approx(dev.max(), rel=1e-6)
    for c in cs:
        assert 0.0 < c.chord_dev_m <= tol_m


def test_default_chord_tolerance_keeps_the_drawing_within_5_um():
    assert DrawingOptions().chord_tol_m < 5e-6
    cs, _ = _read("transforms.svg")
    assert max(c.chord_dev_m for c in cs) < 5e-6


def test_packaged_plate_is_a_dxf_ezdxf_reads_with_its_layers():
    """The example plate goes through ezdxf (no fallback reader, no layers lost): ezdxf's own
    loader and audit take it as it is, and its two layers come in as the contours' layers."""
    import ezdxf

    plate = Path(__file__).parents[1] / "assets" / "contours" / "plate.dxf"
    doc = ezdxf.readfile(plate)
    assert not doc.audit().has_errors
    assert doc.units == 4  # mm
    contours, report = read_contours(plate, as_drawn=True)
    assert not any("trimesh" in n for n in report.notes), report.notes
    assert [c.layer for c in contours] == ["outline", "slot"]
    sizes = [_size_mm(c) for c in contours]
    np.testing.assert_allclose(sizes, [[240.0, 160.0], [100.0, 20.0]], atol=1e-6)
    perimeters = [640 + 40 * math.pi, 160 + 20 * math.pi]  # the arcs within the chord tolerance
    np.testing.assert_allclose([c.length * 1e3 for c in contours], perimeters, atol=0.01)


def test_a_line_drawn_twice_is_two_contours_the_job_marks_once():
    """Two identical lines (as svgpathtools' groups.svg has them) are not joined end to end
    into one line drawn there and back: each is a contour, the job names the repeat."""
    from mmlib.analysis.job import duplicates

    line = '<path d="M 150,200 l -50,25" stroke="black"/>'
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="365mm" height="365mm" '
           f'viewBox="0 0 365 365"><g transform="scale(1.25)">{line}<g>{line}</g></g>'
           '<path d="M 10,10 l 40,0" stroke="black"/></svg>').encode()  # fmt: skip
    contours, _ = read_contours(svg, name="twice.svg", filetype="svg", as_drawn=True)
    assert len(contours) == 3
    assert [round(c.length * 1e3, 6) for c in contours[:2]] == [
        round(1.25 * math.hypot(50, 25), 6)
    ] * 2
    assert duplicates(contours) == [(0, 1)]
