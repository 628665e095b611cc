"""The drives' jerk and torque-rate limits: the parameters, both planners under them, the limits
held on the exported 0.1 ms trajectory, and the plan against HiGHS on a finer grid."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path
from unittest.mock import MagicMock

import numpy as np
import pytest
from scipy import sparse
from scipy.optimize import Bounds, linprog

from mmlib.design import PARAMS, SPECS, Design, DrawingOptions, Params
from mmlib.io.contour_io import load_contour, read_contours
from mmlib.io.robot_file import load_robot
from mmlib.model.params import RobotParams
from mmlib.pipeline import make_split, run
from mmlib.planning.planners import plan_under
from mmlib.resources import REFERENCE_CONTOUR
from mmlib.stages import planner_jerk
from mmlib.stages.planner import path_dynamics, plan_paper
from mmlib.stages.planner_jerk import DriveLimits, rate_peaks, rate_rows, with_limits
from mmlib.stages.planner_optimal import plan_optimal
from mmlib.stages.timing import spot_path

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
LIFTED = {"jerk_limit_rad_s3": None, "torque_rate_limit_Nm_s": None}
TARGET = {"jerk_limit_rad_s3": (2000.0, 2000.0), "torque_rate_limit_Nm_s": (1e4, 3e3)}


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


def csv_peaks(c: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Largest |Δα/Δt| and |Δτ/Δt| per joint in a planned trajectory CSV."""
    dt = np.diff(c["t_s"])
    jerk = [np.max(np.abs(np.diff(c[f"alpha_M{i}_rad_s2"])) / dt) for i in (1, 2)]
    rate = [np.max(np.abs(np.diff(c[f"tau_M{i}_Nm"])) / dt) for i in (1, 2)]
    return np.array(jerk), np.array(rate)


# --- the parameters ------------------------------------------------------------------------------
def test_the_robot_file_names_the_drives_limits_and_the_default_design_honours_them():
    robot = load_robot()
    assert robot.macro.jerk_limit_rad_s3 == (2000.0, 2000.0)
    assert robot.macro.torque_rate_limit_Nm_s == (1e4, 3e3)
    assert robot == RobotParams()  # the file and the code's defaults agree
    p = Params.defaults()
    assert p.jerk_limit_rad_s3 == robot.macro.jerk_limit_rad_s3
    assert p.torque_rate_limit_Nm_s == robot.macro.torque_rate_limit_Nm_s
    macro = p.replace(jerk_limit_rad_s3=(500.0, 700.0)).robot(robot).macro
    assert DriveLimits.of(macro) == DriveLimits((500.0, 700.0), (1e4, 3e3))


def test_the_limits_are_schema_parameters_with_flags_that_lift():
    for name, flag in (("jerk_limit_rad_s3", "--jerk-limit"),
                       ("torque_rate_limit_Nm_s", "--torque-rate-limit")):  # fmt: skip
        spec = SPECS[name]
        assert spec in PARAMS and spec.flag == flag and spec.none == "none"
        assert spec.kind is tuple
    import argparse

    from mmlib.cli.options import add_param_flags, params_from_args

    ap = argparse.ArgumentParser()
    add_param_flags(ap)
    args = ap.parse_args(["--jerk-limit", "1500,2500", "--torque-rate-limit", "none"])
    p = params_from_args(args, Params.defaults())
    assert p.jerk_limit_rad_s3 == (1500.0, 2500.0) and p.torque_rate_limit_Nm_s is None


