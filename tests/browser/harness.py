"""Helpers shared by the browser tests, the README screenshot and the latency benchmark."""

from __future__ import annotations

import contextlib
import shutil
import time
from collections.abc import Iterator

from playwright.sync_api import Browser, Page, sync_playwright

from app.main import Designer

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
READY_TIMEOUT_MS = 60_000


@contextlib.contextmanager
def designer() -> Iterator[Designer]:
    d = Designer("127.0.0.1", 0)
    try:
        yield d
    finally:
        d.stop()


@contextlib.contextmanager
def chromium() -> Iterator[Browser]:
    exe = shutil.which("chromium")
    if exe is None:
        raise RuntimeError("chromium not found (apt-get install -y chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def open_tab(browser: Browser, port: int, width: int = 1280, height: int = 800) -> Page:
    page = browser.new_page(viewport={"width": width, "height": height}, accept_downloads=True)
    page.goto(f"http://127.0.0.1:{port}/")
    wait_result(page, after_gen=0)
    return page


def status(page: Page) -> dict[str, str]:
    return page.eval_on_selector("#mm-status", "e => Object.assign({text: e.innerText}, e.dataset)")


def wait_result(page: Page, after_gen: int, timeout_ms: int = READY_TIMEOUT_MS) -> dict[str, str]:
    """Wait until the tab shows a finished result newer than generation ``after_gen``."""
    page.wait_for_function(
        """g => { const e = document.querySelector('#mm-status');
                  return e && e.dataset.busy === '0' && Number(e.dataset.gen) > g; }""",
        arg=after_gen,
        timeout=timeout_ms,
    )
    return status(page)


def plot_pixels(page: Page, index: int = 0) -> str:
    """The pixels of the index-th uPlot canvas (a data URL) to tell that a chart was redrawn."""
    return page.evaluate(
        "i => { const c = document.querySelectorAll('.uplot canvas')[i];"
        " return c ? c.toDataURL() : ''; }",
        index,
    )


def set_number(page: Page, label: str, value: float) -> None:
    inp = page.get_by_label(label, exact=True)
    inp.fill(str(value))
    inp.press("Enter")


def wait_until(cond, timeout_s: float = 30.0, what: str = "condition") -> None:
    """Poll a server-side condition (the tests run the designer in-process)."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def only_tab(server):
    """The one tab the server holds."""
    assert len(server.tabs) == 1
    return next(iter(server.tabs.values()))


def idle(tab) -> None:
    wait_until(lambda: not tab.worker.busy, 60, "an idle worker")
