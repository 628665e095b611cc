"""Typing into number fields key by key in headless Chromium (viser sends every keystroke).

The page selects a field's value and types a new one with ``page.keyboard.type(text, delay=120)``:
each partial text reaches the server. Nothing is applied, written back into the field or notified
while the user types; once the field has been quiet for mmdesigner.settle.SETTLE_S its value is
applied, or refused with one notification and the value in force back in the field, or clamped
and said so. A page-side log records every value the field showed meanwhile.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from mmdesigner.panels.contour import AUTO_OFFSET_LABEL
from mmdesigner.panels.knots import KNOT_POSITION
from mmdesigner.settle import SETTLE_S

from .harness import choose, idle, number_input, only_tab, status, wait_result, wait_until

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
STAR_SVG = (ROOT / "assets" / "contours" / "star.svg").read_bytes()
KEY_DELAY_MS = 120
OFFSET_X = "Offset (mm) · x"

# every value the input showed, polled every 2 ms (a value written by the server shows here too)
JS_LOG_VALUES = """el => {
  const log = [el.value];
  clearInterval(window.__mmValueTimer);
  window.__mmValues = log;
  window.__mmValueTimer = setInterval(() => {
    if (el.value !== log[log.length - 1]) log.push(el.value); }, 2);
}"""


@pytest.fixture
def notes(server):
    """The notifications the tab sends from now on (title, body, error), recorded on the server."""
    tab = only_tab(server)
    seen: list[tuple[str, str, bool]] = []
    real = tab.notify

    def record(title: str, body: str, *, error: bool = False, about: str | None = None) -> None:
        seen.append((title, body, error))
        real(title, body, error=error, about=about)

    tab.notify = record  # (the tab looks it up at each call)
    yield seen
    del tab.notify


# a result's own notice (an applied knot may take the micro out of its field under the spot
# timing): not about typing, which is what these tests count
RESULT_NOTICES = ("Micro field exceeded",)


def typing_notes(notes: list[tuple[str, str, bool]]) -> list[tuple[str, str, bool]]:
    return [n for n in notes if n[0] not in RESULT_NOTICES]


def type_over(page, label: str, text: str):
    """Select the whole value of the input labelled ``label`` and type ``text`` key by key;
    returns the input (its shown values are logged from just before the first key)."""
    inp = number_input(page, label)
    inp.scroll_into_view_if_needed()
    inp.click()
    page.keyboard.press("Control+A")
    inp.evaluate(JS_LOG_VALUES)
    page.keyboard.type(text, delay=KEY_DELAY_MS)
    return inp


def shown_values(page) -> list[str]:
    return page.evaluate("() => window.__mmValues.slice()")


def settled(tab, handle, typed: str) -> None:
    """The server has the last value typed into ``handle`` (the x of a pair), the field's pause
    has passed and the last computation is done."""

    def arrived() -> bool:
        v = handle.value
        return float(v[0] if isinstance(v, tuple) else v) == float(typed)

    wait_until(arrived, 10, f"{typed} on the server")
    wait_until(lambda: not tab.settle.pending(), 10, "the field's pause")
    idle(tab)
    assert tab.pacer.wait_idle()


def final_result(page, tab, before: dict) -> dict:
    """The page's status for the newest design (after ``before``), that design's own result."""
    idle(tab)
    st = wait_result(page, tab.worker.generation - 1)
    assert int(st["gen"]) == tab.worker.generation > int(before["gen"])
    return st


def assert_typed_as(page, inp, old: str, text: str) -> None:
    """The input shows what was typed and never showed anything but the old value and the
    prefixes of ``text`` (nothing written back while typing)."""
    # the page's 2 ms poll is a timer: a loaded machine may run it late, so wait for it to catch up
    wait_until(lambda: shown_values(page)[-1] == inp.input_value(), 5, "the page's value log")
    log = shown_values(page)
    prefixes = [text[: k + 1] for k in range(len(text))]
    assert inp.input_value() == text
    assert log[0] == old and log[-1] == text, log
    assert all(v in [old, *prefixes] for v in log), f"the field showed {log}"


def test_knot_s_typed_key_by_key(server, page, notes):
    """Knot 4 (s = 180.7 mm, between knots at ~120 and ~241 mm) typed to 150: '1' and '15' (next
    to knot 3) are never applied, '150' is once the field is quiet; the field shows 150 throughout."""
    tab = only_tab(server)
    idle(tab)
    choose(page, "Knot", "4")
    wait_until(lambda: tab.knots_panel.knot_sel.value == "4", what="knot 4 selected")
    ks0 = list(tab.knots_panel.knots())
    assert ks0[2] < 0.1215 < 0.150 < ks0[4], ks0  # a knot typed between two others
    inp = number_input(page, KNOT_POSITION)
    wait_until(lambda: abs(float(inp.input_value()) - ks0[3] * 1e3) < 0.051, 10, "knot 4's s")
    old = inp.input_value()
    before = status(page)
    t0 = time.monotonic()
    type_over(page, KNOT_POSITION, "150")
    t_typed = time.monotonic() - t0
    settled(tab, tab.knots_panel.knot_s, "150")
    st = final_result(page, tab, before)
    assert_typed_as(page, inp, old, "150")
    assert tab.knots_panel.knots()[3] == pytest.approx(0.150, abs=1e-12)
    assert [k for j, k in enumerate(tab.knots_panel.knots()) if j != 3] == ks0[:3] + ks0[4:]
    shown = tab._shown.res
    assert shown.knots_s[3] == pytest.approx(0.150, abs=1e-12)  # the result is for s = 150 mm
    assert st["status"] in ("ok", "tolerance", "field")
    assert float(st["maxErrMm"]) == pytest.approx(shown.summary["max_err_mm"], abs=1e-9)
    assert typing_notes(notes) == []  # nothing said about '1' or '15'
    time.sleep(SETTLE_S + 0.3)
    assert inp.input_value() == "150" and status(page) == st  # and nothing came after
    print(f"\nknot s typed in {t_typed:.2f} s; knots {len(ks0)}; status {st['text']!r}")


def test_knot_s_beyond_its_neighbour_is_kept_and_said_once(server, page, notes):
    tab = only_tab(server)
    idle(tab)
    assert tab.knots_panel.knot_sel.value == "4"
    ks0 = list(tab.knots_panel.knots())
    inp = number_input(page, KNOT_POSITION)
    old = inp.input_value()
    before = status(page)
    type_over(page, KNOT_POSITION, "5000")
    # while typing the field keeps what was typed (the knot is already kept at knot 5 − 1 mm)
    assert inp.input_value() == "5000"
    settled(tab, tab.knots_panel.knot_s, "5000")
    kept = ks0[4] - 1e-3
    assert tab.knots_panel.knots()[3] == pytest.approx(kept, abs=1e-12)
    st = final_result(page, tab, before)
    assert tab._shown.res.knots_s[3] == pytest.approx(kept, abs=1e-12)
    assert st["status"] in ("ok", "tolerance", "field")
    wait_until(
        lambda: abs(float(inp.input_value()) - kept * 1e3) < 0.051, 10, "the kept value shown"
    )
    log = shown_values(page)
    assert log[: log.index("5000") + 1] == [old, "5", "50", "500", "5000"], log
    said = typing_notes(notes)
    assert len(said) == 1, notes
    title, body, _ = said[0]
    assert title == "Knot kept between its neighbours"
    assert "knot 4 stays between knot 3" in body and "knot 5" in body  # counted like the list
    assert f"{kept * 1e3:.1f} mm" in body and "5000 mm" in body and " m)" not in body
    page.get_by_text("Knot kept between its neighbours").first.wait_for(state="visible")


def test_knot_messages_count_like_the_dropdown_in_mm(server, page, notes):
    """Knot 4 now sits 1 mm before knot 5: Add knot (after the selected knot) has no room."""
    tab = only_tab(server)
    idle(tab)
    assert tab.knots_panel.knot_sel.value == "4"
    n = len(tab.knots_panel.knots())
    page.get_by_role("button", name="Add knot").click()
    wait_until(lambda: notes, 10, "the Add knot notification")
    title, body, error = notes[0]
    assert error and "between knot 4 (s = " in body and "and knot 5 (s = " in body, body
    assert " mm)" in body and " m)" not in body
    assert len(tab.knots_panel.knots()) == n
    choose(page, "Knot", "1")
    wait_until(lambda: tab.knots_panel.knot_sel.value == "1", what="knot 1 selected")
    page.get_by_role("button", name="Remove knot").click()
    wait_until(lambda: len(notes) == 2, 10, "the Remove knot notification")
    assert "knot 1 is an end of the contour" in notes[1][1]
    # back to the auto knots for the next tests
    before = status(page)
    page.get_by_role("button", name="Auto-place knots").click()
    wait_result(page, int(before["gen"]))
    idle(tab)


def test_process_speed_typed_key_by_key_says_nothing_about_zero(server, page, notes):
    tab = only_tab(server)
    idle(tab)
    page.get_by_text("Parameters", exact=True).first.click()
    inp = number_input(page, "Process speed (m/s)")
    old = inp.input_value()
    before = status(page)
    type_over(page, "Process speed (m/s)", "0.4")  # "0" is refused, "0.4" is applied
    settled(tab, tab.params_panel.handle("speed_cap_m_s"), "0.4")
    final_result(page, tab, before)
    assert tab.state.params.speed_cap_m_s == pytest.approx(0.4)
    assert tab._shown.res.summary["speed_cap_m_s"] == pytest.approx(0.4)
    assert inp.input_value() == "0.4" and shown_values(page)[0] == old
    assert notes == []
    # a refused value typed alone: one notification once the typing pauses, the field restored
    type_over(page, "Process speed (m/s)", "0")
    settled(tab, tab.params_panel.handle("speed_cap_m_s"), "0")
    assert len(notes) == 1 and "process speed must lie in (0, 100] m/s, got 0" in notes[0][1]
    wait_until(lambda: inp.input_value() == "0.4", 10, "the speed in force back in the field")
    assert tab.state.params.speed_cap_m_s == pytest.approx(0.4)
    type_over(page, "Process speed (m/s)", "0.53")  # back to the default
    settled(tab, tab.params_panel.handle("speed_cap_m_s"), "0.53")
    assert tab.state.params.speed_cap_m_s == pytest.approx(0.53) and len(notes) == 1


def test_offset_typed_key_by_key(server, page, notes):
    """A star (placed at x = 984 mm) moved to x = 800 by typing: '8' and '80' put it in the dead
    zone around the base (refused, not said), '800' is applied; the field shows 800 throughout."""
    tab = only_tab(server)
    idle(tab)
    before, g0 = status(page), tab.worker.generation
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "star.svg", "mimeType": "image/svg+xml", "buffer": STAR_SVG}]
    )
    wait_until(lambda: tab.worker.generation > g0, 30, "the star uploaded and submitted")
    up = final_result(page, tab, before)
    notes.clear()  # (the upload's own "Loaded star.svg")
    pl0, length0 = tab.state.placement, tab.state.contour.length
    assert float(up["lengthM"]) == pytest.approx(length0, abs=1e-6)
    assert pl0.offset_m[0] == pytest.approx(0.98419, abs=1e-5)
    page.get_by_text("Placement (SVG/DXF)", exact=True).first.click()
    page.get_by_text(AUTO_OFFSET_LABEL, exact=True).click()  # the offset typed, not automatic
    wait_until(lambda: not tab.contour_panel.pl_offset.disabled, 10, "the offset editable")
    inp = number_input(page, OFFSET_X)
    inp.wait_for(state="visible")
    old = inp.input_value()
    assert float(old) == pytest.approx(984.19, abs=0.01), old
    type_over(page, OFFSET_X, "800")
    settled(tab, tab.contour_panel.pl_offset, "800")
    st = final_result(page, tab, up)
    assert_typed_as(page, inp, old, "800")
    assert tab.state.placement.offset_m == pytest.approx((0.8, 0.0), abs=1e-12)
    assert tab.state.contour.points[:, 0].mean() < pl0.offset_m[0] - 0.15  # moved
    shown = tab._shown.res
    assert (shown.design.contour.points == tab.state.contour.points).all()  # its own result
    assert st["status"] in ("ok", "tolerance", "field")
    assert float(st["lengthM"]) == pytest.approx(length0, abs=1e-6)  # the same star, moved
    assert notes == []
    time.sleep(SETTLE_S + 0.3)
    assert inp.input_value() == "800" and status(page) == st


def test_offset_refused_while_typed_slowly_is_one_notification_and_the_field_restored(
    server, page, notes
):
    """'8' then '80' (both in the dead zone): nothing while typing, then one notification naming
    the problem and the offset in force (800) back in the field; the design never changed."""
    tab = only_tab(server)
    idle(tab)
    state, shown, st = tab.state, tab._shown, status(page)
    inp = number_input(page, OFFSET_X)
    type_over(page, OFFSET_X, "80")
    assert inp.input_value() == "80" and notes == []  # (still within the pause)
    settled(tab, tab.contour_panel.pl_offset, "80")
    wait_until(lambda: inp.input_value() == "800", 10, "the offset in force back in the field")
    log = shown_values(page)
    assert log == ["800", "8", "80", "800"], log
    assert len(notes) == 1, notes
    title, body, error = notes[0]
    assert error and title == "Cannot use that"
    assert "unreachable" in body and "dead zone" in body
    page.get_by_text("dead zone", exact=False).first.wait_for(state="visible")
    assert tab.state is state and tab._shown is shown and status(page) == st
    assert tab.contour_panel.pl_offset.value == pytest.approx((800.0, 0.0))
    time.sleep(SETTLE_S + 0.3)
    assert len(notes) == 1


def test_dual_arm_field_typed_key_by_key(server, page):
    tab = only_tab(server)
    da = server.sessions[tab.client.client_id].dualarm
    vmax = da.params_panel.i_v
    seen: list[tuple[str, str]] = []
    real = da.notify
    da.notify = lambda title, body, error=False, about=None: (
        seen.append((title, body)),
        real(title, body, error=error, about=about),
    )
    try:
        page.get_by_role("tab", name="Dual arm").click()
        wait_until(lambda: not da.worker.busy and da.shown is not None, 60, "a dual-arm result")
        gen = da.worker.generation
        inp = type_over(page, "Vmax (m/s)", "0.08")  # "0" and "0.0" are refused (not said)
        wait_until(lambda: vmax.value == float(inp.input_value()), 10, "the value on the server")
        wait_until(lambda: not da.settle.pending(), 10, "the field's pause")
        wait_until(lambda: not da.worker.busy, 60, "the dual-arm run")
        assert (
            da.params_panel.in_force.vmax_m_s == pytest.approx(0.08) and da.worker.generation > gen
        )
        assert da.shown.params.task.vmax_m_s == pytest.approx(0.08)
        assert inp.input_value() == "0.08" and seen == []
        type_over(page, "Vmax (m/s)", "0.065")  # back to the default
        wait_until(lambda: vmax.value == float(inp.input_value()), 10, "the value on the server")
        wait_until(lambda: not da.settle.pending(), 10, "the field's pause")
        wait_until(lambda: not da.worker.busy, 60, "the dual-arm run")
        assert da.params_panel.in_force.vmax_m_s == pytest.approx(0.065) and seen == []
    finally:
        del da.notify
        page.get_by_role("tab", name="Macro-micro").click()
