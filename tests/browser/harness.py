"""Helpers shared by the browser tests, the README screenshot and the latency benchmark."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import threading
import time
from collections.abc import Iterator
from types import SimpleNamespace

import numpy as np
import pytest
from mmdesigner.gui import SAVED_KEY
from mmdesigner.main import Designer
from mmdesigner.plots import MICRO_TITLE
from playwright.sync_api import Browser, Locator, Page, sync_playwright
from viser.transforms import SO3

from mmlib.io import design_file

# Chromium as it runs on a machine without a GPU: the page composited in software, WebGL drawn by
# SwiftShader (chrome://gpu: "Compositing: Software only", "WebGL: Software only"). Forcing ANGLE
# onto SwiftShader (--use-angle=swiftshader) would composite every frame of the page through the
# software GPU too: 100-120 ms a frame at 1280 x 800 here, a configuration no user has.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
# a README picture, made on request (MMDESIGNER_SCREENSHOT=1): its only check is that one came out
MAKES_A_PICTURE = pytest.mark.skipif(
    os.environ.get("MMDESIGNER_SCREENSHOT") != "1", reason="makes a README picture"
)
READY_TIMEOUT_MS = 90_000  # a new tab's first result on a busy 2-core machine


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
    close_notice(page, SOFTWARE_WEBGL_NOTICE)
    return page


SOFTWARE_WEBGL_NOTICE = "Software WebGL rendering detected"  # viser's, on a machine like this


def close_notice(page: Page, title: str) -> None:
    """Close the notification titled ``title`` as a person would (its × button), if shown: viser
    warns of software WebGL over the 3D view's corner, where pictures and drags need to see."""
    box = page.locator(".mantine-Notification-root", has_text=title)
    if box.count():
        box.first.locator("button").first.click()
        box.first.wait_for(state="detached", timeout=30_000)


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


MICRO_CHART = MICRO_TITLE  # follows P − P_M: any knot move shows
# the canvas of the uPlot chart titled t (by its title, not its place: the charts' order in the
# page is viser's to choose)
JS_CHART = (
    "t => { const u = Array.from(document.querySelectorAll('.uplot')).find(u => { "
    "const e = u.querySelector('.u-title'); return e && e.textContent === t; }); "
    "return u ? u.querySelector('canvas') : null; }"
)


def plot_pixels(page: Page, title: str = MICRO_CHART) -> str:
    """The pixels of the chart titled ``title`` (a data URL) to tell that it was redrawn."""
    return page.evaluate(
        f"t => {{ const c = ({JS_CHART})(t); return c ? c.toDataURL() : ''; }}", title
    )


def wait_repainted(
    page: Page, old: str, title: str = MICRO_CHART, timeout_ms: int = 30_000
) -> None:
    """Wait until the chart titled ``title`` shows other pixels than ``old``."""
    page.wait_for_function(
        f"([t, old]) => {{ const c = ({JS_CHART})(t); return c && c.toDataURL() !== old; }}",
        arg=[title, old],
        timeout=timeout_ms,
    )


def number_input(page: Page, label: str) -> Locator:
    """The text input of the designer's number field labelled ``label``.

    viser's text inputs are not tied to their label (the label's ``for`` names an id the input
    does not carry), so ``get_by_label`` finds dropdowns, checkboxes and sliders but not these:
    the input is found in the row of the label with exactly this text."""
    if '"' in label:
        raise ValueError(f"label {label!r} holds a double quote")
    row = f'//label[normalize-space(.)="{label}"]/ancestor::div[contains(@class,"mantine-Flex-root")][1]'
    return page.locator(f"xpath={row}//input").first


def set_number(page: Page, label: str, value: float) -> None:
    inp = number_input(page, label)
    inp.fill(str(value))
    inp.press("Enter")


def choose(page: Page, label: str, option: str) -> None:
    """Pick a dropdown option (retried: a re-render can close the list before the click)."""
    box = page.get_by_label(label, exact=True)
    opt = page.get_by_role("option", name=option, exact=True)
    for attempt in range(4):
        try:
            box.scroll_into_view_if_needed(timeout=10_000)
            # (after a first miss, no wait for two equal frames: at 1 s per software-WebGL
            # frame on a busy machine the box can read as moving for the whole timeout)
            box.click(timeout=10_000, force=attempt > 0)
            opt.click(timeout=3_000)
            return
        except Exception:
            page.keyboard.press("Escape")
    raise AssertionError(f"could not choose {option!r} in {label!r}")


def press(button: Locator, done, what: str, *, tries: int = 3, each_s: float = 20.0) -> None:
    """Click ``button`` until the server shows ``done()`` (a click that lands while its folder
    is still opening, or on a page busy with software frames, can miss: pressed again)."""
    for attempt in range(tries):
        try:
            button.click(timeout=10_000, force=attempt > 0)
        except Exception:
            continue
        deadline = time.monotonic() + each_s
        while time.monotonic() < deadline:
            if done():
                return
            time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what} ({tries} presses)")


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


