"""Notifications of the Macro-micro tab: an error stays on screen until a newer good result
shows, then it goes; an error said while that result was being computed stays (a fake browser
tab, tests/fake_browser.py)."""

from __future__ import annotations

import time

import pytest
from mmdesigner.main import Designer

from .fake_browser import FakeBrowser, wait_until

REFUSED = "Cannot use that"


@pytest.fixture(scope="module")
def server():
    d = Designer("127.0.0.1", 0)
    yield d
    d.stop()


def test_old_errors_go_when_a_newer_result_shows_and_newer_ones_stay(server):
    before = set(server.tabs)
    b = FakeBrowser(server.port)
    try:
        wait_until(lambda: set(server.tabs) - before, 60, "the tab built")
        (tab,) = (server.tabs[c] for c in set(server.tabs) - before)
        assert tab.wait_result(60) is not None
        wait_until(lambda: tab.knots_panel.knots() is not None, 60, "knots")

        def remove_end_knot() -> None:
            with tab.sync():
                tab.knots_panel.knot_sel.value = "1"  # an end of the contour: cannot be removed
            tab.guard(tab.knots_panel._on_remove)(None)

        remove_end_knot()
        wait_until(lambda: b.shown().count(REFUSED) == 1, 10, "the refusal shown")
        time.sleep(0.5)
        assert b.shown().count(REFUSED) == 1  # an error does not close itself
        gen = tab.worker.generation
        tab.knots_panel._on_add(None)  # a good change ...
        remove_end_knot()  # ... and a refusal while it computes
        assert tab.wait_result(60) is not None and tab.worker.generation > gen
        wait_until(lambda: b.shown().count(REFUSED) == 1, 10, "the older refusal gone")
        assert tab.notices.errors == 1  # the one said after the good change was asked for
        tab.knots_panel._on_add(None)
        assert tab.wait_result(60) is not None
        wait_until(lambda: REFUSED not in b.shown(), 10, "every refusal gone")
    finally:
        b.close()


class _Handle:
    def __init__(self, title: str) -> None:
        self.title, self.removed = title, False

    def remove(self) -> None:
        self.removed = True


class _Client:
    def __init__(self) -> None:
        self.handles: list[_Handle] = []

    def add_notification(self, title, body, color, auto_close_seconds):
        self.handles.append(_Handle(f"{title}: {body}"))
        return self.handles[-1]

    def on_screen(self) -> list[str]:
        return [h.title for h in self.handles if not h.removed]


def test_a_fields_refusals_retyped_do_not_pile_up():
    """A typed field refused again replaces its earlier refusal; another field's, and errors
    about nothing in particular, stay beside it."""
    from mmdesigner.notices import Notices

    client = _Client()
    notices = Notices(client)
    notices.show(REFUSED, "speed 0", error=True, gen=1, about="speed")
    notices.show(REFUSED, "speed abc", error=True, gen=1, about="speed")
    notices.show(REFUSED, "jerk -5", error=True, gen=1, about="jerk")
    notices.show("Analysis failed", "x", error=True, gen=1)
    notices.show("Analysis failed", "y", error=True, gen=1)
    assert client.on_screen() == [f"{REFUSED}: speed abc", f"{REFUSED}: jerk -5",
                                  "Analysis failed: x", "Analysis failed: y"]  # fmt: skip
    assert notices.errors == 4
    assert notices.clear_before(2) == 4 and client.on_screen() == []
