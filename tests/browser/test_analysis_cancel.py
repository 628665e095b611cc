"""Cancelling an analysis in a real browser: "Cancel analysis" is on only while one runs, stops a
Monte Carlo study within about one simulation (the analysis thread is idle again), says so in a
notification, keeps the design and the last finished analysis, and leaves the design's worker
untouched; a new analysis pressed while one runs stops the old one too."""

from __future__ import annotations

import time

import pytest
from playwright.sync_api import expect

from mmlib.analysis import montecarlo

from .harness import idle, only_tab, status, wait_result, wait_until

pytestmark = pytest.mark.browser

MC_BUTTON = "Monte Carlo (100 runs)"
RUN_S = 0.04  # each Monte Carlo run held this long, about its cost estimate (COST_PER_MOTION_S):
# the compiled runs take ~3 ms, too short for a click to land while the study runs


@pytest.fixture(autouse=True)
def slow_study(monkeypatch):
    """The designer's Monte Carlo study with every run RUN_S longer (in the server's process:
    the designer runs it with workers=1); its chunks, progress and cancellation unchanged."""
    real = montecarlo.simulate_plant

    def held(*args, **kwargs):
        time.sleep(RUN_S)
        return real(*args, **kwargs)

    monkeypatch.setattr(montecarlo, "simulate_plant", held)


def open_analyses(page) -> None:
    """Expand the Analyses folder (retried: a click during a re-render can be lost)."""
    btn = page.get_by_role("button", name="Find max speed")
    for _ in range(5):
        if btn.is_visible():
            return
        page.get_by_text("Analyses", exact=True).first.click()
        try:
            btn.wait_for(state="visible", timeout=3_000)
            return
        except Exception:
            pass
    raise AssertionError("the Analyses folder did not open")


def start_mc(page, tab, min_runs: int = 2) -> None:
    """Press Monte Carlo and wait until it has finished a few of its runs."""
    page.get_by_role("button", name=MC_BUTTON).click()
    wait_until(lambda: tab.analyses_panel.worker.busy, 10, "the Monte Carlo job started")

    def runs() -> int:
        c = tab.analyses_panel.a_result.content
        return int(c.split(":")[1].split("of")[0]) if c.startswith("Monte Carlo: ") else 0

    wait_until(lambda: runs() >= min_runs, 60, f"{min_runs} Monte Carlo runs")


def test_cancel_stops_monte_carlo_and_keeps_the_rest(server, page):
    tab = only_tab(server)
    idle(tab)
    open_analyses(page)
    cancel = page.get_by_role("button", name="Cancel analysis")
    expect(cancel).to_be_disabled()  # nothing runs yet
    # a finished analysis first: its result must survive the cancelled one
    page.get_by_role("button", name="Find max speed").click()
    page.get_by_text("Max speed:", exact=False).first.wait_for(state="visible", timeout=30_000)
    wait_until(
        lambda: tab.analyses_panel.found_speed is not None and not tab.analyses_panel.worker.busy,
        30,
        "speed",
    )
    found, kept = tab.analyses_panel.found_speed, tab.analyses_panel.a_result.content
    assert found.status == "raised" and found.speed_m_s > 0.53  # above the default cap
    expect(cancel).to_be_disabled()

    before, shown, gen = status(page), tab._shown, tab.worker.generation
    start_mc(page, tab)
    expect(cancel).to_be_enabled()
    expect(page.get_by_role("button", name="Apply found speed")).to_be_enabled()
    cancel.click()
    wait_until(lambda: tab.analyses_panel._cancel_t is not None, 30, "the press on the server")
    wait_until(lambda: not tab.analyses_panel.worker.busy, 10, "the analysis thread idle")
    # from the press reaching the server (a busy machine's page can hold a click back for
    # seconds, which is not the analysis's doing) to the thread idle again
    took = time.perf_counter() - tab.analyses_panel._cancel_t
    page.get_by_text("Analysis cancelled", exact=True).first.wait_for(
        state="attached", timeout=10_000
    )
    mc = tab.analyses_panel.worker.last_result.value.value
    assert mc.status == "cancelled" and 2 <= mc.n_runs < 100, mc.message
    assert took < 3.0, took  # one simulation (0.1–0.3 s) and the study's close
    expect(cancel).to_be_disabled()
    # the computation stopped: nothing arrives later, the thread stays idle
    time.sleep(1.5)
    assert (
        not tab.analyses_panel.worker.busy
        and tab.analyses_panel.worker.last_result.value.value is mc
    )
    assert page.get_by_text("Monte Carlo done", exact=True).count() == 0
    # the last finished analysis is back, with its speed still applicable
    md = tab.analyses_panel.a_result.content
    assert md.startswith("_Monte Carlo cancelled (cancelled after") and kept in md
    assert tab.analyses_panel.found_speed is found and not tab.analyses_panel.a_apply.disabled
    # the design and its worker were not touched
    assert tab.worker.generation == gen and tab._shown is shown
    now = status(page)
    assert (now["gen"], now["status"], now["maxErrMm"]) == (
        before["gen"],
        before["status"],
        before["maxErrMm"],
    )
    page.get_by_role("button", name="Auto-place knots").click()
    assert wait_result(page, int(before["gen"]))["status"] == "ok"


def test_a_new_analysis_stops_the_running_one(server, page):
    tab = only_tab(server)
    panel = tab.analyses_panel
    idle(tab)
    open_analyses(page)  # also when it runs alone
    said: list[str] = []
    real_notify, real_run = tab.notify, panel.run
    mc_running_at_press: list[bool] = []

    def notify(title, body, *, error=False, about=None):
        said.append(title)
        real_notify(title, body, error=error, about=about)

    def run(kind):
        if kind == "speed":
            mc_running_at_press.append(panel.worker.busy)
        real_run(kind)

    tab.notify, panel.run = notify, run  # (both looked up at each call)
    try:
        for _ in range(3):
            wait_until(lambda: not panel.worker.busy, 60, "no analysis running")
            said.clear()
            mc_running_at_press.clear()
            start_mc(page, tab)
            n = panel.worker.generation
            t0 = time.perf_counter()
            page.get_by_role("button", name="Find max speed").click()
            wait_until(lambda n=n: panel.worker.generation == n + 1, 10, "the speed search on")
            wait_until(lambda: not panel.worker.busy, 30, "the speed search done")
            took = time.perf_counter() - t0
            if mc_running_at_press == [True]:
                break
            # a busy machine held the click back until the study had finished its 100 runs:
            # nothing was superseded, so try again
        else:
            raise AssertionError("the Monte Carlo study always finished before the click came")
        out = panel.worker.last_result.value
        assert out.kind == "speed" and out.value.status == "raised"
        assert took < 8.0, took  # the superseded study did not run its ~100 simulations first
        expect(page.get_by_role("button", name="Cancel analysis")).to_be_disabled()
        assert "Monte Carlo done" not in said, said
    finally:
        del tab.notify, panel.run
