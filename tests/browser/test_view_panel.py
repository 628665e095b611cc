"""A 3D view a person can read (issue 12 item 2): knot handles sized to the part and hideable, the
arm and the scan field toggled, an upload seen from above with the arm out of the way, and the
spot path's error colours with a legend — checked on the server's scene handles and in the page."""

from __future__ import annotations

import numpy as np
import pytest

from .harness import idle, only_tab, wait_until

pytestmark = pytest.mark.browser

SMALL_CSV = b"x_mm,y_mm\n1000,200\n1030,200\n1045,215\n1030,230\n1000,230\n"  # 45 × 30 mm


def test_handles_arm_field_top_view_and_legend(server, page):
    tab = only_tab(server)
    idle(tab)
    kp, scene = tab.knots_panel, tab.scene
    wait_until(lambda: kp.knot_handles, 30, "knot handles")
    big = kp.knot_handles[0].scale
    g = tab.worker.generation
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "small.csv", "mimeType": "text/csv", "buffer": SMALL_CSV}]
    )
    wait_until(lambda: tab.worker.generation > g and tab.state.knots_s is not None, 60, "knots")
    idle(tab)
    wait_until(lambda: kp.knot_handles, 30, "the small part's handles")
    small = kp.knot_handles[0].scale
    diag = float(np.hypot(0.045, 0.030))
    assert small == pytest.approx(0.25 * diag) < big  # sized to the part
    assert kp.knot_dots[1].radius == pytest.approx(0.02 * diag)
    # the upload is seen from above and the arm is out of the way
    cam = tab.client.camera
    wait_until(lambda: abs(cam.look_at[0] - 1.0225) < 1e-3, 30, "the camera on the part")
    d = np.asarray(cam.position) - np.asarray(cam.look_at)
    assert d[2] / np.linalg.norm(d) > np.cos(np.radians(4.0))  # within 4° of straight down
    assert not tab.view_panel.arm.value and not any(h.visible for h in scene.arm_meshes)
    # the boxes
    page.get_by_text("3D view", exact=True).first.click()
    page.get_by_text("Show the arm", exact=True).click()
    wait_until(lambda: all(h.visible for h in scene.arm_meshes), 10, "the arm shown")
    page.get_by_text("Show the scan field", exact=True).click()
    wait_until(lambda: not scene.field.visible, 10, "the field hidden")
    page.get_by_text("Show knot handles", exact=True).click()
    wait_until(lambda: not any(h.visible for h in kp.knot_handles), 10, "handles hidden")
    # new handles (another knot) stay hidden while the box is off
    g = tab.worker.generation
    page.get_by_role("button", name="Add knot").click()
    wait_until(lambda: tab.worker.generation > g, 10, "a knot added")
    idle(tab)
    wait_until(lambda: kp.knot_handles and not any(h.visible for h in kp.knot_handles), 10, "")
    # the legend names the red end of the colour scale: the run's largest error
    legend = page.locator("#mm-error-legend")
    legend.wait_for(state="attached")
    red = float(legend.get_attribute("data-scale-mm"))
    err = float(np.max(tab.shown_result().sim.err)) * 1e3
    assert red == pytest.approx(max(err, 0.1), rel=1e-5)
    # back for the next tests
    for label in ("Show the scan field", "Show knot handles"):
        page.get_by_text(label, exact=True).click()
    wait_until(lambda: scene.field.visible and all(h.visible for h in kp.knot_handles), 10, "")
