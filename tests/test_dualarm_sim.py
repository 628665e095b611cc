"""The paper's §4 results, reproduced in simulation (seed 001)."""

import json

import numpy as np
import pytest

from mmlib.dualarm.controller import ControllerParams
from mmlib.dualarm.simulate import CSV_COLUMNS, SUMMARY_KEYS, DualArmParams, simulate


@pytest.fixture(scope="module")
def k1e5():
    return simulate(DualArmParams(stiffness_N_m=1.0e5))


@pytest.fixture(scope="module")
def k15e5():
    return simulate(DualArmParams(stiffness_N_m=1.5e5))


def _window(r, t0, t1):
    m = (r.t >= t0) & (r.t < t1)
    return r.rel_err_mm[m]


def test_summary_keys_exact(k1e5):
    s = k1e5.summary
    assert tuple(s) == SUMMARY_KEYS
    assert len(s["max_abs_tau_Nm"]) == 4
    assert {"ks", "kd", "C", "meets_bounds"} <= set(s["gains"])
    json.dumps(s)  # serialisable


def test_summary_metrics_consistent(k1e5):
    """RMS ≤ max; the tracking phase leaves out the start-up peak; the internal force is K X_r
    (X_rd ≈ 0 here: the grippers meet), so its peak is K times the peak relative error."""
    s, r = k1e5.summary, k1e5
    assert 0 < s["rms_rel_err_mm"] < s["max_rel_err_mm"]
    assert 0 < s["rms_abs_err_mm"] < s["max_abs_err_mm"]
    late = r.rel_err_mm[r.t >= 0.5]
    assert s["tracking_max_rel_err_mm"] == pytest.approx(late.max())
    assert s["tracking_rms_rel_err_mm"] == pytest.approx(np.sqrt(np.mean(late**2)))
    assert s["tracking_max_rel_err_mm"] < s["max_rel_err_mm"]  # the start-up transient is out
    assert s["max_int_force_N"] == pytest.approx(1e5 * s["max_rel_err_mm"] * 1e-3, rel=0.01)


@pytest.mark.parametrize("bad", [-0.1, 2.0, 5.0])
def test_startup_window_validated(bad):
    with pytest.raises(ValueError, match="start-up window"):
        DualArmParams(startup_s=bad)


def test_k1e5_stable_small_relative_error_jitter_at_turn(k1e5):
    s = k1e5.summary
    assert s["stable"] and s["saturated_fraction"] == 0.0
    assert s["gains"]["meets_bounds"]
    assert s["max_rel_err_mm"] < 1.5 and s["max_abs_err_mm"] < 1.0
    # the turn (the arc runs t ≈ 0.61 … 1.34 s): a brief bump well above the calm push phase
    turn = _window(k1e5, 0.6, 0.9).max()
    calm = np.median(_window(k1e5, 1.35, 1.75))
    assert turn > 5 * calm and turn > 0.2
    # the end of the run has settled below the initial transient
    assert _window(k1e5, 1.3, 1.8).max() < 0.5 * _window(k1e5, 0.0, 0.4).max()


def test_k15e5_saturates_quickly_through_the_internal_force(k15e5, k1e5):
    """Paper §4/§5: a stiffer object makes D̂ (its ĥ = K(X − X_ref) term) large and the torques
    saturate quickly. Here arm a's joint 3 (70 N·m) saturates from t ≈ 0.18 s, while the model-error
    transient of the relative position is loaded by K into the internal force."""
    s = k15e5.summary
    assert not s["stable"] and s["saturated_fraction"] > 0.02
    first = k15e5.t[np.any(k15e5.saturated, axis=1)][0]
    assert first < 0.3  # "quickly"
    assert k15e5.saturated[:, 1].any()  # a3
    f15, f10 = (np.abs(r.f_int_N).max() for r in (k15e5, k1e5))
    assert f15 > 1.2 * f10  # the internal force grows with K at a similar relative error
    assert not np.any(k1e5.saturated)


def test_b2_does_not_saturate_and_why(k15e5):
    """Not reproduced: the paper shows arm b's joint 2 (FMB2 = 2000 N·m) saturating. At the paper's
    pose a gripper force loads b3 (limit 210) with a lever as long as b2's, so b3 reaches its limit
    first for all but a narrow cone of force directions along b's forearm."""
    from mmlib.dualarm.model import ArmModel, jacobian, load_named_arm

    assert np.max(np.abs(k15e5.tau_Nm[:, 2])) < 0.1 * k15e5.tau_limit_Nm[2]
    b = ArmModel.from_params(load_named_arm("puma760"))
    J = jacobian(b, np.array(b.q_init))
    ang = np.linspace(0, np.pi, 3601)
    f = np.c_[np.cos(ang), np.sin(ang)]
    tau = np.abs(f @ J)  # |Jᵀ f| per unit force, columns b2, b3
    b2_first = tau[:, 0] / 2000.0 > tau[:, 1] / 210.0
    assert b2_first.mean() < 0.05


def test_encoder_difference_rates_halve_the_stiffness_limit():
    """Our finding: with joint rates from encoder differences (not the paper's measured states,
    condition i), the sampled loop goes unstable already at K = 1e5 after the turn."""
    r = simulate(
        DualArmParams(stiffness_N_m=1.0e5, controller=ControllerParams(velocity="difference"))
    )
    assert not r.summary["stable"]
    assert not np.any(r.saturated[r.t < 1.0]) and np.any(r.saturated[r.t > 1.2])