# --- the 3D canvas: a known camera pose and world points on the page ----------------------------
def set_camera(
    client,
    position,
    look_at,
    up=(0.0, 0.0, 1.0),
    fov: float | None = None,
    timeout_s: float = 60.0,
) -> SimpleNamespace:
    """Point a tab's camera from the server and wait until its browser reports that pose back.

    viser's camera setters update the server's copy at once, so the wait listens for the browser's
    own camera messages instead; returns the first one that shows the pose (wxyz, position, fov,
    look_at, canvas size), i.e. what the browser renders. The pose must differ from the current one
    (an unchanged camera sends no message). The browser applies camera messages at its next frame:
    with software WebGL on a loaded machine that has taken up to 20 s after the page opened."""
    cam = client.camera
    seen: list[SimpleNamespace] = []
    done = threading.Event()

    async def on_report(c) -> None:  # one per camera message from the browser
        if done.is_set():
            return
        seen.append(
            SimpleNamespace(
                wxyz=np.array(c.wxyz, dtype=float),
                position=np.array(c.position, dtype=float),
                look_at=np.array(c.look_at, dtype=float),
                fov=float(c.fov),
                image_width=int(c.image_width),
                image_height=int(c.image_height),
            )
        )

    cam.on_update(on_report)
    cam.position = tuple(map(float, position))  # (this also shifts look_at)
    cam.look_at = tuple(map(float, look_at))
    cam.up_direction = tuple(map(float, up))
    if fov is not None:
        cam.fov = float(fov)

    def reported() -> SimpleNamespace | None:
        for r in list(seen):
            if (
                np.allclose(r.position, position, atol=1e-6)
                and np.allclose(r.look_at, look_at, atol=1e-6)
                and (fov is None or abs(r.fov - fov) < 1e-6)
            ):
                return r
        return None

    deadline = time.monotonic() + timeout_s
    try:
        while (r := reported()) is None:
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"the browser did not report the camera at {position} looking at {look_at} "
                    f"within {timeout_s} s (its last reports: {seen[-2:]})"
                )
            time.sleep(0.02)
    finally:
        done.set()  # (viser has no way to remove a camera callback: this one stops recording)
    return r


def canvas_box(page: Page) -> dict[str, float]:
    """The 3D canvas's box on the page in CSS pixels (the largest canvas: the charts are smaller)."""
    return page.evaluate(
        """() => { let best = null;
          for (const c of document.querySelectorAll('canvas')) {
            const r = c.getBoundingClientRect();
            if (!best || r.width * r.height > best.width * best.height)
              best = {x: r.left, y: r.top, width: r.width, height: r.height};
          }
          return best; }"""
    )


def world_to_page(camera, box: dict[str, float], p) -> tuple[float, float]:
    """Page pixel of world point ``p`` seen by ``camera``, a pose the browser reported (e.g. by
    :func:`set_camera`: ``wxyz``, ``position``, ``fov``). viser's camera frame is OpenCV's (x right,
    y down, z forward), ``fov`` is vertical and pixels are square: the box sets the focal length."""
    R = SO3(np.asarray(camera.wxyz, dtype=float)).as_matrix()  # R_world_camera
    x, y, z = R.T @ (np.asarray(p, dtype=float) - np.asarray(camera.position, dtype=float))
    if z <= 0:
        raise ValueError(f"{p} is behind the camera")
    f = 0.5 * box["height"] / math.tan(0.5 * camera.fov)
    return box["x"] + 0.5 * box["width"] + f * x / z, box["y"] + 0.5 * box["height"] + f * y / z


def scene_page_xy(page: Page, node: str, geometry: str | None = None) -> tuple[float, float] | None:
    """Page pixel of scene node ``node`` (or of its first descendant mesh whose geometry type is
    ``geometry``, e.g. "PlaneGeometry") read from the browser's own three.js scene and camera, through
    the hook viser's client exposes for its end-to-end tests; None when that hook is missing."""
    xy = page.evaluate(
        """([name, geom]) => {
          const m = window.__viserMutable;
          const o = m && m.camera && m.canvas && m.nodeRefFromName && m.nodeRefFromName[name];
          if (!o) return null;
          let hit = geom ? null : o;
          if (geom) o.traverse(c => {
            if (!hit && c.isMesh && c.geometry && c.geometry.type === geom) hit = c; });
          if (!hit) return null;
          m.camera.updateMatrixWorld();  // (the pose as of now, even before the next frame)
          const v = m.camera.position.clone();
          hit.getWorldPosition(v);
          v.project(m.camera);
          const r = m.canvas.getBoundingClientRect();
          return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height]; }""",
        [node, geometry],
    )
    return None if xy is None else (float(xy[0]), float(xy[1]))


def saved_in_browser(tab) -> None:
    """Wait until the browser holds the tab's design (read back from localStorage)."""

    def saved() -> bool:
        try:
            want = design_file.to_json(tab.state)
            return tab.client.local_storage.get_item(SAVED_KEY, timeout=10) == want
        except TimeoutError:  # a busy page can hold one answer back: ask again
            return False

    wait_until(saved, 60, "the design saved in the browser")


def new_tab(server, old_id: int):
    wait_until(
        lambda: len(server.tabs) == 1 and next(iter(server.tabs)) != old_id, 60, "the new tab"
    )
    return only_tab(server)


@contextlib.contextmanager
def notifications(tab):
    """The notifications the tab shows while inside, as (title, body, error)."""
    seen: list[tuple[str, str, bool]] = []
    real = tab.notify
    tab.notify = lambda title, body, *, error=False, about=None: (
        seen.append((title, body, error)),
        real(title, body, error=error, about=about),
    )
    try:
        yield seen
    finally:
        del tab.notify


# our own fixture: a plate with a hole, a triangle and a tab (mm); the hole lies inside the plate
PLATE_SVG = b"""<svg xmlns="http://www.w3.org/2000/svg" width="120mm" height="60mm"
 viewBox="0 0 120 60">
  <rect x="5" y="5" width="50" height="40" fill="none" stroke="black"/>
  <path d="M 80 10 L 110 10 L 95 40 Z" fill="none" stroke="black"/>
  <circle cx="30" cy="25" r="8" fill="none" stroke="black"/>
  <rect x="70" y="45" width="15" height="10" fill="none" stroke="black"/>
</svg>"""
