"""Every chart's x axis spans its data, page load after page load on a busy machine (viser kept
an auto x scale's bounds relative to the data; a chart made again during the page's layout
could keep the placeholder's 0–100 and draw the data as a sliver at x = 0: one load in four to
eight with the cores busy, found by the full suite on a fresh clone)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from .harness import open_tab

pytestmark = pytest.mark.browser

JS_SCALES = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(t => {
  const u = t.chart, x = u.data[0];
  return {title: (u.root.querySelector('.u-title') || {}).textContent, n: x.length,
          lo: x[0], hi: x[x.length - 1], min: u.scales.x.min, max: u.scales.x.max};
})"""


def test_every_charts_x_axis_spans_its_data_on_a_busy_machine(server, browser):
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        for _ in range(4):
            page = open_tab(browser, server.port)
            page.wait_for_function(f"() => ({JS_SCALES})().every(c => c.n > 2)", timeout=30_000)
            for c in page.evaluate(JS_SCALES):
                span = c["hi"] - c["lo"]
                assert span > 0, c
                assert c["min"] == pytest.approx(c["lo"], abs=1e-9 * span), c
                assert c["max"] == pytest.approx(c["hi"], abs=1e-9 * span), c
            page.close()
    finally:
        for p in busy:
            p.kill()
            p.wait()
