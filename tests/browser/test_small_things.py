"""Smaller behaviours, each in the browser: the Example dropdown picks its example again
after an upload, the upload dialog offers contour files only, the spot-error chart ticks every
decade, each label its own value, with its top label inside the chart, and a drawing too large
is refused with the scale that fits, which "Fit into reach" applies."""

from __future__ import annotations

import itertools

import pytest
from mmdesigner.panels.contour import NO_EXAMPLE, UPLOAD_TYPES

from mmlib.resources import REFERENCE_CONTOUR
from mmlib.stages.workspace import geometry_problem

from .harness import choose, idle, notifications, only_tab, press, wait_until

pytestmark = pytest.mark.browser

TRI_CSV = b"x_mm,y_mm\n1000,200\n1060,200\n1030,250\n"
JS_ERROR_AXIS = """() => {
  const cs = Object.values(window.__viserTestpoints.uplots).map(t => t.chart);
  const u = cs.find(c => c.series.some(s => s.label === 'unsplit (mm)'));
  const y = u.axes[1];
  const shown = i => y._values[i] !== null && y._values[i] !== '';
  const labelled = y._splits.filter((v, i) => shown(i));
  const texts = y._values.filter((t, i) => shown(i));
  return {labelled, texts, min: u.scales.y.min, top: u.bbox.top, font: parseFloat(y.font[1] || 12)};
}"""


def wide_svg(w_mm: float, h_mm: float) -> bytes:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w_mm}mm" height="{h_mm}mm" '
        f'viewBox="0 0 {w_mm} {h_mm}"><path d="M 0 0 H {w_mm} V {h_mm} H 0 Z" fill="none" '
        'stroke="black"/></svg>'
    ).encode()


def upload(page, name: str, data: bytes, mime: str = "text/csv") -> None:
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": name, "mimeType": mime, "buffer": data}]
    )


def test_the_example_shown_can_be_picked_again_after_an_upload(server, page):
    tab = only_tab(server)
    idle(tab)
    accept = page.locator("input[type=file]").first.get_attribute("accept")
    assert accept == UPLOAD_TYPES and ".dxf" in accept and "*" not in accept
    g = tab.worker.generation
    upload(page, "tri.csv", TRI_CSV)
    wait_until(lambda: tab.state.source.filename == "tri.csv", 30, "the upload")
    wait_until(lambda: tab.contour_panel.example.value == NO_EXAMPLE, 10, "the dropdown cleared")
    idle(tab)
    assert tab.pacer.wait_idle()
    choose(page, "Example", REFERENCE_CONTOUR.name)  # the one it showed before
    wait_until(
        lambda: tab.state.source.filename == REFERENCE_CONTOUR.name and tab.worker.generation > g,
        30,
        "the reference example again",
    )
    idle(tab)


def test_error_chart_ticks_every_decade_and_its_top_label_fits(server, page):
    tab = only_tab(server)
    idle(tab)
    page.wait_for_function(
        "() => Object.keys((window.__viserTestpoints || {}).uplots || {}).length >= 4"
    )
    ax = page.evaluate(JS_ERROR_AXIS)
    s = [v for v in ax["labelled"] if v > 0]
    assert len(s) >= 3, ax
    ratios = [b / a for a, b in itertools.pairwise(s)]
    assert all(r == pytest.approx(10.0, rel=1e-6) for r in ratios), ax  # labels a decade apart
    assert ax["top"] >= ax["font"] / 2, ax  # room above the plot for the top tick's label
    # each label reads its own value (uPlot's three decimals showed the 1e-4 mm floor as "0")
    assert ax["labelled"][0] == pytest.approx(ax["min"], rel=1e-9), ax
    for v, text in zip(ax["labelled"], ax["texts"], strict=True):
        assert float(text.replace(",", "")) == pytest.approx(v, rel=1e-9), ax


def test_too_large_a_drawing_is_refused_with_the_scale_that_fits_and_fit_into_reach(server, page):
    tab = only_tab(server)
    idle(tab)
    with notifications(tab) as seen:
        before = tab.state
        upload(page, "wide.svg", wide_svg(2400, 300), "image/svg+xml")
        wait_until(lambda: seen, 30, "the refusal")
        title, body, error = seen[0]
        assert error and body.startswith("wide.svg: unreachable:") and "fits" in body, body
        scale = float(body.split("scale ")[-1].split(" fits")[0])
        assert 0.3 < scale < 0.7 and tab.state is before
        fit = page.get_by_role("button", name="Fit into reach")
        if not fit.is_visible():
            page.get_by_text("Placement (SVG/DXF)", exact=True).first.click()
        g = tab.worker.generation
        press(fit, lambda: tab.state.source.filename == "wide.svg", "the drawing placed")
        wait_until(lambda: tab.worker.generation > g, 30, "the drawing computed")
        # the scale the refusal proposed is the one Fit into reach applies
        assert tab.state.placement.scale == scale
        assert geometry_problem(tab.state.contour, tab.robot) is None
        assert float(tab.contour_panel.pl_scale.text) == tab.state.placement.scale
        idle(tab)
        # the fit was that drawing's: the next one comes in at the scale before it, as drawn
        g = tab.worker.generation
        upload(page, "small.svg", wide_svg(200, 100), "image/svg+xml")
        wait_until(lambda: tab.state.source.filename == "small.svg", 30, "the next drawing")
        assert tab.state.placement.scale == 1.0
        assert float(tab.contour_panel.pl_scale.text) == 1.0
        wait_until(lambda: tab.worker.generation > g, 30, "the next drawing computed")
        idle(tab)


def two_parts_svg() -> bytes:
    """A 3.2 m wide drawing of two parts: a job too large for the reach."""
    return (
        b'<svg xmlns="http://www.w3.org/2000/svg" width="3200mm" height="300mm" '
        b'viewBox="0 0 3200 300"><path d="M 0 0 H 1200 V 300 H 0 Z" fill="none" stroke="black"/>'
        b'<path d="M 2000 0 H 3200 V 300 H 2000 Z" fill="none" stroke="black"/></svg>'
    )


def test_too_large_a_job_is_refused_with_the_scale_that_fits_every_part(server, page):
    """A drawing of several contours out of reach: the refusal proposes the scale that brings
    every part in, and Fit into reach loads it as a job (it used to say only "move or scale")."""
    tab = only_tab(server)
    idle(tab)
    with notifications(tab) as seen:
        before = tab.state
        upload(page, "parts.svg", two_parts_svg(), "image/svg+xml")
        wait_until(lambda: seen, 30, "the refusal")
        title, body, error = seen[0]
        assert error and body.startswith("parts.svg: contour") and " fits: " in body, body
        scale = float(body.split("scale ")[-1].split(" fits")[0])
        assert 0.2 < scale < 0.9 and tab.state is before
        fit = page.get_by_role("button", name="Fit into reach")
        if not fit.is_visible():
            page.get_by_text("Placement (SVG/DXF)", exact=True).first.click()
        g = tab.worker.generation
        press(fit, lambda: tab.job is not None and len(tab.job.contours) == 2, "the job placed")
        wait_until(lambda: tab.worker.generation > g, 30, "the job computed")
        assert tab.state.placement.scale == scale
        assert all(geometry_problem(c, tab.robot) is None for c in tab.job.contours)
        idle(tab)