def test_bad_limits_exit_2_with_one_line():
    r = subprocess.run(
        [sys.executable, "-m", "mmlib.cli", "run", str(REFERENCE_CONTOUR), "--jerk-limit", "-5,3"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "jerk" in r.stderr


def test_none_for_one_joint_says_that_none_is_for_both():
    r = subprocess.run(
        [sys.executable, "-m", "mmlib.cli", "run", str(REFERENCE_CONTOUR), "--jerk-limit",
         "none,2000"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    (line,) = r.stderr.strip().splitlines()[-1:]
    assert "'none' is for both joints at once (--jerk-limit none)" in line


def test_design_files_carry_the_limits():
    from mmlib.io.design_file import from_json, to_json

    c = load_contour(REFERENCE_CONTOUR)
    d = Design(c, Params.defaults(jerk_limit_rad_s3=(1234.0, 567.0), torque_rate_limit_Nm_s=None))
    text = to_json(d)
    data = json.loads(text)
    assert data["params"]["jerk_limit_rad_s3"] == [1234.0, 567.0]
    assert data["params"]["torque_rate_limit_Nm_s"] is None
    back = from_json(text)
    assert back.params.jerk_limit_rad_s3 == (1234.0, 567.0)
    assert back.params.torque_rate_limit_Nm_s is None


def test_the_designer_shows_the_limits_with_a_none_box():
    from app.panels.params import ParamsPanel, none_key

    panel = ParamsPanel(MagicMock(), Params.defaults())
    for name in ("jerk_limit_rad_s3", "torque_rate_limit_Nm_s"):
        assert name in panel.input_keys and none_key(name) in panel.input_keys
    values = {"jerk_limit_rad_s3": (900.0, 800.0), none_key("jerk_limit_rad_s3"): False,
              none_key("torque_rate_limit_Nm_s"): True}  # fmt: skip
    assert panel.read("jerk_limit_rad_s3", values.get) == (900.0, 800.0)
    assert panel.read("torque_rate_limit_Nm_s", values.get) is None
    lifted = ParamsPanel(MagicMock(), Params.defaults(**LIFTED))  # an unset pair shows numbers
    assert none_key("jerk_limit_rad_s3") in lifted.input_keys


# --- the planners --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ref_pd():
    c = load_contour(REFERENCE_CONTOUR)
    p = Params.defaults()
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(c, p), robot)
    pd, _st, _msg = path_dynamics(spot_path(c, spline), robot.macro, p.grid_step_m)
    return pd


@pytest.fixture(scope="module")
def ref_spline():
    p = Params.defaults()
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(load_contour(REFERENCE_CONTOUR), p), robot)
    return spline, robot


@pytest.mark.parametrize("planner", ["paper", "optimal"])
def test_lifted_limits_leave_the_plan_as_it_was(ref_pd, planner):
    p = Params.defaults(planner=planner, **LIFTED)
    plan = plan_under(ref_pd, p, None)
    old = plan_paper(ref_pd, 0.53) if planner == "paper" else plan_optimal(ref_pd, 0.53)
    assert plan.drive is None and plan.sdd_node is None
    np.testing.assert_array_equal(plan.x, old.x)


@pytest.mark.parametrize("planner", ["paper", "optimal"])
def test_the_planners_table_passes_the_last_plan_on_for_a_warm_replan(ref_pd, planner):
    """plan_under with ``prior`` (the plan before a limit changed): one program, not the
    cold sequence, and a plan under the new limit."""
    p = Params.defaults(planner=planner)
    last = plan_under(ref_pd, p, None)
    new = p.replace(jerk_limit_rad_s3=(1900.0, 2000.0))
    again = plan_under(ref_pd, new, None, prior=last)
    cold = plan_under(ref_pd, new, None)
    assert last.drive is not None and last.drive.iterations > 1
    assert again.ok and again.drive is not None and again.drive.iterations == 1
    assert again.drive.limits.jerk_rad_s3 == (1900.0, 2000.0)
    assert again.drive.peak_ratio["jerk_M1"] <= 1.0 + 1e-6
    assert again.duration == pytest.approx(cold.duration, rel=5e-3)


@pytest.mark.parametrize("planner", ["paper", "optimal"])
def test_the_exported_csv_holds_the_limits(tmp_path, planner):
    """Finite differences of alpha_M* and tau_M* between the 0.1 ms rows, as a drive sees them:
    under the limits (1 % for the sampling), the torque from 0 at rest to 0 at rest."""
    out, summ = tmp_path / "t.csv", tmp_path / "s.json"
    r = subprocess.run(
        [sys.executable, "-m", "mmlib.cli", "run", str(REFERENCE_CONTOUR), "--planner", planner,
         "--out", str(out), "--summary", str(summ)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    c = read_csv(out)
    jerk, rate = csv_peaks(c)
    assert np.all(jerk <= 1.01 * np.array([2000.0, 2000.0])), jerk
    assert np.all(rate <= 1.01 * np.array([1e4, 3e3])), rate
    assert jerk[0] >= 0.97 * 2000.0  # the binding limit is used, not a timid plan
    for i in (1, 2):
        assert abs(c[f"tau_M{i}_Nm"][0]) < 1e-9 and abs(c[f"tau_M{i}_Nm"][-1]) < 1e-6
    s = json.loads(summ.read_text())
    assert s["binding_limit"] == "jerk_M1"
    assert 0.0 < s["limits_cost_s"] <= 0.05 * s["unlimited_duration_s"]
    assert s["duration_s"] == pytest.approx(s["unlimited_duration_s"] + s["limits_cost_s"], 1e-5)
    np.testing.assert_allclose(s["max_jerk_rad_s3"], jerk, rtol=1e-3)
    # the elbow joint angle θM2 − θM1 (a controller's joint 2) sees the drives' difference
    elbow = np.diff(c["alpha_M2_rad_s2"] - c["alpha_M1_rad_s2"]) / np.diff(c["t_s"])
    assert s["max_elbow_jerk_rad_s3"] == pytest.approx(np.max(np.abs(elbow)), rel=1e-3)
    assert s["max_err_mm"] <= 0.02


def test_the_unlimited_plan_steps_and_the_summary_says_so():
    res = run(Design(load_contour(REFERENCE_CONTOUR), Params.defaults(**LIFTED)))
    s = res.summary
    assert s["binding_limit"] is None and s["limits_cost_s"] is None
    assert s["jerk_limit_rad_s3"] is None
    assert s["max_jerk_rad_s3"][0] > 1e5  # a step in acceleration at t = 0


def test_the_rows_predict_what_the_trajectory_shows():
    """The rate rows' value on the grid (dα/dt = f_sp S⃛ + 3 f_sh Ṡ S̈ + g Ṡ³ and its torque
    twin) against finite differences of the sampled trajectory, at a tighter limit."""
    c = load_contour(REFERENCE_CONTOUR)
    p = Params.defaults(jerk_limit_rad_s3=(800.0, 800.0), torque_rate_limit_Nm_s=(2000.0, 800.0))
    res = run(Design(c, p))
    assert res.plan is not None and res.plan.drive is not None
    jerk, rate = rate_peaks(res.traj.t, res.traj.alpha, res.traj.tau)
    grid = res.plan.drive.peak_ratio
    got = np.concatenate([jerk / 800.0, rate / np.array([2000.0, 800.0])])
    want = [grid["jerk_M1"], grid["jerk_M2"], grid["torque_rate_M1"], grid["torque_rate_M2"]]
    np.testing.assert_allclose(got, want, rtol=0.03, atol=0.02)
    assert np.all(got <= 1.01)


def test_a_job_holds_the_limits_where_its_pieces_join(tmp_path):
    """Transitions, run-up and run-out are one planned path: the drives see no step there."""
    out = tmp_path / "j.csv"
    r = subprocess.run(
        [sys.executable, "-m", "mmlib.cli", "job", str(ROOT / "assets/contours/bracket.svg"),
         "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    c = read_csv(out)
    assert len(set(c["contour_id"])) > 2  # several contours and transitions
    jerk, rate = csv_peaks(c)
    assert np.all(jerk <= 1.01 * 2000.0), jerk
    assert np.all(rate <= 1.01 * np.array([1e4, 3e3])), rate


# --- the cross-check -------------------------------------------------------------------------------
def highs_fine(pd, limits: DriveLimits, S_ref, x_ref, x_cap: float, rounds: int = 1) -> float:
    """The duration of the same discretised problem on ``pd``'s (finer) grid, written out here
    and solved by HiGHS (:func:`highs_fine_once`), the rate rows' tangents taken about
    ``x_ref`` (on grid S_ref); with ``rounds`` > 1 taken again about the last answer, so that
    the answer is the fine problem's own fixed point (a KKT point of it) rather than the
    coarse plan's neighbour."""
    x_at = np.interp(np.asarray(pd.S), S_ref, x_ref)
    t = math.inf
    for _ in range(rounds):
        t, x_at = highs_fine_once(pd, limits, np.asarray(pd.S), x_at, x_cap)
    return t


def highs_fine_once(pd, limits: DriveLimits, S_ref, x_ref, x_cap: float):
    """The same discretised problem on ``pd``'s (finer) grid, written out here and solved by
    HiGHS in one linear program about ``x_ref`` (on grid S_ref): node x and S̈ (u),
    x_k+1 − x_k = (u_k + u_k+1) ΔS (3/2 on the moving node of a rest interval), |τ| ≤ τmax at
    the nodes, |Ṡ (P d + Q u + R x + Z)| ≤ L at both ends of every interval with L / Ṡ
    replaced by its tangent in x at x_ref (the rows ±(…) + L x / (2 v³) ≤ 3/2 L / v, v the
    reference Ṡ), minimising the duration's first-order change about x_ref.
    Returns its duration and x."""
    names, P, Q, R, Z, L = rate_rows(pd, limits)
    S = np.asarray(pd.S)
    n = len(S) - 1
    N1 = n + 1
    h = np.diff(S)
    x_at = np.maximum(np.interp(S, S_ref, x_ref), 0.0)
    v = np.sqrt(np.maximum(x_at, 1e-4 * float(np.max(x_at))))  # a tangent's x̂, off zero
    eq: list[tuple[int, int, float]] = []  # (row, column, value) triples
    ub: list[tuple[int, int, float]] = []
    b_eq: list[float] = []
    b_ub: list[float] = []

    def add(rows, entries, sign=1.0):
        r = len(b_eq) if rows is eq else len(b_ub)
        rows += [(r, j, sign * val) for j, val in entries]

    for k in range(n):
        wl, wr = h[k], h[k]
        f = 1.0
        if k == 0:
            wl, wr, f = 0.0, 1.5 * h[k], 3.0
        if k == n - 1:
            wl, wr, f = 1.5 * h[k], 0.0, 3.0
        add(eq, [(k + 1, 1.0), (k, -1.0), (N1 + k, -wl), (N1 + k + 1, -wr)])
        b_eq.append(0.0)
        for m in (k, k + 1):
            rest = (k == 0 and m == 0) or (k == n - 1 and m == n)
            vm = v[1] if k == 0 else (v[n - 1] if k == n - 1 else v[m])
            if vm <= 1e-9:
                continue
            mv = 1 if k == 0 else (n - 1 if k == n - 1 else m)  # the node whose Ṡ it has
            for j in range(len(names)):
                p = P[m, j] / (f * h[k])
                live = 0.0 if rest else 1.0
                q, rr, z = (c[k, m - k, j] * live for c in (Q, R, Z))
                e = [(N1 + k + 1, p), (N1 + k, -p), (N1 + m, q), (m, rr)]
                slope = (mv, L[j] / (2.0 * vm**3))
                add(ub, [*e, slope])
                b_ub.append(1.5 * L[j] / vm - z)
                add(ub, [(i, -val) for i, val in e] + [slope])
                b_ub.append(1.5 * L[j] / vm + z)
    for k in range(N1):
        for i in range(2):
            e = [(N1 + k, pd.a[k, i]), (k, pd.b[k, i])]
            add(ub, e)
            b_ub.append(pd.tau_max[i] - pd.c[k, i])
            add(ub, e, -1.0)
            b_ub.append(pd.tau_max[i] + pd.c[k, i])
    for k in range(n):  # the speed bound between nodes, and over zero
        for e in ([(k, 1.0), (N1 + k, h[k])], [(k + 1, 1.0), (N1 + k + 1, -h[k])]):
            add(ub, e)
            b_ub.append(x_cap)
            add(ub, e, -1.0)
            b_ub.append(0.0)

    def matrix(triples, n_rows):
        r, cidx, val = zip(*triples, strict=True)
        return sparse.csr_array((val, (r, cidx)), shape=(n_rows, 2 * N1))

    bounds = [(0.0, x_cap)] * N1 + [(None, None)] * N1
    bounds[0] = bounds[n] = (0.0, 0.0)
    bounds[N1] = bounds[N1 + n] = (0.0, 0.0)
    sv = np.sqrt(np.maximum(v**2, 1e-2 * float(np.max(v**2))))  # −∂T/∂x, T = Σ 2h / (√x + √x')
    dt = h / (sv[:-1] + sv[1:]) ** 2
    weight = np.zeros(N1)
    weight[:-1] += dt / sv[:-1]
    weight[1:] += dt / sv[1:]
    res = linprog(
        np.concatenate([-weight / np.max(weight), np.zeros(N1)]),
        A_ub=matrix(ub, len(b_ub)), b_ub=np.array(b_ub),
        A_eq=matrix(eq, len(b_eq)), b_eq=np.array(b_eq),
        bounds=bounds, method="highs",
    )  # fmt: skip
    assert res.status == 0, res.message
    x, u = res.x[:N1], res.x[N1:]
    from mmlib.stages.planner_jerk import node_times

    return float(node_times(S, x, u)[-1]), x


def test_the_third_order_plan_agrees_with_highs_on_a_finer_grid():
    """The planner's sequence of programs on the 2 mm grid against one program on the 0.5 mm
    grid, written out independently and solved by scipy's HiGHS, linearised about the plan:
    durations within 2 %, on a contour the planner was not tuned for, speed cap lifted."""
    c = load_contour(ROOT / "assets/contours/closed_square.csv")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(c, p), robot)
    coarse, _s, _m = path_dynamics(spline, robot.macro, 2e-3)
    fine, _s, _m = path_dynamics(spline, robot.macro, 0.5e-3)
    limits = DriveLimits(*TARGET.values())
    base = plan_optimal(coarse, None)
    cap = 4.0  # m²/s²: well above what the torques allow, so it does not bind
    plan = with_limits(coarse, base, limits, np.full(coarse.n + 1, cap))
    assert plan.ok and plan.drive is not None
    other = highs_fine(fine, limits, coarse.S, plan.x, cap)
    assert plan.duration == pytest.approx(other, rel=0.02)
    assert math.isfinite(plan.duration) and plan.duration > base.duration


def test_the_third_order_plan_reaches_the_fine_problems_fixed_point_on_the_star():
    """On the star (sharp tips) the plan at about 1000 points against the 4× finer problem's
    fixed point (HiGHS, the tangents taken again about its own answer): within 2 %, speed cap
    lifted."""
    c = load_contour(ROOT / "assets/contours/star.svg")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(c, p), robot)
    step = spline.length / 1000
    coarse, _s, _m = path_dynamics(spline, robot.macro, step)
    fine, _s, _m = path_dynamics(spline, robot.macro, step / 4)
    limits = DriveLimits(*TARGET.values())
    base = plan_optimal(coarse, None)
    plan = with_limits(coarse, base, limits, np.full(coarse.n + 1, np.inf))
    assert plan.ok and plan.drive is not None
    other = highs_fine(fine, limits, coarse.S, plan.x, 1e6, rounds=5)
    assert plan.duration == pytest.approx(other, rel=0.02)


def nlp_rows(pd, limits: DriveLimits, share: np.ndarray):
    """The discretised problem of :func:`highs_fine_once` with Ṡ exact: the rate rows
    √x_m (A z + z0) (m the node whose Ṡ the row has; z = x, u) within ±L, the linear rows
    (x_k+1 − x_k = (w u_k + w' u_k+1) ΔS, the torques, x ≥ 0 between the nodes) as E z = 0
    and G z ≤ g. Returns (A, z0, m, L, E, G, g)."""
    names, P, Q, R, Z, L = rate_rows(pd, limits)
    S = np.asarray(pd.S)
    n, N1, h = len(S) - 1, len(S), np.diff(S)
    A, z0, mi, lim, E, G, g = [], [], [], [], [], [], []
    for k in range(n):
        wl, wr, f = h[k], h[k], 1.0
        if k == 0:
            wl, wr, f = 0.0, 1.5 * h[k], 3.0
        if k == n - 1:
            wl, wr, f = 1.5 * h[k], 0.0, 3.0
        e = np.zeros(2 * N1)
        e[[k + 1, k, N1 + k, N1 + k + 1]] = 1.0, -1.0, -wl, -wr
        E.append(e)
        for m in (k, k + 1):
            rest = (k == 0 and m == 0) or (k == n - 1 and m == n)
            for j in range(len(names)):
                row = np.zeros(2 * N1)
                row[N1 + k + 1] += P[m, j] / (f * h[k])
                row[N1 + k] -= P[m, j] / (f * h[k])
                if not rest:
                    row[N1 + m] += Q[k, m - k, j]
                    row[m] += R[k, m - k, j]
                A.append(row)
                z0.append(0.0 if rest else Z[k, m - k, j])
                mi.append(1 if k == 0 else (n - 1 if k == n - 1 else m))
                lim.append(L[j] * share[k, j])
    for k in range(N1):
        for i in range(2):
            row = np.zeros(2 * N1)
            row[N1 + k], row[k] = pd.a[k, i], pd.b[k, i]
            G += [row, -row]
            g += [pd.tau_max[i] - pd.c[k, i], pd.tau_max[i] + pd.c[k, i]]
    for k in range(n):
        for a, b, w in ((k, N1 + k, h[k]), (k + 1, N1 + k + 1, -h[k])):
            row = np.zeros(2 * N1)
            row[a], row[b] = -1.0, -w
            G.append(row)
            g.append(0.0)
    arr = np.array
    return arr(A), arr(z0), arr(mi), arr(lim), arr(E), arr(G), arr(g)


def slsqp_duration(pd, limits: DriveLimits, share: np.ndarray, x0, u0, maxiter: int = 400) -> float:
    """The duration SLSQP (scipy) reaches on the problem of :func:`nlp_rows`, minimising
    Σ 2 ΔS / (√x_k + √x_k+1) from (x0, u0), the rows exact."""
    from scipy import optimize

    A, z0, mi, lim, E, G, g = nlp_rows(pd, limits, share)
    S = np.asarray(pd.S)
    n, N1, h = len(S) - 1, len(S), np.diff(S)

    def duration(z):
        s = np.sqrt(np.maximum(z[:N1], 1e-12))
        return float(np.sum(2.0 * h / (s[:-1] + s[1:])))

    def duration_grad(z):
        s = np.sqrt(np.maximum(z[:N1], 1e-12))
        d = 2.0 * h / (s[:-1] + s[1:]) ** 2
        out = np.zeros(2 * N1)
        out[:n] -= d / (2.0 * s[:-1])
        out[1:N1] -= d / (2.0 * s[1:])
        return out

    def rows(z):
        s = np.sqrt(np.maximum(z[:N1], 1e-12))[mi]
        v = s * (A @ z + z0)
        return np.concatenate([lim - v, lim + v, g - G @ z])

    def rows_jac(z):
        s = np.sqrt(np.maximum(z[:N1], 1e-12))[mi]
        J = s[:, None] * A
        J[np.arange(len(mi)), mi] += (A @ z + z0) / (2.0 * s)
        return np.vstack([-J, J, -G])

    bounds = [(0.0, None)] * N1 + [(None, None)] * N1
    for i in (0, n, N1, N1 + n):
        bounds[i] = (0.0, 0.0)
    res = optimize.minimize(duration, np.concatenate([x0, u0]), jac=duration_grad, method="SLSQP",
                   bounds=bounds, options={"maxiter": maxiter, "ftol": 1e-12},
                   constraints=[{"type": "ineq", "fun": rows, "jac": rows_jac},
                                {"type": "eq", "fun": lambda z: E @ z, "jac": lambda z: E}])  # fmt: skip
    z = res.x
    assert np.min(rows(z)) > -1e-6 * np.max(lim), f"SLSQP ended outside the rows: {res.message}"
    from mmlib.stages.planner_jerk import node_times

    return float(node_times(S, np.maximum(z[:N1], 0.0), z[N1:])[-1])


def test_the_third_order_plan_is_a_local_optimum_of_the_exact_nonlinear_problem():
    """The programs' rows are tangents of the true ones, so the plan they settle on is a
    KKT point of the nonlinear problem, not only a fixed point of frozen speeds: SLSQP on the
    same discretisation with Ṡ exact (the rows at the share of each limit the planner uses),
    minimising the duration from the plan, gains under
    0.3 % (frozen speeds instead stopped 2 % short of it on this star, at 120 points)."""
    c = load_contour(ROOT / "assets/contours/star.svg")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(c, p), robot)
    pd, _s, _m = path_dynamics(spline, robot.macro, spline.length / 100)
    limits = DriveLimits(*TARGET.values())
    plan = with_limits(pd, plan_optimal(pd, None), limits, np.full(pd.n + 1, np.inf))
    assert plan.ok and plan.drive is not None and plan.sdd_node is not None
    other = slsqp_duration(
        pd, limits, planner_jerk._MARGIN * plan.drive.share, plan.x, plan.sdd_node
    )
    assert other <= plan.duration * (1.0 + 1e-6)  # SLSQP keeps or improves what it starts from
    assert plan.duration <= 1.003 * other, (plan.duration, other)


def test_a_run_is_cancelled_between_the_programs(monkeypatch):
    """The designer drops stale runs: a cancel that comes while the limits are planned ends the
    run there, before the remaining programs."""
    import mmlib.stages.planner_jerk as pj

    solved = []
    real = pj._Problem.solve

    def counting(self, *args):
        solved.append(1)
        return real(self, *args)

    monkeypatch.setattr(pj._Problem, "solve", counting)
    res = run(
        Design(load_contour(REFERENCE_CONTOUR), Params.defaults()), cancel=lambda: len(solved) >= 1
    )
    assert res.status == "cancelled"
    assert len(solved) == 1


def test_the_warm_started_programs_land_on_scipys_optimum(monkeypatch):
    """Each program after the first starts HiGHS from the previous basis (highspy), on the rows
    that bind near the previous answer (the others join where the answer passes them): the
    plan is the one scipy's HiGHS finds solving every full program cold, and each warm
    program takes fewer simplex iterations than the first one."""
    highspy = pytest.importorskip("highspy")
    import mmlib.stages.planner_jerk as pj

    c = load_contour(ROOT / "assets/contours/closed_square.csv")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(c, p), robot)
    pd, _s, _m = path_dynamics(spline, robot.macro, 2e-3)
    limits = DriveLimits(*TARGET.values())
    base = plan_optimal(pd, None)
    cap = np.full(pd.n + 1, 4.0)
    iters: list[int] = []
    real = highspy.Highs.run

    def counting(self):
        out = real(self)
        iters.append(self.getInfo().simplex_iteration_count)
        return out

    monkeypatch.setattr(highspy.Highs, "run", counting)
    warm = with_limits(pd, base, limits, cap)
    monkeypatch.setattr(pj, "highspy", None)
    cold = with_limits(pd, base, limits, cap)
    assert warm.ok and cold.ok and warm.drive.iterations == cold.drive.iterations
    assert warm.duration == pytest.approx(cold.duration, rel=1e-6)
    np.testing.assert_allclose(warm.x, cold.x, rtol=1e-4, atol=1e-6)
    assert len(iters) >= warm.drive.iterations and max(iters[1:]) < iters[0]


@pytest.mark.skipif(planner_jerk.highspy is None, reason="the warm start needs highspy")
def test_a_carried_basis_devex_cycles_on_is_priced_by_steepest_edge(monkeypatch):
    """A program of a job's part-by-part baseline (tests/data/cycling_lp.npz, with the basis
    the previous program left): HiGHS's dual simplex with Devex pricing cycled from that basis
    for good (a million iterations; a cold start takes about 900), and the test suite hung on
    it. Devex runs out of its short budget, and steepest edge from the same basis finds the
    optimum; with no warm pricing left the caller solves it cold."""
    z = np.load(DATA / "cycling_lp.npz")
    A = sparse.csr_array((z["data"], z["indices"], z["indptr"]), shape=tuple(z["shape"]))
    S = planner_jerk.highspy.HighsBasisStatus
    table = (S.kLower, S.kBasic, S.kUpper, S.kZero, S.kNonbasic)
    basis = planner_jerk.highspy.HighsBasis()
    basis.col_status = [table[i] for i in z["col_status"]]
    basis.row_status = [table[i] for i in z["row_status"]]
    basis.valid = True
    bounds = Bounds(z["lb"], z["ub"])
    keys = np.arange(len(z["lo"]))
    args = (z["cost"], A, z["lo"], z["hi"], bounds)
    cold = planner_jerk._highs(*args, None, planner_jerk._Warm(), keys)
    assert cold is not None
    warm = planner_jerk._highs(*args, basis, planner_jerk._Warm(), keys)
    assert warm is not None
    assert z["cost"] @ warm == pytest.approx(z["cost"] @ cold, rel=1e-9)
    devex_only = tuple(t for t in planner_jerk._WARM_TRIES if t[0] == planner_jerk._DEVEX)
    monkeypatch.setattr(planner_jerk, "_WARM_TRIES", devex_only)
    assert planner_jerk._highs(*args, basis, planner_jerk._Warm(), keys) is None  # it cycles
    w = planner_jerk._Warm()
    w.keys, w.rows = keys, planner_jerk._codes(basis.row_status)
    w.cols = planner_jerk._codes(basis.col_status)
    w.values = A @ cold
    got = planner_jerk._solve_lp(*args, keys, w)  # then cold
    assert got is not None
    assert z["cost"] @ got == pytest.approx(z["cost"] @ cold, rel=1e-9)


def _moved_knot(design: Design, robot: RobotParams, by_m: float):
    """The design's spline with its middle knot moved along the contour by ``by_m``."""
    _spline, knots = make_split(design, robot)
    k = np.array(knots, dtype=float)
    k[len(k) // 2] += by_m
    return make_split(design.replace(knots_s=tuple(k)), robot)[0]


@pytest.mark.skipif(planner_jerk.highspy is None, reason="the warm start needs highspy")
def test_a_replan_after_a_small_change_is_one_small_program_from_the_last_plan(monkeypatch):
    """What a study or a script does when a knot moves or a limit changes: the last plan under
    the limits (``prior``) makes the replan one program, from its basis, on the rows that bind
    near it (under half the full program's), and the plan is the cold sequence's to 0.5 %,
    the rate rows held on the grid."""
    import highspy

    c = load_contour(ROOT / "assets/contours/closed_square.csv")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    design = Design(c, p)
    spline, _ = make_split(design, robot)
    pd, _s, _m = path_dynamics(spline, robot.macro, 2e-3)
    limits = DriveLimits(*TARGET.values())
    last = with_limits(pd, plan_optimal(pd, None), limits, np.full(pd.n + 1, np.inf))
    assert last.ok and last.drive is not None and last.drive.basis is not None
    moved, _s, _m = path_dynamics(_moved_knot(design, robot, 0.5e-3), robot.macro, 2e-3)
    changes = [(pd, DriveLimits((2040.0, 2000.0), (1e4, 3e3))), (moved, limits)]
    rows: list[int] = []
    real = highspy.Highs.run

    def counting(self):
        rows.append(self.getNumRow())
        return real(self)

    for new_pd, new_limits in changes:
        base = plan_optimal(new_pd, None)
        cap = np.full(new_pd.n + 1, np.inf)
        cold = with_limits(new_pd, base, new_limits, cap)
        rows.clear()
        monkeypatch.setattr(highspy.Highs, "run", counting)
        warm = with_limits(new_pd, base, new_limits, cap, prior=last)
        monkeypatch.setattr(highspy.Highs, "run", real)
        assert warm.ok and warm.drive.iterations == 1
        assert warm.duration == pytest.approx(cold.duration, rel=5e-3)
        full = 2 * (new_pd.n + 1) + 19 * new_pd.n  # a full program: torques, 19 per interval
        assert 0 < max(rows) < 0.5 * full, (rows, full)
        assert all(v <= 1.0 + 1e-6 for v in warm.drive.peak_ratio.values())


def test_the_rows_an_answer_passes_bring_their_families_beside_them():
    """A program that left rows out and whose answer passes one adds the rows of its kind at
    the nodes beside it, and, with families, the other end and side of the same limit at
    those intervals: the rows that pass next, each round costing a solve."""
    keys = np.arange(16)
    family = np.repeat([100, 101, 102, 200], 4)  # four rows per limit and interval
    keep = np.zeros(16, dtype=bool)
    passed = np.array([1])
    keep[passed] = True
    own = planner_jerk._beside(keys, passed, keep)
    assert own.tolist() == [0, 1, 2, 3]  # keys 1 ± 2
    fam = planner_jerk._beside(family, passed, keep)
    assert fam.tolist() == list(range(12))  # intervals 100 ± 2 of that limit, not the other


@pytest.mark.skipif(planner_jerk.highspy is None, reason="the warm start needs highspy")
def test_a_moved_knot_on_the_star_replans_in_two_solves(monkeypatch):
    """The star's middle knot moved 0.5 mm: the warm replan's answer passes rows of one limit
    near the knot at one end of an interval, then, added alone, at the other; with the rows'
    families the second solve adds both, and there is no third."""
    import highspy

    c = load_contour(ROOT / "assets/contours/star.svg")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    design = Design(c, p)
    spline, _ = make_split(design, robot)
    pd, _s, _m = path_dynamics(spline, robot.macro, spline.length / 1000)
    limits = DriveLimits(*TARGET.values())
    last = with_limits(pd, plan_optimal(pd, None), limits, np.full(pd.n + 1, np.inf))
    moved_spline = _moved_knot(design, robot, 0.5e-3)
    moved, _s, _m = path_dynamics(moved_spline, robot.macro, moved_spline.length / 1000)
    runs: list[int] = []
    real = highspy.Highs.run

    def counting(self):
        runs.append(self.getNumRow())
        return real(self)

    monkeypatch.setattr(highspy.Highs, "run", counting)
    cap = np.full(moved.n + 1, np.inf)
    warm = with_limits(moved, plan_optimal(moved, None), limits, cap, prior=last)
    monkeypatch.setattr(highspy.Highs, "run", real)
    assert warm.ok and warm.drive.iterations == 1
    assert len(runs) == 2, runs
    assert all(v <= 1.0 + 1e-6 for v in warm.drive.peak_ratio.values())


def _closed_square():
    """The closed square's path dynamics at 2 mm, its torque-only plan and no speed cap."""
    c = load_contour(ROOT / "assets/contours/closed_square.csv")
    p = Params.defaults(**TARGET)
    robot = p.robot(RobotParams())
    spline, _ = make_split(Design(c, p), robot)
    pd, _s, _m = path_dynamics(spline, robot.macro, 2e-3)
    cap = np.full(pd.n + 1, np.inf)
    base = plan_optimal(pd, None)
    return pd, base, cap


def test_a_replan_after_a_large_change_is_planned_cold():
    """A warm replan is one program from the last plan's tangents: after the jerk limits are
    lifted (the plan may go much faster) or halved (much slower) the replan is the cold
    sequence's plan, not one program's step from the last one, so a design's plan does not
    hang on the order of its large changes."""
    pd, base, cap = _closed_square()
    last = with_limits(pd, base, DriveLimits(*TARGET.values()), cap)
    for new in (DriveLimits(None, (1e4, 3e3)), DriveLimits((1000.0, 1000.0), (1e4, 3e3))):
        warm = with_limits(pd, base, new, cap, prior=last)
        cold = with_limits(pd, base, new, cap)
        assert abs(warm.duration - last.duration) > 0.1 * last.duration  # a large change
        assert warm.drive.iterations > 1
        assert warm.duration == pytest.approx(cold.duration, rel=1e-6)


@pytest.mark.skipif(planner_jerk.highspy is None, reason="the warm start needs highspy")
def test_a_warm_replan_is_the_program_that_left_the_basis_with_the_change_in_it():
    """The basis a plan carries names the x̄ its program took its tangents at, and a warm
    replan solves that program with the change in it: with no change at all it gives the same
    plan again (not one more step of the sequence), so replanning an unchanged design is a
    no-op."""
    pd, base, cap = _closed_square()
    limits = DriveLimits(*TARGET.values())
    cold = with_limits(pd, base, limits, cap)
    assert cold.drive.basis.x_ref is not None and len(cold.drive.basis.x_ref) == pd.n + 1
    once = with_limits(pd, base, limits, cap, prior=cold)  # one program: its own last
    twice = with_limits(pd, base, limits, cap, prior=once)
    assert once.drive.iterations == twice.drive.iterations == 1
    np.testing.assert_allclose(twice.x, once.x, rtol=0.0, atol=1e-9 * float(np.max(once.x)))
    assert twice.duration == pytest.approx(once.duration, rel=1e-12)


def test_a_trajectory_that_passes_a_limit_is_said_so_with_where_and_how_far():
    """Where the planner cannot bring the exported trajectory under a limit (its replans keep
    at least 30 % of the unlimited speed), the summary says which limits it passes, by how
    much and where, and the command line warns on stderr (exit 0: the plan is written)."""
    t = np.linspace(0.0, 0.1, 1001)
    alpha = np.column_stack([np.where(t > 0.05, 10.0, 0.0), np.zeros_like(t)])  # a step
    traj = MagicMock(t=t, alpha=alpha, tau=np.zeros_like(alpha))
    over = planner_jerk.limits_over(DriveLimits((2000.0, 2000.0), (1e4, 3e3)), traj)
    assert [o["limit"] for o in over] == ["jerk_M1"]
    assert over[0]["max"] == pytest.approx(1e5) and over[0]["ratio"] == pytest.approx(50.0)
    assert over[0]["t_s"] == pytest.approx(0.05, abs=1e-4)
    assert planner_jerk.limits_over(DriveLimits((1e6, 1e6), None), traj) == []
    msg = planner_jerk.limits_message({"drive_limits_over": over, "drive_hold_rounds": 6})
    assert "joint 1's jerk limit 2000 rad/s³" in msg and "50×" in msg
    assert "after 6 replans that slow the arm there" in msg
    # the message says what the replans did: here the first found no plan under the limits
    # tightened where the trajectory passed them
    msg = planner_jerk.limits_message(
        {"drive_limits_over": over, "drive_hold_rounds": 0, "drive_hold_failed": True}
    )
    assert "after" not in msg and "the replan that would slow the arm there found no plan" in msg
    assert planner_jerk.limits_message({"drive_limits_over": None}) is None

    held = run(Design(load_contour(REFERENCE_CONTOUR), Params.defaults()))
    assert held.summary["within_drive_limits"] is True
    assert held.summary["drive_limits_over"] is None
    lifted = run(Design(load_contour(REFERENCE_CONTOUR), Params.defaults(**LIFTED)))
    assert lifted.summary["within_drive_limits"] is None


def test_the_command_line_warns_when_the_trajectory_passes_a_limit(tmp_path):
    """The unsplit baseline on the star (the tolerance raised over its spot error): the arm
    follows the drawn polyline, whose corners step its curvature, and no speed but zero
    holds a jerk limit there."""
    drawing = ROOT / "assets/contours/star.svg"
    summary = tmp_path / "s.json"
    r = subprocess.run(
        [sys.executable, "-m", "mmlib.cli", "run", str(drawing), "--no-split",
         "--tolerance", "10", "--summary", str(summary)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    s = json.loads(summary.read_text())
    assert s["status"] == "ok" and s["within_drive_limits"] is False
    assert s["drive_hold_rounds"] == 6 and s["drive_hold_failed"] is False  # all it may
    peaks = {"jerk": s["max_jerk_rad_s3"], "torque_rate": s["max_torque_rate_Nm_s"]}
    for o in s["drive_limits_over"]:  # each the summary's own peak of that limit's column
        kind, joint = o["limit"].rsplit("_M", 1)
        assert o["max"] == pytest.approx(peaks[kind][int(joint) - 1], abs=0.1)
        assert o["max"] > 1.01 * o["limit_value"]
    lines = [x for x in r.stderr.strip().splitlines() if not x.startswith("note: ")]
    assert len(lines) == 1 and lines[0].startswith("warning: drive limits: ")


def test_a_plan_that_comes_to_rest_inside_the_path_is_planned_with_a_stop_there():
    """At 2 rad/s³ on joint 1 the reference contour's programs bring the arm to rest three
    nodes before its end, on intervals that approach the node as x ∝ (ΔS − σ)² (an endless
    approach). The trajectory took the node for a stop and ran its interval as a
    constant-jerk move that did not fit: S ran backwards 0.16 mm, then jumped 0.55 mm in one
    row with the laser on (a 0.55 mm spot error). Such a node is now planned as a stop, and
    a plan that still cannot be had is not taken."""
    res = run(Design(load_contour(REFERENCE_CONTOUR),
                     Params.defaults(jerk_limit_rad_s3=(2.0, 2000.0))))  # fmt: skip
    assert res.plan.ok, res.message
    tr = res.traj
    assert np.all(np.diff(tr.S) >= -1e-12)
    # the angles move as their rates say (the jump broke this by 6·10⁻⁴ rad in one row)
    drift = (
        np.diff(tr.theta, axis=0) - 0.5 * (tr.omega[1:] + tr.omega[:-1]) * np.diff(tr.t)[:, None]
    )
    assert np.max(np.abs(drift)) < 1e-6
    assert res.summary["max_err_mm"] <= 0.02


def test_a_program_whose_answer_stalls_is_solved_again_with_a_floor_under_its_stops():
    """At 10 rad/s³ on joint 1, the replan that holds the reference contour's sampled
    trajectory had its first program stop a node dead: its first-order time weighs a slow
    node little, so the answer took that node's speed to nothing, an endless interval. The
    sequence gave up, and the plan stayed 1.065× over the limit. With a floor under such nodes
    the replan goes through, and the trajectory holds the limit."""
    res = run(Design(load_contour(REFERENCE_CONTOUR),
                     Params.defaults(jerk_limit_rad_s3=(10.0, 2000.0))))  # fmt: skip
    assert res.plan.ok, res.message
    s = res.summary
    assert s["within_drive_limits"] is True, s["drive_limits_over"]
    assert s["drive_hold_rounds"] >= 1 and not s["drive_hold_failed"]


@pytest.mark.parametrize("jerk", [1.0, 2.0, 3.0])
def test_a_node_a_program_takes_near_rest_does_not_hold_the_sequence_there(jerk):
    """Far below a drive's limits on joint 1 alone (joint 2 at 2000 rad/s³), a program of the
    replans that hold the reference contour's sampled trajectory took nodes near rest; the
    next program's tangents there (slope L / (2 x̂^3/2) at x̂ → 0) kept them so, the replan
    found no plan, and the trajectory stayed 1.06–1.10× over the limit (at 1 rad/s³ in
    9.60 s). The next program now takes its tangents at a share of x̄ at such a node: every
    limit holds, and the plans are faster (1 rad/s³: 4.71 s)."""
    res = run(Design(load_contour(REFERENCE_CONTOUR),
                     Params.defaults(jerk_limit_rad_s3=(jerk, 2000.0))))  # fmt: skip
    assert res.plan.ok, res.message
    s = res.summary
    assert s["within_drive_limits"] is True, s["drive_limits_over"]
    assert not s["drive_hold_failed"]
    assert np.all(np.diff(res.traj.S) >= -1e-12)


@pytest.mark.parametrize("speed", [0.53, None])
def test_a_narrow_detour_under_the_arms_spline_holds_the_limits(tmp_path, speed):
    """A 20 mm tooth 4 mm wide on a 200 mm line: the arm's spline passes under it while the
    spot runs up and down, and the C2 cubic spot timing map through the knots would run
    backwards. PCHIP's map (C1) stepped P_M(σ(s))'s curvature at its knots, and the
    trajectory passed joint 2's jerk limit 22×; the monotone C2 map holds every limit."""
    drawing = tmp_path / "tooth.csv"
    drawing.write_text("x_mm,y_mm\n800,0\n900,0\n902,20\n904,0\n1000,0\n")
    design = Design(load_contour(drawing),
                    Params.defaults(planner="optimal", speed_cap_m_s=speed))  # fmt: skip
    spline, _ = make_split(design, design.params.robot(RobotParams()))
    path = spot_path(design.contour, spline)
    assert path.kind == "monotone" and not path.curvature_steps
    res = run(design)
    assert res.status.value == "ok", res.message
    assert res.summary["within_drive_limits"] is True, res.summary["drive_limits_over"]
    jerk, rate = rate_peaks(res.traj.t, res.traj.alpha, res.traj.tau)
    assert np.all(jerk <= 1.01 * 2000.0) and np.all(rate <= 1.01 * np.array([1e4, 3e3]))


@pytest.mark.parametrize("name", ["star.svg", "bracket.svg"])
def test_a_smooth_path_that_bends_fast_is_slowed_until_its_trajectory_holds_the_limits(name):
    """The speed cap lifted. The star: near its tips the arm's path has g = θ‴ ≈ 8000 rad/m³
    over a dozen grid steps, a fast but smooth change of curvature the rows see and hold
    (taken for a step, its limits were lifted there and the trajectory passed 7×). The
    bracket: an interval across a knot gave its rows the mean of both sides' θ‴ (9 % over)."""
    design = Design(load_contour(ROOT / "assets/contours" / name),
                    Params.defaults(planner="optimal", speed_cap_m_s=None))  # fmt: skip
    res = run(design)
    assert res.status.value == "ok", res.message
    assert res.summary["within_drive_limits"] is True, res.summary["drive_limits_over"]
    assert np.all(res.plan.drive.share <= 1.0)  # no interval had its limits lifted
    jerk, rate = rate_peaks(res.traj.t, res.traj.alpha, res.traj.tau)
    assert np.all(jerk <= 1.01 * 2000.0) and np.all(rate <= 1.01 * np.array([1e4, 3e3]))


def test_only_a_jump_in_the_paths_curvature_counts_as_a_step():
    smooth = np.linspace(1.0, 3.0, 12)[:, None] * np.ones((1, 2))  # g growing along the path
    knot = np.concatenate([np.full(6, -1.0), np.full(6, 2.5)])[:, None]  # a cubic's knot
    jump = np.ones((12, 1))
    jump[5] = 40.0  # a curvature step: the whole jump inside one grid step
    assert not planner_jerk._steps(smooth).any()
    assert not planner_jerk._steps(np.abs(knot)).any()
    assert planner_jerk._steps(jump)[:, 0].tolist() == [i == 5 for i in range(12)]


def test_the_grid_has_a_node_on_every_knot_and_no_step_over_one_and_a_half(ref_spline):
    spline, robot = ref_spline
    step = 1e-3
    pd, _s, _m = path_dynamics(spline, robot.macro, step)
    inner = spline.S[1:-1]
    assert np.all(np.isin(inner, pd.S))  # the knots exactly, not near them
    h = np.diff(pd.S)
    assert h.max() <= 1.5 * step and h.min() >= 0.5 * step * (1 - 1e-9)
    assert pd.S[0] == 0.0 and pd.S[-1] == spline.length


def test_the_rows_read_the_paths_third_derivative_just_inside_each_end(ref_spline):
    """Against a fine grid's one-sided differences: at a knot the two sides differ (a cubic's
    θ‴ jumps there), and each interval's end has its own side, not the interval's mean."""
    spline, robot = ref_spline
    pd, _s, _m = path_dynamics(spline, robot.macro, 1e-3)
    k = int(np.flatnonzero(np.isin(pd.S, spline.S[1:-1]))[0])  # a node on a knot
    eps = 1e-6

    def g(at: float) -> np.ndarray:  # d f_sh / dS over [at, at + eps]
        fine, _s2, _m2 = path_dynamics(spline, robot.macro, S=np.array([at, at + eps]))
        return (fine.f_sh[1] - fine.f_sh[0]) / eps

    left, right = g(pd.S[k] - eps), g(pd.S[k])  # just before and just after the knot
    assert np.max(np.abs(left - right)) > 0.05 * np.max(np.abs(right))  # it does jump
    h = pd.S[k + 1] - pd.S[k]
    for got, want in ((pd.ends[k - 1, 1, 0], left), (pd.ends[k, 0, 0], right)):
        np.testing.assert_allclose(got, want, rtol=0.02, atol=0.02 * np.max(np.abs(want)))
    mean = (pd.f_sh[k + 1] - pd.f_sh[k]) / h
    names, _P, _Q, R, _Z, _L = rate_rows(pd, DriveLimits((2000.0, 2000.0), None))
    np.testing.assert_allclose(R[k, 0], pd.ends[k, 0, 0])  # the rows take the end's side
    assert not np.allclose(R[k, 0], mean)


def test_a_half_millimetre_hole_is_planned_under_the_drive_limits(tmp_path):
    """A 0.5 mm hole (a drawing's smallest feature, and a job's part-by-part baseline plans it
    alone) had a planning grid of two steps on the 1 mm grid, too few for the drive limits'
    rows: "infeasible: the planning grid needs at least four points"."""
    svg = tmp_path / "hole.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" '
                   'viewBox="0 0 10 10"><circle cx="5" cy="5" r="0.25" stroke="black" '
                   'fill="none"/></svg>')  # fmt: skip
    c = read_contours(svg, drawing=DrawingOptions(min_length_m=1e-4))[0][0]
    res = run(Design(c, Params.defaults()))
    assert res.plan.ok, res.message
    assert res.summary["within_drive_limits"] is True, res.summary["drive_limits_over"]
    assert res.summary["max_err_mm"] <= 0.02
