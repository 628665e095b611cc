"""Latency of the designer, measured in the browser: knot change → new plots on screen.

Starts the designer in-process (port 0) and a headless Chromium, types a knot position ten times and
times, in the page, from the Enter key until the status element shows the new generation and every
uPlot chart holds new data arrays (read through viser's `__viserTestpoints`). Prints each sample,
the median (ms) and the load average.
Run: ``python benchmarks/bench_designer_latency.py [--n 10] [--viewport 1280x800]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.browser.harness import chromium, designer, open_tab, status

JS_MEASURE = """
async ([label, value]) => {
  // done when the status shows the new generation AND every uPlot chart holds new data arrays
  const charts = () => Object.values((window.__viserTestpoints || {}).uplots || {}).map(t => t.chart);
  const old = charts().map(c => c.data[1]);
  const g0 = Number(document.querySelector('#mm-status').dataset.gen);
  const ready = () => {
    const e = document.querySelector('#mm-status');
    if (!e || Number(e.dataset.gen) <= g0 || e.dataset.busy !== '0') return false;
    const now = charts().map(c => c.data[1]);
    return now.length === old.length && now.every((d, i) => d !== old[i]);
  };
  const done = new Promise(resolve => {
    const obs = new MutationObserver(() => {
      if (ready()) { obs.disconnect(); clearInterval(iv); resolve(performance.now()); }
    });
    // uPlot's setData does not touch the DOM tree the observer sees: check on each task too
    const iv = setInterval(() => {
      if (ready()) { obs.disconnect(); clearInterval(iv); resolve(performance.now()); }
    }, 2);
    obs.observe(document.body, {subtree: true, childList: true, attributes: true,
                                characterData: true});
  });
  const inp = [...document.querySelectorAll('label')].find(l => l.textContent.trim() === label);
  const el = document.getElementById(inp.htmlFor);
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  setter.call(el, String(value));
  el.dispatchEvent(new Event('input', {bubbles: true}));
  const t0 = performance.now();
  el.dispatchEvent(new KeyboardEvent('keydown', {key: 'Enter', bubbles: true}));
  const t1 = await done;
  return t1 - t0;
}
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--viewport", default="1280x800")
    args = ap.parse_args()
    w, h = (int(v) for v in args.viewport.split("x"))
    with designer() as d, chromium() as b:
        page = open_tab(b, d.port, w, h)
        inp = page.get_by_label("Knot s (mm)", exact=True)
        s0 = float(inp.input_value())
        samples = []
        loads = []
        for k in range(args.n):
            value = round(s0 + (5.0 if k % 2 == 0 else 0.0) + 0.01 * k, 3)
            t_py = time.perf_counter()
            ms = page.evaluate(JS_MEASURE, ["Knot s (mm)", value])
            wall = (time.perf_counter() - t_py) * 1e3
            samples.append(ms)
            loads.append(os.getloadavg()[0])
            st = status(page)
            print(
                f"change {k + 1:2d}: {ms:7.1f} ms in the browser (wall {wall:7.1f} ms), "
                f"status {st['status']}, max err {st['maxErrMm']} mm"
            )
            time.sleep(0.3)
        tab = next(iter(d.tabs.values()))
        print(
            f"median {statistics.median(samples):.1f} ms over {len(samples)} knot changes "
            f"(compute of the last: {tab._shown.res.timings_ms['total']:.1f} ms); "
            f"1-min load average {min(loads):.2f}–{max(loads):.2f} on {os.cpu_count()} CPUs"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
