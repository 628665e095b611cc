"""The Dual arm tab without a browser: inputs → DualArmParams, bad values, study runner, scene
geometry, summary text."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from mmdesigner.dualarm_scene import base_x, chain_points
from mmdesigner.dualarm_state import (
    CURRENT_GRID,
    DualArmInputError,
    DualArmInputs,
    StudyRequest,
    grid_values,
    run_study,
    study_jobs,
)
from mmdesigner.worker import Superseded

from mmlib.dualarm import CONTROLS, DualArmParams, load_named_arm, simulate
from mmlib.dualarm.model import ArmModel, tip


def test_default_inputs_are_the_core_defaults():
    p = DualArmInputs().to_params()
    d = DualArmParams()
    assert p.mass_kg == d.mass_kg == 11.0
    assert p.stiffness_N_m == d.stiffness_N_m == 1e5
    assert p.period_s == pytest.approx(d.period_s)
    assert p.substeps == d.substeps
    assert p.control == "coupled"
    assert p.task.vmax_m_s == d.task.vmax_m_s
    assert p.controller.model_error == pytest.approx(d.controller.model_error)
    # the same parameters give the same run as the CLI's defaults
    assert p == dataclasses.replace(d, task=p.task, controller=p.controller)


def test_inputs_map_units_and_fields():
    p = DualArmInputs(
        mass_kg=5.0,
        stiffness_N_m=1.5e5,
        period_ms=2.0,
        vmax_m_s=0.08,
        model_error_pct=20.0,
        control="master-slave",
    ).to_params()
    assert (p.mass_kg, p.stiffness_N_m, p.control) == (5.0, 1.5e5, "master-slave")
    assert p.period_s == pytest.approx(2e-3)
    assert p.task.vmax_m_s == 0.08
    assert p.controller.model_error == pytest.approx(0.2)
    # the plant's RK4 step stays ≤ 1 ms for long sample periods
    long = DualArmInputs(period_ms=20.0).to_params()
    assert long.period_s / long.n_substeps <= 1e-3 + 1e-12
    assert DualArmInputs(period_ms=5.0).to_params().n_substeps == 5


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"mass_kg": 0.0}, "mass"),
        ({"mass_kg": -1.0}, "mass"),
        ({"mass_kg": float("nan")}, "mass"),
        ({"stiffness_N_m": 0.0}, "stiffness"),
        ({"stiffness_N_m": float("inf")}, "stiffness"),
        ({"stiffness_N_m": "abc"}, "stiffness"),
        ({"period_ms": 0.0}, "period"),
        ({"period_ms": 500.0}, "period"),
        ({"vmax_m_s": 0.0}, "vmax"),
        ({"vmax_m_s": 0.01}, "vmax"),  # too slow to finish lift + turn in 2 s
        ({"model_error_pct": -5.0}, "model error"),
        ({"model_error_pct": 100.0}, "model error"),
        ({"control": "magic"}, "control"),
        ({"control": None}, "control"),
    ],
)
def test_bad_inputs_are_rejected_with_a_name(change, words):
    with pytest.raises(DualArmInputError) as e:
        DualArmInputs(**change).to_params()
    assert words in str(e.value).lower()
    assert isinstance(e.value, ValueError)  # the tab's guard turns ValueErrors into notifications


def test_study_jobs_cover_the_grid_for_both_controls():
    base = DualArmInputs(period_ms=4.0).to_params()
    masses, ks = grid_values("quick (3 × 3)", base)
    jobs = study_jobs(StudyRequest(base, masses, ks))
    assert len(jobs) == 2 * len(masses) * len(ks)
    assert {j.control for j in jobs} == set(CONTROLS)
    assert all(j.period_s == pytest.approx(4e-3) for j in jobs)  # the tab's T carries over
    assert sorted({j.mass_kg for j in jobs}) == sorted(masses)


def test_run_study_small_grid_serial_matches_simulate():
    base = DualArmInputs().to_params()
    req = StudyRequest(base, (11.0,), (1e5,), workers=1)
    seen: list[float] = []
    st = run_study(req, seen.append)
    assert st.max_rel_err_mm.shape == (2, 1, 1)
    assert seen[0] == 0.0 and seen[-1] == 1.0
    ref = simulate(base)
    assert st.max_rel_err_mm[0, 0, 0] == pytest.approx(ref.summary["max_rel_err_mm"])
    assert st.ratio("max_abs_err_mm")[0, 0] > 1.0  # coupled beats master-slave on absolute error


def test_run_study_is_cancelled_by_its_progress_callback():
    base = DualArmInputs().to_params()
    req = StudyRequest(base, (2.0, 5.0), (2e4, 1e5), workers=1)
    calls = []

    def progress(f: float) -> None:
        calls.append(f)
        if f > 0:
            raise Superseded

    with pytest.raises(Superseded):
        run_study(req, progress)
    assert len(calls) == 2  # stopped after the first of 8 runs


def test_empty_grid_is_rejected():
    with pytest.raises(DualArmInputError):
        run_study(StudyRequest(DualArmParams(), (), (1e5,), workers=1), lambda f: None)


@pytest.mark.parametrize("name", ["corke", "puma760"])
def test_drawn_chain_ends_at_the_models_gripper(name):
    p = load_named_arm(name)
    m = ArmModel.from_params(p)
    for q in (np.array(p.q_init_rad), np.array(p.q_init_rad) + np.array([0.2, -0.3])):
        pts = chain_points(p, q)
        assert pts[0] == pytest.approx((p.base_y_m, p.base_z_m))
        assert pts[-1] == pytest.approx(tip(m, q), abs=1e-12)


def test_arms_are_drawn_2p2_m_apart_and_grippers_meet():
    assert base_x("puma760") - base_x("corke") == pytest.approx(2.2)
    a, b = load_named_arm("corke"), load_named_arm("puma760")
    pa = chain_points(a, np.array(a.q_init_rad))[-1]
    pb = chain_points(b, np.array(b.q_init_rad))[-1]
    assert np.linalg.norm(pa - pb) < 1e-5


def test_summary_markdown_lists_the_spec_figures():
    from mmdesigner.panels.dualarm_summary import summary_markdown

    r = simulate(DualArmParams())
    md = summary_markdown(r)
    for word in ("stable", "saturated fraction", "max relative error", "max absolute error"):
        assert word in md
    assert "gains meet the theorem's bounds | yes" in md
    # every row is a two-column markdown row (no stray pipes)
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and "---" not in ln]
    assert all(ln.count("|") == 3 for ln in rows)


def test_current_grid_takes_the_tabs_mass_and_stiffness():
    base = DualArmInputs(mass_kg=7.0, stiffness_N_m=3e4).to_params()
    assert grid_values(CURRENT_GRID, base) == ((7.0,), (3e4,))
    with pytest.raises(DualArmInputError):
        grid_values("nope", base)


def test_friction_and_joint_rates_map_to_the_core():
    p = DualArmInputs(friction=False, velocity="difference").to_params()
    assert p.friction is False and p.controller.velocity == "difference"
    d = DualArmInputs().to_params()
    assert d.friction is True and d.controller.velocity == DualArmParams().controller.velocity
    with pytest.raises(DualArmInputError, match="joint rates"):
        DualArmInputs(velocity="tachometer").to_params()


def test_run_once_linearises_the_coupled_loop_only():
    from mmdesigner.dualarm_state import run_once

    out = run_once(DualArmInputs(stiffness_N_m=1.5e5).to_params())
    assert out.loop is not None and not out.loop.stable and not out.result.stable
    assert run_once(DualArmInputs(control="master-slave").to_params()).loop is None


def test_stability_map_reports_progress_and_is_superseded_between_evaluations():
    from mmdesigner.dualarm_state import run_stability_map
    from mmdesigner.panels.dualarm_map import map_markdown

    base = DualArmInputs().to_params()
    seen: list[float] = []
    m = run_stability_map(base, seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and m.status == "done"
    i5 = int(np.flatnonzero(np.isclose(m.periods_s, 0.005))[0])
    assert 1e5 < m.k_max_friction_N_m[i5] < 1.5e5
    md = map_markdown(m)
    assert "| 5 |" in md and "> 1e6" in md  # short periods: stable past the scanned range
    calls = []

    def progress(f: float) -> None:
        calls.append(f)
        if len(calls) > 3:
            raise Superseded

    with pytest.raises(Superseded):
        run_stability_map(base, progress)
    assert calls[-1] == 0.0  # raised while polling inside the first period, not after it


@pytest.mark.parametrize("viewport", [(1024, 768), (1280, 800), (1920, 1080)])
def test_the_dual_arm_is_framed_where_the_control_panel_leaves_the_canvas_free(viewport):
    """Both arms, their pedestals and labels lie in the canvas left of the control panel (the
    plots panel docked right takes 300 px of the page), filling most of it."""
    from mmdesigner.dualarm_scene import VIEW_FILL, extent, framed_view, project
    from mmdesigner.panels.contour import free_width

    arms = {"a": load_named_arm("corke"), "b": load_named_arm("puma760")}
    pts = extent(arms, {"a": base_x("corke"), "b": base_x("puma760")})
    w, h, fov = viewport[0] - 300.0, float(viewport[1]), np.radians(75.0)  # (viser's)
    free = free_width(w)
    look, pos = framed_view(pts, w, h, fov, free)
    px = project(pts, look, pos, w, h, fov)
    lo, hi = px.min(axis=0), px.max(axis=0)
    assert lo[0] > 0 and hi[0] < free and lo[1] > 0 and hi[1] < h, (lo, hi, free)
    fill = max((hi[0] - lo[0]) / free, (hi[1] - lo[1]) / h)
    assert fill == pytest.approx(VIEW_FILL, abs=0.01)
    assert 0.5 * (lo[0] + hi[0]) == pytest.approx(0.5 * free, abs=2.0)
    assert np.dot(pos - look, [1.9, 2.3, 0.7]) > 0  # seen from the side the tab opened with


def test_the_fig4_charts_are_labelled_with_the_default_grid_before_a_study():
    """Before the study runs, the charts' legends read "0 kg, K=0e+00"; they name the masses
    and stiffnesses the default grid will run."""
    from mmdesigner.panels.dualarm_study import DEFAULT_KS, DEFAULT_MS, fig4_picks

    picks = fig4_picks(None)
    assert {DEFAULT_MS[i] for i, _ in picks} == {DEFAULT_MS[0], DEFAULT_MS[len(DEFAULT_MS) // 2],
                                                  DEFAULT_MS[-1]}  # fmt: skip
    assert all(DEFAULT_MS[i] > 0 and DEFAULT_KS[j] > 0 for i, j in picks)
