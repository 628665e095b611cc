"""The design survives a reload of the same browser: an uploaded drawing with a
moved knot and a changed parameter comes back after page.reload(); New design starts over."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mmdesigner.gui import DesignerTab

from .harness import idle, new_tab, only_tab, saved_in_browser, wait_result, wait_until

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
STAR_SVG = (ROOT / "assets" / "contours" / "star.svg").read_bytes()


def test_reload_mid_edit_keeps_contour_knots_and_parameters(server, page, monkeypatch):
    said: list[str] = []  # every tab's notification titles, the reloaded tabs' too
    real_notify = DesignerTab.notify

    def notify(self, title, body, *, error=False, about=None):
        said.append(title)
        real_notify(self, title, body, error=error, about=about)

    monkeypatch.setattr(DesignerTab, "notify", notify)
    tab = only_tab(server)
    idle(tab)
    g0 = tab.worker.generation
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "star.svg", "mimeType": "image/svg+xml", "buffer": STAR_SVG}]
    )
    wait_until(
        lambda: tab.worker.generation > g0 and tab.knots_panel.knots() is not None, 60, "knots"
    )
    idle(tab)
    ks = list(tab.knots_panel.knots())
    s_new = 0.5 * (ks[1] + ks[2])
    tab.knots_panel.move_knot(1, s_new)  # (as a drag does)
    idle(tab)
    saved_in_browser(tab)
    before = tab.state
    old_id = tab.client.client_id
    page.reload()  # mid-edit: the knot moved, nothing saved to a file
    tab2 = new_tab(server, old_id)
    wait_until(lambda: tab2.state.source.filename == "star.svg", 60, "the design restored")
    wait_result(page, 0)
    idle(tab2)
    after = tab2.state
    assert after.source.kind == "svg" and after.placement == before.placement
    np.testing.assert_array_equal(after.contour.points, before.contour.points)
    assert after.knots_s == before.knots_s and after.knots_s[1] == pytest.approx(s_new)
    assert after.params == before.params
    # (checked on the server: the notice closes itself after 6 s, which a busy machine can spend
    # before this line)
    wait_until(lambda: "Design restored" in said, 10, "the Design restored notice")
    assert "star.svg" in tab2.contour_panel.contour_info.content
    # New design: the reference example again, and a reload keeps that
    new_design = page.get_by_role("button", name="New design")
    if not new_design.is_visible():  # its folder (Export) is open unless a test closed it
        page.get_by_text("Export", exact=True).first.click()
    g = tab2.worker.generation
    new_design.click()
    wait_until(lambda: tab2.worker.generation > g and tab2.state.source.kind == "asset", 30, "new")
    idle(tab2)
    wait_until(lambda: tab2.knots_panel.knots() is not None, 30, "the reference's knots")
    idle(tab2)
    saved_in_browser(tab2)
    page.reload()
    tab3 = new_tab(server, tab2.client.client_id)
    wait_result(page, 0)
    idle(tab3)
    wait_until(lambda: not tab3.settle.pending(), 10, "settled")
    assert tab3.state.source.kind == "asset" and tab3.state.source.filename != "star.svg"


def test_an_upload_right_after_the_page_shows_survives_an_immediate_reload(server, page):
    """Upload as soon as the page shows its controls, reload as soon as the designer has the
    upload in force: the reloaded page comes back with the upload (it was saved at once, not
    once changes paused, and the saved design the first page asked for did not replace it)."""
    old_id = only_tab(server).client.client_id
    page.reload()
    tab = new_tab(server, old_id)
    page.locator("input[type=file]").first.wait_for(state="attached", timeout=60_000)
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "star.svg", "mimeType": "image/svg+xml", "buffer": STAR_SVG}]
    )
    wait_until(lambda: tab.state.source.filename == "star.svg", 60, "the upload in force")
    page.get_by_text("Loaded star.svg").first.wait_for(timeout=60_000)  # what the person sees
    page.reload()
    tab2 = new_tab(server, tab.client.client_id)
    wait_until(tab2._restoring.is_set, 60, "the saved design read")
    wait_until(lambda: tab2.state.source.filename == "star.svg", 30, "the upload restored")
    wait_result(page, 0)
