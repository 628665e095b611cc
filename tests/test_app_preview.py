"""The job preview without a browser: labels laid out where none overlaps, the Job panel's order
in a line, the nearest contour to a click, download names, plurals, exact placement notes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mmdesigner.labels import box_size, overlapping, place_labels, text_em
from mmdesigner.panels.contour import fits_hint, free_width, top_distance
from mmdesigner.panels.export import download_stem
from mmdesigner.panels.job import job_html, order_text, plural, speed_capped
from mmdesigner.scene import _band, nearest_contour

from mmlib.analysis.job import job_visits, plan_job
from mmlib.design import Params, Placement, Source
from mmlib.io.contour_io import read_contour
from mmlib.model.params import RobotParams
from mmlib.stages.contour import Contour

# Chromium's advance widths of Liberation Sans (the face the page's font stack falls on here),
# at 64 px, measured with canvas measureText: the estimate must never be narrower
CHROMIUM_64PX = {"0": 35.59375, ":": 17.78125, "#": 35.59375, " ": 17.78125, "W": 60.40625,
                 "M": 53.3125, "A": 42.6875, "I": 17.78125}  # fmt: skip


def test_label_widths_are_never_narrower_than_chromiums():
    for ch, px in CHROMIUM_64PX.items():
        assert text_em(ch) >= px / 64.0 - 1e-9, ch
    assert text_em("137: #201") >= 284.71875 / 64.0  # measured as one string
    w, h = box_size("1", 0.01)
    assert w == pytest.approx((0.56 + 0.225) * 0.01) and h == pytest.approx(1.35 * 0.01)


@settings(max_examples=40)
@given(
    pts=st.lists(st.tuples(st.floats(0.0, 0.2), st.floats(0.0, 0.2)), min_size=1, max_size=60),
    h=st.floats(0.002, 0.02),
)
def test_placed_labels_never_overlap(pts, h):
    texts = [f"{k + 1}: #{k}" for k in range(len(pts))]
    placed = place_labels(np.array(pts), texts, h)
    boxes = [q.box for q in placed if q is not None]
    assert overlapping(boxes) == []
    assert placed[0] is not None  # the first always finds room: nothing is placed before it
    for q, p, t in zip(placed, pts, texts, strict=True):
        if q is None:
            continue
        w, ht = box_size(t, h)
        x0, y0, x1, y1 = q.box
        assert x1 - x0 == pytest.approx(w) and y1 - y0 == pytest.approx(ht)
        # its box touches a gap's distance from its point, or is centred in its contour
        assert min(abs(x0 - p[0]), abs(x1 - p[0])) <= 0.16 * h


def test_labels_keep_off_other_contours_and_in_bounds_the_forced_one_shown():
    h = 0.01
    # label 0's point sits among another contour's points all round: no room, unless forced
    ring = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 64)]) * 0.03
    clutter = np.vstack([ring * r for r in np.linspace(0.1, 1.0, 12)])
    owners = np.full(len(clutter), 1)
    pts = np.array([[0.0, 0.0], [0.5, 0.5]])
    got = place_labels(pts, ["1: #0", "2: #1"], h, keep_clear=clutter, owners=owners)
    assert got[0] is None and got[1] is not None
    got = place_labels(pts, ["1: #0", "2: #1"], h, keep_clear=clutter, owners=owners, forced=[0])
    assert got[0] is not None
    # bounds: a label that would leave the framed box is not drawn
    got = place_labels(pts, ["1: #0", "2: #1"], h, bounds=(-0.1, -0.1, 0.3, 0.3))
    assert got[0] is not None and got[1] is None
    # a box already there (a corner letter) is kept clear of
    x0, y0, x1, y1 = place_labels(pts[:1], ["1: #0"], h)[0].box
    again = place_labels(pts[:1], ["1: #0"], h, taken=[(x0, y0, x1, y1)])[0]
    assert again is not None and overlapping([again.box, (x0, y0, x1, y1)]) == []


def test_priority_decides_who_gets_a_crowded_spot():
    pts = np.zeros((5, 2))  # five labels at one point: four corners of it, then none
    got = place_labels(pts, [str(k) for k in range(5)], 0.01, priority=[4, 3, 2, 1, 0])
    assert got[0] is None and all(q is not None for q in got[1:])


def _dense(n: int = 12) -> list[Contour]:
    """A plate with a grid of n × n small square holes (mm → m), as a tray with many pockets."""
    out = [Contour(np.array([[0, 0], [200, 0], [200, 200], [0, 200]]) * 1e-3 + [0.9, -0.1],
                   closed=True)]  # fmt: skip
    for i in range(n):
        for j in range(n):
            x, y = 10 + i * 15, 10 + j * 15
            sq = np.array([[x, y], [x + 2, y], [x + 2, y + 2], [x, y + 2]]) * 1e-3 + [0.9, -0.1]
            out.append(Contour(sq, closed=True))
    return out


def test_job_visits_are_the_plans_order():
    robot = RobotParams()
    p = Params.defaults(robot)
    cs = _dense(3)
    v = job_visits(cs, p, robot)
    jr = plan_job(cs, p, robot)
    assert [(a.index, a.entry_s, a.reverse) for a in v] == [
        (b.index, b.entry_s, b.reverse) for b in jr.visits
    ]
    assert job_visits([*cs, cs[1]], p, robot) == v  # a repeat is left out, as the plan does


def test_job_panel_says_the_order_in_a_line():
    order = list(range(383))[::-1]
    s = {"n_contours": 383, "n_contours_drawn": 383, "order": order, "job_order": "auto",
         "entries": "auto", "duration_s": 17.4, "v_const_m_s": 0.53,
         "v_const_by_contour_m_s": [0.53] * 380 + [0.41, 0.53, 0.42]}  # fmt: skip
    text = job_html(s)
    assert "first #382, last #0" in text and "383 contours" in text
    # the levels are in marking order: the 381st and 383rd marked are contours 2 and 0
    assert "2 contours, #2 at 0.410 m/s, #0 at 0.420 m/s" in text
    assert 'data-slower="2,0"' in text
    assert "→" not in text and "#200" not in text  # not every id
    assert len(text) < 3000
    assert order_text([5]) == "#5 alone"
    assert plural(1, "contour") == "1 contour" and plural(2, "contour") == "2 contours"
    assert "1 contour<" in job_html(dict(s, n_contours=1, n_contours_drawn=1, order=[0]))


def test_speed_capped_note():
    assert speed_capped({"speed_cap_m_s": 0.53, "v_const_m_s": 0.53}) is None
    assert speed_capped({"speed_cap_m_s": None, "v_const_m_s": 1.05}) is None
    note = speed_capped({"speed_cap_m_s": 5.0, "v_const_m_s": 1.0512})
    assert note is not None and "5 m/s" in note and "1.051 m/s" in note


def test_a_click_picks_the_nearest_contour_and_the_band_covers_every_line():
    cs = _dense(2)
    assert nearest_contour(cs, np.array([0.9 + 0.011, -0.1 + 0.0105])) == 1  # on hole (0,0)
    assert nearest_contour(cs, np.array([0.9 + 0.1, -0.1 + 0.0002])) == 0  # on the plate
    verts, faces = _band(cs, 0.001)
    assert faces.max() < len(verts) and len(faces) == 2 * len(verts) // 4
    for c in cs:  # every contour's vertices lie on the band
        for q in c.points:
            tri = verts[faces][:, :, :2]
            a, b, cc = tri[:, 0], tri[:, 1], tri[:, 2]

            def cross(u, v, w):
                return (v[:, 0] - u[:, 0]) * (w[1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (
                    w[0] - u[:, 0]
                )

            d1, d2, d3 = cross(a, b, q), cross(b, cc, q), cross(cc, a, q)
            inside = ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
            assert inside.any()


def test_the_framed_view_fills_the_free_canvas():
    cam = SimpleNamespace(image_width=976, image_height=800, fov=np.radians(75.0))
    assert free_width(976) == pytest.approx(636.0)
    d, px_per_m = top_distance(cam, (0.42, 0.44))
    f = 400 / np.tan(np.radians(37.5))
    assert px_per_m == pytest.approx(f / d)
    assert 0.42 * px_per_m == pytest.approx(0.86 * 636.0)  # the width binds at 1280 × 800
    hi = SimpleNamespace(image_width=2 * 976, image_height=1600, fov=np.radians(75.0))
    assert top_distance(hi, (0.42, 0.44))[1] == pytest.approx(px_per_m)  # a 2× screen


def test_download_names_follow_the_drawing():
    c = Contour(np.array([[0.9, 0.0], [1.0, 0.0], [1.0, 0.1]]))
    assert download_stem(SimpleNamespace(source=Source("svg", "star.svg"), contour=c)) == "star"
    odd = SimpleNamespace(source=Source("dxf", "my part (2).dxf"), contour=c)
    assert download_stem(odd) == "my_part_2"
    assert download_stem(SimpleNamespace(source=Source("drawn", "drawn"), contour=c)) == "drawn"


SQUARE_SVG = b"""<svg xmlns="http://www.w3.org/2000/svg" width="37.3mm" height="21.1mm"
 viewBox="0 0 37.3 21.1"><rect x="0" y="0" width="37.3" height="21.1" fill="none"
 stroke="black"/></svg>"""


def test_the_automatic_placement_note_is_exact():
    """Typing the note's offset back gives the same placement, to the bit."""
    robot = RobotParams()
    lc = read_contour(SQUARE_SVG, name="sq", filetype="svg", robot=robot)
    note = next(n for n in lc.notes if n.startswith("placed with its centre at"))
    x_mm, y_mm = (float(v) for v in note.split("(")[1].split(")")[0].split(","))
    assert lc.placement is not None and lc.placement.offset_m == (x_mm / 1e3, y_mm / 1e3)
    typed = read_contour(SQUARE_SVG, name="sq", filetype="svg", robot=robot,
                         placement=Placement((x_mm / 1e3, y_mm / 1e3)))  # fmt: skip
    assert np.array_equal(typed.contour.points, lc.contour.points)


def test_the_fit_hint_does_not_ask_for_another_upload():
    hint = fits_hint(Placement((0.9, 0.0), 0.0, 4.0), 2.0)
    assert "scale 2 fits" in hint and "upload" not in hint
