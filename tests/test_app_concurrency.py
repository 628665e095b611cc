"""The designer under concurrency, without a browser (a fake websocket client, see
tests/fake_browser.py): viser runs callbacks on a thread pool, the worker, the Settle timers and
the pacer have their own threads; no pair of them may wait on each other, and no edit is lost."""

from __future__ import annotations

import json
import random
import re
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from mmdesigner import gui as gui_mod
from mmdesigner import persist as persist_mod
from mmdesigner import settle as settle_mod
from mmdesigner.gui import SAVED_KEY
from mmdesigner.main import Designer
from mmdesigner.panels.contour import default_design

from mmlib.cli.main import main as cli_main
from mmlib.design import Params
from mmlib.io import design_file
from mmlib.pipeline import automatic_knots
from mmlib.stages import knots as mk

from .fake_browser import FakeBrowser, wait_until


@pytest.fixture(scope="module")
def server():
    d = Designer("127.0.0.1", 0)
    yield d
    d.stop()


def new_tab(server: Designer, **kw):
    """A new fake browser tab and its Macro-micro tab, as soon as it is built."""
    before = set(server.tabs)
    b = FakeBrowser(server.port, **kw)
    wait_until(lambda: set(server.tabs) - before, 60, "the tab built")
    (cid,) = set(server.tabs) - before
    return b, server.tabs[cid]


def open_tab(server: Designer, **kw):
    """A new fake browser tab and its Macro-micro tab, once its first result is shown."""
    b, tab = new_tab(server, **kw)
    assert tab.wait_result(60) is not None
    wait_until(lambda: tab.knots_panel.knots() is not None, 60, "knots")
    return b, tab


def test_a_settle_action_that_edits_the_design_while_a_result_is_shown(server, monkeypatch):
    """The worker showing a result and the Settle thread running a due action that edits the
    design never wait on each other: any Settle call made from the worker's thread is widened
    by a second, and an action of a field falls due inside that second."""
    b, tab = open_tab(server)
    try:
        real = settle_mod.Settle.typed

        def slow_typed(self, key, handler):  # the worker's call made slow, as in the report
            if threading.current_thread().name.startswith("mm-worker"):
                time.sleep(1.0)
            return real(self, key, handler)

        monkeypatch.setattr(settle_mod.Settle, "typed", slow_typed)
        tab.settle.pause_s = 0.3
        gen = tab.worker.generation
        tab.knots_panel._on_auto(None)  # "Auto-place knots"
        # an action re-entering the tab falls due while the result is being shown
        tab.settle.typed("test", lambda: lambda: tab.knots_panel._on_auto(None))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            last = tab.worker.last_result
            if last is not None and last.generation > gen and not tab.worker.busy:
                break
            time.sleep(0.02)
        else:
            raise AssertionError("the result never arrived: the tab froze")
        assert tab.wait_result(10) is not None
    finally:
        b.close()


