"""The paper's §4 results, reproduced in simulation (seed 001)."""

import json

import numpy as np
import pytest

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


def test_k15e5_saturates(k15e5, k1e5):
    s = k15e5.summary
    assert not s["stable"]
    assert s["saturated_fraction"] > 0.0
    late = k15e5.t > 1.2
    # a growing oscillation: late torques far above the stable run's
    assert (
        np.max(np.abs(k15e5.tau_Nm[late]), axis=0).sum()
        > 1.5 * np.max(np.abs(k1e5.tau_Nm[late]), axis=0).sum()
    )
    assert np.any(k15e5.saturated[late])


def test_torques_respect_limits(k15e5):
    assert np.all(np.abs(k15e5.tau_Nm) <= k15e5.tau_limit_Nm + 1e-9)


def test_integration_converged(k1e5):
    fine = simulate(DualArmParams(stiffness_N_m=1.0e5, substeps=15))
    assert fine.summary["max_rel_err_mm"] == pytest.approx(k1e5.summary["max_rel_err_mm"], rel=0.01)
    assert fine.summary["max_abs_err_mm"] == pytest.approx(k1e5.summary["max_abs_err_mm"], rel=0.01)


@pytest.fixture(scope="module")
def mass_pair():
    out = {}
    for m in (2.0, 14.0):
        for c in ("coupled", "master-slave"):
            out[m, c] = simulate(DualArmParams(mass_kg=m, stiffness_N_m=6e4, control=c)).summary
    return out


def test_coupled_beats_master_slave_more_for_heavier_objects(mass_pair):
    """Absolute (carrying) error: coupled better, increasingly so with mass (paper Fig. 4)."""
    ratio = {m: mass_pair[m, "master-slave"]["max_abs_err_mm"] / mass_pair[m, "coupled"]["max_abs_err_mm"]
             for m in (2.0, 14.0)}  # fmt: skip
    assert ratio[2.0] > 1.5
    assert ratio[14.0] > 1.3 * ratio[2.0]


def test_master_slave_relative_error_is_held_by_the_spring(mass_pair):
    """Our finding (not the paper's): in master-slave the stiff coupling itself holds the grippers
    together, so its relative error stays below the coupled law's (see dualarm_README.md)."""
    for m in (2.0, 14.0):
        assert (
            mass_pair[m, "master-slave"]["max_rel_err_mm"]
            < mass_pair[m, "coupled"]["max_rel_err_mm"]
        )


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