def test_torques_respect_limits(k15e5):
    assert np.all(np.abs(k15e5.tau_Nm) <= k15e5.tau_limit_Nm + 1e-9)


def test_integration_converged(k1e5):
    fine = simulate(DualArmParams(stiffness_N_m=1.0e5, substeps=15))
    assert fine.summary["max_rel_err_mm"] == pytest.approx(k1e5.summary["max_rel_err_mm"], rel=0.01)
    assert fine.summary["max_abs_err_mm"] == pytest.approx(k1e5.summary["max_abs_err_mm"], rel=0.01)


@pytest.fixture(scope="module")
def grid_corners():
    out = {}
    for m, k in ((2.0, 6e4), (14.0, 6e4), (14.0, 2e4), (14.0, 1e5)):
        for c in ("coupled", "master-slave"):
            p = DualArmParams(mass_kg=m, stiffness_N_m=k, control=c)
            out[m, k, c] = simulate(p).summary
    return out


def _ratio(g, m, k, key):
    return g[m, k, "master-slave"][key] / g[m, k, "coupled"][key]


def test_coupled_beats_master_slave_more_for_heavier_objects(grid_corners):
    """Paper Fig. 4: the heavier the object, the more the coupled control beats master-slave —
    in absolute error by far, and in relative error too (master-slave better for light objects)."""
    g = grid_corners
    assert _ratio(g, 2.0, 6e4, "max_abs_err_mm") > 2.0
    assert _ratio(g, 14.0, 6e4, "max_abs_err_mm") > 3 * _ratio(g, 2.0, 6e4, "max_abs_err_mm")
    assert _ratio(g, 14.0, 6e4, "max_rel_err_mm") > 1.0
    assert _ratio(g, 14.0, 6e4, "max_rel_err_mm") > 1.5 * _ratio(g, 2.0, 6e4, "max_rel_err_mm")
    assert all(s["stable"] for s in g.values())


def test_stiffness_trend(grid_corners):
    """Absolute error: coupled gains with stiffness (paper). Relative error: not reproduced — the
    spring holds master-slave's grippers together (its relative error falls with K) while eq 3.2
    cancels the spring with ĥ, so the ratio falls with K (see dualarm_README.md)."""
    g = grid_corners
    assert _ratio(g, 14.0, 1e5, "max_abs_err_mm") > _ratio(g, 14.0, 2e4, "max_abs_err_mm")
    ms_rel = [g[14.0, k, "master-slave"]["max_rel_err_mm"] for k in (2e4, 6e4, 1e5)]
    assert ms_rel[0] > ms_rel[1] > ms_rel[2]
    assert _ratio(g, 14.0, 1e5, "max_rel_err_mm") < _ratio(g, 14.0, 2e4, "max_rel_err_mm")


def test_tracking_phase_relative_error_trends(grid_corners):
    """After the start-up transient (t ≥ 0.5 s) the RMS relative error favours coupled control
    everywhere on these corners, more so for heavier and (weakly, ≈ 8 %) for stiffer objects:
    master-slave's error there is the one-sample lag of the master's motion (≈ V·T) plus the
    unmodelled object, coupled's the friction reversals at the turn (see dualarm_README.md)."""
    g, key = grid_corners, "tracking_rms_rel_err_mm"
    assert all(_ratio(g, m, k, key) > 1.1 for m, k in ((2.0, 6e4), (14.0, 2e4), (14.0, 1e5)))
    assert _ratio(g, 14.0, 6e4, key) > 1.2 * _ratio(g, 2.0, 6e4, key)
    assert _ratio(g, 14.0, 1e5, key) > 1.04 * _ratio(g, 14.0, 2e4, key)


def test_coupled_relative_error_is_the_unmodelled_friction(k1e5):
    """D̂ has no friction: without it in the plant, coupled control's start-up peak and turn bump
    nearly vanish, while master-slave keeps its one-sample lag of the master's motion (V·T)."""
    from mmlib.dualarm import load_named_arm

    a, b = load_named_arm("corke"), load_named_arm("puma760")
    smooth = (a.scaled(friction=0.0), b.scaled(friction=0.0))
    r = simulate(DualArmParams(), smooth)
    assert r.summary["max_rel_err_mm"] < 0.2 < 0.5 < k1e5.summary["max_rel_err_mm"]
    assert _window(r, 0.6, 0.9).max() < 0.05 < 0.3 < _window(k1e5, 0.6, 0.9).max()
    ms = simulate(DualArmParams(control="master-slave"), smooth).summary
    lag_mm = 0.065 * 0.005 * 1e3
    assert ms["tracking_rms_rel_err_mm"] > 0.8 * lag_mm


def test_csv_columns(k1e5):
    text = k1e5.csv()
    lines = text.splitlines()
    assert lines[0].split(",") == list(CSV_COLUMNS)
    assert len(lines) == 1 + len(k1e5.t)
    row = np.array(lines[-1].split(","), float)
    assert row[0] == pytest.approx(2.0)


@pytest.mark.parametrize(
    "kw, msg",
    [({"control": "both"}, "control"), ({"mass_kg": 0.0}, "mass"), ({"stiffness_N_m": -1.0}, "stiffness"),
     ({"period_s": 0.0}, "period"), ({"arm_a_set": "x"}, "arm a")],
)  # fmt: skip
def test_bad_params_raise_value_error(kw, msg):
    with pytest.raises(ValueError, match=msg):
        DualArmParams(**kw)