def test_concurrent_edits_from_threads_all_land(server, monkeypatch):
    """Six "Add knot" presses handled at once on six threads (as viser's pool runs them), each
    after its own knot: all six knots are in the design. Making the new knots is slowed so that
    the presses overlap."""
    b, tab = open_tab(server)
    try:
        panel = tab.knots_panel
        n0 = len(tab.knots_panel.knots())
        real = mk.insert_knot

        def slow_insert(*a, **k):
            time.sleep(0.05)
            return real(*a, **k)

        monkeypatch.setattr(mk, "insert_knot", slow_insert)
        which = threading.local()
        monkeypatch.setattr(panel, "selected", lambda: which.sel)
        go = threading.Barrier(6)
        errors: list[BaseException] = []

        def press(sel: int) -> None:
            which.sel = sel
            go.wait()
            try:
                panel._on_add(None)
            except BaseException as e:  # (reported below)
                errors.append(e)

        threads = [threading.Thread(target=press, args=(2 * k + 1,)) for k in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        assert errors == []
        assert len(tab.knots_panel.knots()) == n0 + 6
        assert tab.wait_result(30) is not None
    finally:
        b.close()


def tab_threads(before: frozenset[int] = frozenset()) -> list[str]:
    """The live threads a session starts (its workers, timers, pacer, animations, restore),
    those not in ``before`` (the idents of threads other tests left)."""
    return [
        t.name
        for t in threading.enumerate()
        if t.name.startswith(("mm-", "da-")) and t.ident not in before
    ]


# A tab closed while it is built goes on building its controls on the closed connection (viser
# says so for each); what is tested here is that nothing of it is left once it is built.
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_tabs_closed_while_opening_or_running_leave_no_session_and_no_thread():
    """Twenty tabs, four at a time, each closed at a random moment from right after it connects
    (still being built) to while its first results are computed."""
    d = Designer("127.0.0.1", 0)
    try:
        others = frozenset(t.ident for t in threading.enumerate() if t.ident is not None)
        rng = random.Random(7)
        waits = [rng.uniform(0.0, 1.5) for _ in range(20)]

        def one(wait_s: float) -> None:
            b = FakeBrowser(d.port)
            time.sleep(wait_s)
            b.close()

        for k in range(0, 20, 4):
            group = [threading.Thread(target=one, args=(w,)) for w in waits[k : k + 4]]
            for t in group:
                t.start()
            for t in group:
                t.join(60)
        time.sleep(2.0)  # (a session built after its tab closed would show up meanwhile)
        wait_until(lambda: not d.sessions, 60, "every session closed")
        deadline = time.monotonic() + 90  # (closing joins each thread; a loaded machine is slow)
        while tab_threads(others) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert tab_threads(others) == []
    finally:
        d.stop()


ROOT = Path(__file__).resolve().parents[1]
NO_DRIVE_LIMITS = {"jerk_limit_rad_s3": None, "torque_rate_limit_Nm_s": None}
STAR_SVG = (ROOT / "assets" / "contours" / "star.svg").read_bytes()


def saved_design(browser: FakeBrowser) -> dict | None:
    text = browser.saved(SAVED_KEY)
    return None if text is None else json.loads(text)


def test_a_change_is_saved_in_the_browser_at_once(server):
    """An edit (here Add knot) is in the browser's storage before a pause of typing would end
    (a save that waited for the pause would take longer than it): a reload right after it
    finds it."""
    b, tab = open_tab(server)
    try:
        wait_until(tab._restoring.is_set, 30, "the saved-design question settled")
        tab.worker.wait(30)
        tab.knots_panel._on_add(None)
        t0 = time.monotonic()
        want = design_file.to_json(tab.state)
        wait_until(lambda: b.saved(SAVED_KEY) == want, 5, "the new design saved")
        assert time.monotonic() - t0 < settle_mod.SETTLE_S
    finally:
        b.close()


def test_a_knot_added_is_saved_after_its_result_not_ahead_of_it(server, monkeypatch):
    """The browser applies a batch that writes its storage at its next 3D frame, and every batch
    behind it waits for that frame: the design with a knot added travels after the result's
    status (a quick recompute's repaint is not held back by a frame), and the click's handler
    does not wait for it."""
    monkeypatch.setattr(persist_mod, "SAVE_HOLD_S", 30.0, raising=False)  # however slow
    b, tab = open_tab(server)
    try:
        wait_until(tab._restoring.is_set, 30, "the saved-design question settled")
        tab.update(lambda st: st.replace(params=st.params.replace(**NO_DRIVE_LIMITS)))
        assert tab.wait_result(60) is not None
        wait_until(lambda: b.saved(SAVED_KEY) == design_file.to_json(tab.state), 10, "")
        t0 = time.monotonic()
        tab.knots_panel._on_add(None)
        took = time.monotonic() - t0
        gen, want = tab.worker.generation, design_file.to_json(tab.state)
        status = re.compile(f'data-gen="{gen}" data-status="[^"]*" data-busy="0"')

        def first(found) -> int | None:
            return next((i for i, batch in enumerate(list(b.batches)) if found(batch)), None)

        def shown() -> int | None:
            return first(lambda batch: any(status.search(t) for _, t in batch))

        def saved() -> int | None:
            return first(lambda batch: ("LocalStorageSetItemMessage", want) in batch)

        wait_until(lambda: shown() is not None and saved() is not None, 30, "result and save")
        assert shown() < saved(), (shown(), saved())
        assert took < 0.5 * settle_mod.SETTLE_S  # (the write is not awaited; the compute isn't)
    finally:
        b.close()


def test_an_upload_before_the_saved_design_arrives_wins_and_is_saved(server, robot):
    """The browser answers the saved-design question late (a busy page); the person uploaded a
    drawing meanwhile: the upload stays in force, and it is what the browser keeps."""
    old = default_design(robot, Params.defaults(robot))
    # late enough that the tab is built and the upload made first on a loaded machine (2 s
    # was not, once, in CI's first minute)
    b, tab = new_tab(server, storage={SAVED_KEY: design_file.to_json(old)}, answer_after_s=8.0)
    try:
        assert not tab._restoring.is_set()
        tab.contour_panel.load_file("star.svg", STAR_SVG)  # right after the page shows
        assert tab.state.source.filename == "star.svg"
        wait_until(tab._restoring.is_set, 30, "the saved design arrived")
        time.sleep(0.5)
        assert tab.state.source.filename == "star.svg"
        wait_until(
            lambda: (saved_design(b) or {}).get("source", {}).get("filename") == "star.svg",
            10,
            "the upload saved in the browser",
        )
        assert "Saved design not restored" in b.notifications
    finally:
        b.close()


def test_a_new_knot_spacing_takes_effect_after_the_first_result(server, robot, tmp_path):
    """The automatic knots stay automatic in the design (shown and editable in the Knots panel)
    until a person edits one: a new Knot spacing places new knots, and ``mmlib run --design`` on
    the design the designer keeps places the same."""
    b, tab = open_tab(server)
    try:
        n0 = len(tab.knots_panel.knots())
        gen = tab.worker.generation
        with tab.sync():
            tab.params_panel.handle("knot_spacing_m").value = 20.0  # mm
        tab.on_params()
        wait_until(lambda: tab.worker.generation > gen, 10, "the new spacing submitted")
        assert tab.wait_result(60) is not None
        res = tab.shown_result()
        st = tab.state
        assert st.params.knot_spacing_m == pytest.approx(0.020)
        want = automatic_knots(st.contour, st.params, st.params.robot(robot))
        np.testing.assert_allclose(res.knots_s, want, rtol=0, atol=1e-12)
        assert len(want) != n0 and tab.knots_panel.knots() == pytest.approx(list(want))
        f = tmp_path / "d.json"
        f.write_text(design_file.to_json(st))
        out = tmp_path / "s.json"
        assert cli_main(["run", "--design", str(f), "--summary", str(out), "--quiet"]) == 0
        assert json.loads(out.read_text())["n_knots"] == len(want)
    finally:
        b.close()


BROADCAST = "operands could not be broadcast together with shapes (3,) (4,)"


def test_an_internal_error_is_said_to_be_one_not_bad_input(server, monkeypatch):
    """A bug (here numpy's broadcast error, a ValueError) in a control's callback or in the
    computation is an internal error: never "Cannot use that", and the last good result stays."""
    b, tab = open_tab(server)
    try:
        good = tab.shown_result()

        def broken(*_a, **_k):
            raise ValueError(BROADCAST)

        monkeypatch.setattr(mk, "insert_knot", broken)
        n = len(b.notifications)
        tab.guard(tab.knots_panel._on_add)(SimpleNamespace(client_id=1))
        wait_until(lambda: len(b.notifications) > n, 10, "a notification")
        assert b.notifications[n:] == ["Internal error"]
        monkeypatch.undo()
        monkeypatch.setattr(gui_mod, "plan", broken)
        n = len(b.notifications)
        gen = tab.recompute()
        wait_until(lambda: tab.worker.last_result.generation == gen, 30, "the failed run")
        wait_until(lambda: len(b.notifications) > n, 10, "a notification")
        assert b.notifications[n:] == ["Internal error"]
        assert tab.shown_result() is good
        assert 'data-status="error"' in tab.status.content and "internal error" in (
            tab.status.content
        )
    finally:
        b.close()


def test_a_tab_gone_before_its_connect_handler_runs_gets_no_session():
    """viser runs the connect handler on its thread pool but the (async) disconnect handler on
    its event loop: a tab closed at once can be gone before its connect handler starts. Its
    session is not built (it was built for nobody and never closed: one in twenty tabs of the
    test above, now and then, on a busy machine)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor
    from types import SimpleNamespace

    d = Designer("127.0.0.1", 0)
    try:
        gone = SimpleNamespace(client_id=10**6)  # never connected, or already disconnected
        # on a loop of its own: a worker that ran the browser tests has Playwright's loop
        # running on this thread, where asyncio.run refuses
        with ThreadPoolExecutor(1) as pool:
            pool.submit(asyncio.run, d._disconnect(gone)).result(timeout=30)
        d._connect(gone)
        assert d.sessions == {} and d._opening == set()
    finally:
        d.stop()
