"""What the 3D view draws, made cheap for software WebGL: the spot path's straight runs merged,
P_M sampled per knot interval, the floor grid as lines."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
from mmdesigner.scene import (
    PM_PER_INTERVAL,
    PM_SAMPLES,
    add_floor_grid,
    pm_samples,
    simplify_polyline,
)


def chord_dev(p: np.ndarray, keep: np.ndarray) -> float:
    """Largest distance of a dropped point from the chord that replaced it."""
    worst = 0.0
    for a, b in itertools.pairwise(keep):
        ab = p[b] - p[a]
        q = p[a : b + 1] - p[a]
        d = np.abs(ab[0] * q[:, 1] - ab[1] * q[:, 0]) / max(float(np.hypot(*ab)), 1e-15)
        worst = max(worst, float(d.max()))
    return worst


def test_a_straight_line_keeps_its_ends_and_the_span_limit():
    p = np.column_stack([np.linspace(0, 1, 2001), np.zeros(2001)])
    k = simplify_polyline(p, 1e-5, max_len=0.1)
    assert k[0] == 0 and k[-1] == 2000
    assert np.all(np.diff(p[k, 0]) <= 0.1 + 1e-12)
    assert 10 <= len(k) - 1 <= 20  # spans of 0.05–0.1: a pass drops every other point


def test_corners_and_noise_within_the_tolerance():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 3000)
    p = np.column_stack([t, np.abs(t - 0.5)]) + rng.normal(0, 2e-6, (3000, 2))  # a V, noisy
    tol = 2e-5
    k = simplify_polyline(p, tol, max_len=10.0)
    assert chord_dev(p, k) <= tol + 1e-15
    assert len(k) < 60  # the noise (0.1 × tol) is merged away
    assert np.min(np.abs(p[k, 0] - 0.5)) < 2e-3  # the corner is kept


def test_fixed_points_stay():
    p = np.column_stack([np.linspace(0, 1, 101), np.zeros(101)])
    fixed = np.zeros(101, dtype=bool)
    fixed[[17, 63]] = True
    k = simplify_polyline(p, 1e-3, max_len=10.0, fixed=fixed)
    assert {0, 17, 63, 100} <= set(k.tolist())
    assert len(k) == 4


def test_pm_samples_per_knot_interval_or_even():
    S = np.array([0.0, 0.1, 0.15, 0.4])
    u = pm_samples(S, 0.4)
    assert len(u) == 3 * PM_PER_INTERVAL + 1
    assert set(S.tolist()) <= set(np.round(u, 12).tolist())  # every knot is drawn
    assert np.all(np.diff(u) > 0)
    many = np.linspace(0.0, 1.0, PM_SAMPLES)  # too many intervals: evenly, at most PM_SAMPLES
    assert len(pm_samples(many, 1.0)) == PM_SAMPLES


def test_floor_grid_lines():
    made = []
    scene = SimpleNamespace(add_line_segments=lambda name, seg, **kw: made.append((name, seg)))
    add_floor_grid(scene, "/g", 1.0, 0.6, 0.1, 0.5, (0.0, 0.0, -0.001))
    cells, sections = dict(made)["/g/cells"], dict(made)["/g/sections"]
    assert cells.shape[1:] == (2, 3) and np.all(cells[..., 2] == -0.001)
    # sections every 0.5 m: x = −0.5, 0, 0.5 (3 lines) and y = −0.3, 0.2 (2); cells the other 12
    assert len(sections) == 5
    assert len(cells) == (11 - 3) + (7 - 2)
    xs = np.unique(np.round(np.concatenate([cells, sections])[:, 0, 0], 9))
    assert np.allclose(xs[[0, -1]], [-0.5, 0.5])
