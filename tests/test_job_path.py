"""A job's transitions: the least-effort move's path, shaped by how fast the arm can go."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mmlib.model.dynamics import mass_matrix, tip_accel_limit
from mmlib.model.kinematics import ik, jacobian
from mmlib.model.params import MacroParams
from mmlib.stages.flight import fastest_times, flight_time, flight_times
from mmlib.stages.job_path import RUN_UP_M, transition

X, Y = np.array([1.0, 0.0]), np.array([0.0, 1.0])


def length(p: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def test_rest_to_rest_flight_time_is_the_closed_form():
    # from rest to rest the least-effort move's acceleration is 6d/T²(1 − 2t/T): peak 6d/T²
    for d, a in ((0.05, 50.0), (0.3, 20.0)):
        t_min = flight_time(np.zeros(2), np.zeros(2), d * X, np.zeros(2), a)
        assert t_min == pytest.approx(math.sqrt(6 * d / a), rel=1e-6)


def test_flying_straight_on_speeds_up_between():
    # leaving and arriving at v along the chord: a = 6(d − vT)/T² at the ends, so the shortest
    # T solves A·T² + 6vT − 6d = 0 (shorter than cruising at v: it speeds up between)
    v, d, acc = 0.5, 0.1, 50.0
    t_min = flight_time(np.zeros(2), v * X, d * X, v * X, acc)
    assert t_min == pytest.approx(
        (-6 * v + math.sqrt(36 * v * v + 24 * acc * d)) / (2 * acc), rel=1e-6
    )
    assert t_min < d / v


def test_a_straight_on_transition_is_straight():
    a, b = np.array([0.9, 0.0]), np.array([0.97, 0.0])
    p = transition(a, X, b, X, 0.53, 60.0)
    assert np.max(np.abs(p[:, 1])) < 1e-12
    assert np.all(np.diff(p[:, 0]) > 0)


def test_a_turn_back_is_tight_not_a_wide_loop():
    # leaving along +x, the next entry 74 mm behind, entered along −x (the bracket's drawn case)
    a, b = np.array([1.0, 0.0]), np.array([0.926, 0.004])
    p = transition(a, X, b, -X, 0.53, 60.0)
    chord = float(np.linalg.norm(b - a))
    assert length(p) < chord + 8 * RUN_UP_M  # the old loop flew 192 mm between them
    assert np.max(p[:, 0]) < a[0] + 0.01  # it overshoots the exit by a few mm only
    np.testing.assert_allclose(p[-1], b)
    np.testing.assert_allclose(p[0], a + RUN_UP_M * X)  # the lead-out keeps the tangent


def test_tip_accel_limit_meets_a_torque_limit_exactly():
    mp = MacroParams()
    q = np.array([0.98, -0.05])
    for ang in (0.0, 0.7, 2.0):
        u = np.array([math.cos(ang), math.sin(ang)])
        a = tip_accel_limit(q, u, mp)
        th = ik(q[None, :], mp)[0]
        tau = mass_matrix(th, mp) @ np.linalg.solve(jacobian(th[None, :], mp)[0], a * u)
        share = np.abs(tau) / (mp.alpha * np.asarray(mp.tau_limit_Nm))
        assert np.max(share) == pytest.approx(1.0, rel=1e-9)
    assert math.isnan(tip_accel_limit(np.array([3.0, 0.0]), X, mp))  # out of reach


# --- the order's estimate of the fastest flight ------------------------------------------------
def test_the_fastest_straight_flights_are_bang_bang():
    # rest to rest: accelerate half-way, brake half-way, T = 2√(d/A); flying on at v: up to
    # v⁺ = √(v² + A d) and back, T = 2(v⁺ − v)/A
    d, A, v = 0.08, 40.0, 0.53
    z = np.zeros(2)
    rest = fastest_times(z, z, d * X, z, A)
    fly = fastest_times(z, v * Y, d * Y, v * Y, A)  # along y: the estimate is not axis-bound
    assert float(rest) == pytest.approx(2 * math.sqrt(d / A), rel=1e-6)
    assert float(fly) == pytest.approx(2 * (math.sqrt(v * v + A * d) - v) / A, rel=1e-6)


def test_turning_back_costs_the_time_of_braking_and_coming_back():
    # leaving at v and meeting the same point at −v: 2v/A, however short the chord; a flight
    # that must turn back takes longer than one that flies straight on
    v, A = 0.53, 50.0
    z = np.zeros(2)
    assert float(fastest_times(z, v * X, z, -v * X, A)) == pytest.approx(2 * v / A, rel=1e-6)
    back = fastest_times(z, v * X, 0.03 * X, -v * X, A)
    on = fastest_times(z, v * X, 0.03 * X, v * X, A)
    assert float(back) > max(2 * v / A, float(on))


def test_a_turn_shares_the_acceleration():
    # a right angle: the chord and its normal share the acceleration, so the turn takes longer
    # than flying straight on, and no longer than each axis alone at 1/√2 of it
    v, A, d = 0.53, 50.0, 0.05
    z = np.zeros(2)
    t = float(fastest_times(z, v * X, d * Y, v * Y, A))
    assert t > float(fastest_times(z, v * Y, d * Y, v * Y, A))
    assert t <= float(fastest_times(z, v * X, d * Y, v * Y, A / math.sqrt(2))) * (1 + 1e-9)


def test_many_flights_at_once_are_each_flight_alone():
    rng = np.random.default_rng(1)
    p0, p1 = rng.uniform(-0.1, 0.1, (2, 20, 2))
    w0, w1 = rng.uniform(-0.6, 0.6, (2, 20, 2))
    acc = rng.uniform(20, 90, 20)
    many = flight_times(p0, w0, p1, w1, acc)
    one = [flight_time(p0[k], w0[k], p1[k], w1[k], float(acc[k])) for k in range(20)]
    np.testing.assert_allclose(many, one, rtol=1e-12)
    fast = fastest_times(p0, w0, p1, w1, 50.0)
    assert np.all(fast <= flight_times(p0, w0, p1, w1, 50.0) * (1 + 1e-6))  # least effort ≥ optimal
