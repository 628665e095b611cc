"""End-to-end tests of the designer in headless Chromium (Debian's chromium + Playwright)."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from mmdesigner.panels.knots import KNOT_POSITION

from .harness import (
    MAKES_A_PICTURE,
    number_input,
    plot_pixels,
    set_number,
    status,
    wait_repainted,
    wait_result,
)

pytestmark = pytest.mark.browser

TRAJ_COLUMNS = [
    "t_s",
    "s_m",
    "S_m",
    "x_spot_m",
    "y_spot_m",
    "x_macro_m",
    "y_macro_m",
    "theta_M1_rad",
    "theta_M2_rad",
    "omega_M1_rad_s",
    "omega_M2_rad_s",
    "alpha_M1_rad_s2",
    "alpha_M2_rad_s2",
    "tau_M1_Nm",
    "tau_M2_Nm",
    "x_micro_m",
    "y_micro_m",
    "theta_m1_deg",
    "theta_m2_deg",
    "contour_id",
    "laser_on",
    "power_rel",
]
SIM_COLUMNS = [
    "t_s",
    "x_spot_m",
    "y_spot_m",
    "x_target_m",
    "y_target_m",
    "err_m",
    "theta_M1_rad",
    "theta_M2_rad",
    "tau_M1_Nm",
    "tau_M2_Nm",
    "theta_m1_deg",
    "theta_m2_deg",
    "u_m1_V",
    "u_m2_V",
    "laser_on",
    "contour_id",
]
SQUARE_CSV = b"x_mm,y_mm\n800,-150\n1000,-150\n1000,50\n800,50\n800,-150\n"
ROOT = Path(__file__).resolve().parents[2]


def read_csv(path: str) -> tuple[list[str], np.ndarray]:
    text = Path(path).read_text()
    rows = list(csv.reader(io.StringIO(text)))
    header = [h.strip() for h in rows[0]]
    return header, np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)


def download(page, button: str):
    with page.expect_download(timeout=60_000) as d:
        page.get_by_role("button", name=button).click()
    return d.value


@MAKES_A_PICTURE
def test_readme_screenshot(server, browser, tmp_path):
    """Runs first, alone in the browser: the README's screenshot (to docs/figures when
    MMDESIGNER_SCREENSHOT=1)."""
    from .harness import open_tab

    page = open_tab(browser, server.port, 1600, 1000)
    page.get_by_role("button", name="Play").click()
    page.wait_for_timeout(2500)  # a picture, not a check: let the arm move along P
    page.get_by_role("button", name="Pause").click()
    out = tmp_path / "designer.png"
    page.screenshot(path=str(out))
    page.close()
    assert out.stat().st_size > 10_000
    if os.environ.get("MMDESIGNER_SCREENSHOT") == "1":
        dest = ROOT / "docs" / "figures" / "designer.png"
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(out, dest)


def test_opens_with_default_result(page):
    st = status(page)
    assert st["status"] == "ok"
    assert float(st["nKnots"]) > 2  # auto-placed knots
    assert abs(float(st["lengthM"]) - 0.730868) < 1e-5  # the reference contour
    assert float(st["maxErrMm"]) < 1.0  # split: well under the unsplit ~6 mm
    assert page.locator(".uplot").count() == 4
    assert page.get_by_role("button", name="Upload contour").count() == 1
    assert page.get_by_role("button", name="Export trajectory CSV").count() == 1
    assert "unsplit max error" in page.inner_text("body")


def test_moving_a_knot_updates_the_plots(page):
    before = status(page)
    pixels = plot_pixels(page)  # micro offsets: they follow P − P_M, so any knot move shows
    inp = number_input(page, KNOT_POSITION)
    s0 = float(inp.input_value())
    set_number(page, KNOT_POSITION, round(s0 + 20.0, 3))
    after = wait_result(page, int(before["gen"]))
    assert after["status"] in ("ok", "field")
    assert after["maxErrMm"] != before["maxErrMm"]
    wait_repainted(page, pixels)
    assert abs(float(inp.input_value()) - (s0 + 20.0)) < 1e-6


def test_export_trajectory_csv_columns_and_values(page):
    st = status(page)
    d = download(page, "Export trajectory CSV")
    assert d.suggested_filename == "paper_fig2_trajectory.csv"  # named after the contour
    header, a = read_csv(d.path())
    assert header == TRAJ_COLUMNS
    col = {k: a[:, i] for i, k in enumerate(header)}
    dt = np.diff(col["t_s"])
    assert col["t_s"][0] == 0.0 and np.allclose(dt, 1e-4, rtol=1e-6)  # one row per micro period
    assert np.all(np.diff(col["s_m"]) >= -1e-12)
    assert col["s_m"][-1] == pytest.approx(float(st["lengthM"]), abs=1e-6)
    # the spot starts and ends at the reference contour's ends (750, -200) and (780, -20) mm
    assert (col["x_spot_m"][0], col["y_spot_m"][0]) == pytest.approx((0.75, -0.2), abs=1e-9)
    assert (col["x_spot_m"][-1], col["y_spot_m"][-1]) == pytest.approx((0.78, -0.02), abs=1e-6)
    # spot = macro tip + micro offset rotated by θM2 (docs/interfaces.md, "Planned trajectory CSV")
    c, s = np.cos(col["theta_M2_rad"]), np.sin(col["theta_M2_rad"])
    xs = col["x_macro_m"] + c * col["x_micro_m"] - s * col["y_micro_m"]
    ys = col["y_macro_m"] + s * col["x_micro_m"] + c * col["y_micro_m"]
    assert np.max(np.hypot(xs - col["x_spot_m"], ys - col["y_spot_m"])) < 1e-6
    assert np.all(np.isfinite(a))
    # one contour: index 0, the laser on throughout, power = spot speed ÷ v_const (ramps < 1)
    assert np.all(col["contour_id"] == 0) and np.all(col["laser_on"] == 1)
    assert col["power_rel"][0] == 0 and np.max(col["power_rel"]) == pytest.approx(1.0)
    d2 = download(page, "Export simulation CSV")
    header2, b = read_csv(d2.path())
    assert header2 == SIM_COLUMNS
    assert np.max(b[:, header2.index("err_m")]) * 1e3 == pytest.approx(
        float(st["maxErrMm"]), rel=1e-3
    )


def test_export_waits_for_a_running_computation(page):
    before = status(page)
    inp = number_input(page, KNOT_POSITION)
    s_new = round(float(inp.input_value()) + 10.0, 3)
    set_number(page, KNOT_POSITION, s_new)
    d = download(page, "Export trajectory CSV")  # clicked while the job may still run
    after = wait_result(page, int(before["gen"]))
    header, a = read_csv(d.path())
    assert a[-1, header.index("s_m")] == pytest.approx(float(after["lengthM"]), abs=1e-6)
    # the export belongs to the new design: save it and compare the knot it holds
    d2 = download(page, "Save design")
    design = json.loads(Path(d2.path()).read_text())
    assert s_new * 1e-3 in [pytest.approx(v, abs=1e-9) for v in design["knots_s_m"]]


def test_a_saved_design_runs_headless_to_the_designers_export(page, tmp_path):
    """The saved design ("Save design") run through ``mmlib run --design`` (a new process, as a user runs
    it) gives the trajectory the designer's "Export trajectory CSV" gives, to the CSV's last
    printed digit (a one-shot run takes the interpreted kernels, which agree with the designer's
    compiled ones to about 1e-13: enough to round the ninth decimal the other way now and then)."""
    import subprocess
    import sys

    before = status(page)
    inp = number_input(page, KNOT_POSITION)
    set_number(page, KNOT_POSITION, round(float(inp.input_value()) + 3.0, 3))  # a hand-made knot
    wait_result(page, int(before["gen"]))
    exported = read_csv(download(page, "Export trajectory CSV").path())
    design = tmp_path / "design.json"
    shutil.copyfile(download(page, "Save design").path(), design)
    out = tmp_path / "headless.csv"
    cmd = [sys.executable, "-m", "mmlib.cli", "run", "--design", str(design), "--out", str(out)]
    subprocess.run([*cmd, "--quiet"], check=True, timeout=300)
    header, a = read_csv(str(out))
    assert header == exported[0] and a.shape == exported[1].shape
    np.testing.assert_allclose(a, exported[1], rtol=0, atol=1.5e-9)


def test_save_and_load_design(page):
    d = download(page, "Save design")
    saved = json.loads(Path(d.path()).read_text())
    assert saved["format"] == "mmdesigner-design"
    before = status(page)
    page.get_by_role("button", name="Add knot").click()
    mid = wait_result(page, int(before["gen"]))
    assert int(mid["nKnots"]) == int(before["nKnots"]) + 1
    page.locator("input[type=file]").nth(1).set_input_files(
        files=[
            {"name": "d.json", "mimeType": "application/json", "buffer": json.dumps(saved).encode()}
        ]
    )
    back = wait_result(page, int(mid["gen"]))
    assert back["nKnots"] == before["nKnots"]
    assert back["maxErrMm"] == before["maxErrMm"]


def test_uploading_a_csv_contour_changes_the_result(page):
    before = status(page)
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "square.csv", "mimeType": "text/csv", "buffer": SQUARE_CSV}]
    )
    after = wait_result(page, int(before["gen"]))
    assert abs(float(after["lengthM"]) - 0.8) < 1e-9  # 4 × 200 mm, closed
    assert after["status"] in ("ok", "field")
    assert after["maxErrMm"] != before["maxErrMm"]


def test_two_tabs_do_not_interfere(server, browser, page):
    from .harness import open_tab

    a = page  # the module's tab (now on the uploaded square)
    b = open_tab(browser, server.port, 900, 650)
    try:
        sa, sb = status(a), status(b)
        assert abs(float(sb["lengthM"]) - 0.730868) < 1e-5  # a new tab opens on the reference
        set_number(
            a,
            KNOT_POSITION,
            round(float(number_input(a, KNOT_POSITION).input_value()) + 5, 3),
        )
        sa2 = wait_result(a, int(sa["gen"]))
        assert abs(float(sa2["lengthM"]) - 0.8) < 1e-9
        set_number(
            b,
            KNOT_POSITION,
            round(float(number_input(b, KNOT_POSITION).input_value()) + 7, 3),
        )
        sb2 = wait_result(b, int(sb["gen"]))
        assert abs(float(sb2["lengthM"]) - 0.730868) < 1e-5  # B kept its own contour
        assert status(a) == sa2  # A saw nothing of B's change
        assert len(server.tabs) == 2
    finally:
        b.close()


def test_export_mcap_and_scan_head_stream(page):
    """The Export panel's controller exports: the stream file's header and records, the MCAP
    file's JointTrajectory read back by the MCAP project's reader."""
    pytest.importorskip("rosbags")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from mmlib.io.xy2_file import read_stream

    d = download(page, "Export scan head stream")
    # named after the drawing in force, as the CSVs are (the tests before this one load some)
    stem = d.suggested_filename.removesuffix("_stream_xy2-100.xy2")
    assert stem and stem != d.suggested_filename
    f = read_stream(Path(d.path()).read_bytes())
    assert f.header["bits"] == 16 and f.header["tick_s"] == 1e-5
    assert f.records["gate"].max() == 1 and len(f.records) > 1000
    m = download(page, "Export MCAP (ROS 2)")
    assert m.suggested_filename == f"{stem}_trajectory.mcap"
    with open(m.path(), "rb") as fh:
        topics = {ch.topic: dec for _s, ch, _m, dec in
                  make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()}  # fmt: skip
    jt = topics["/joint_trajectory"]
    assert list(jt.joint_names) == ["shoulder", "elbow"] and len(jt.points) > 100
    assert {"/joint_states", "/spot", "/spot_error", "/galvo"} <= set(topics)
