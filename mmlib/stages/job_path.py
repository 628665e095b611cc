"""A job's path: every contour in its order, joined by laser-off transitions, as one path P.

Each transition leaves a contour along its exit tangent (a straight lead-out), runs the path of
the least-effort move to the next contour's lead-in (a cubic Hermite curve, :func:`transition`)
and enters it along its entry tangent, so P is C1
across every laser switch (skywriting: the spot is on the contour, at speed, when the laser
switches on, and still at it when it switches off). The pieces table says which arc-length span
of P is which contour (laser on) or which transition (laser off).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mmlib.stages.contour import Contour
from mmlib.stages.job_order import Visit

RUN_UP_M = 2e-3  # the straight lead-in / lead-out of a transition (the tangent kept across)
DEFAULT_SPEED_M_S = 0.53  # the spot's speed at a laser switch, when the job does not say
DEFAULT_ACCEL_M_S2 = 50.0  # the arm's acceleration, when the job does not say (m/s²)
TRANSITION_STEP_M = 2e-3  # a transition's curve sampled at about this spacing (laser off)


@dataclass(frozen=True)
class JobPath:
    """P for the whole job and what each stretch of it is."""

    contour: Contour  # the whole path (open)
    starts: np.ndarray = field(compare=False)  # (k,) arc length where each piece begins (m)
    ends: np.ndarray = field(compare=False)  # (k,) where it ends
    ids: np.ndarray = field(compare=False)  # (k,) contour id, -1 for a transition
    on: np.ndarray = field(compare=False)  # (k,) bool: laser on

    def piece(self, s: np.ndarray) -> np.ndarray:
        """Index of the piece holding each arc length."""
        k = np.searchsorted(self.ends, np.asarray(s, dtype=float), side="left")
        return np.clip(k, 0, len(self.ends) - 1)

    def laser(self, s: np.ndarray) -> np.ndarray:
        return self.on[self.piece(s)]

    def local_s(self, s: np.ndarray) -> np.ndarray:
        """Arc length along the piece being worked (the job CSV's s_m)."""
        k = self.piece(s)
        return np.maximum(np.asarray(s, dtype=float) - self.starts[k], 0.0)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.array([1.0, 0.0])


def _exit_tangent(pts: np.ndarray) -> np.ndarray:
    return _unit(pts[-1] - pts[-2])


def _entry_tangent(pts: np.ndarray) -> np.ndarray:
    return _unit(pts[1] - pts[0])


def flight_time(
    p0: np.ndarray, w0: np.ndarray, p1: np.ndarray, w1: np.ndarray, accel: float
) -> float:
    """The shortest time T in which the least-effort move from p0 at velocity w0 to p1 at w1
    keeps its acceleration within ``accel`` (s). The least-effort move (the double integrator's
    minimum of ∫|a|² dt) has an acceleration linear in t, so its peak is at an end:
    a(0) = α, a(T) = α + βT, with β = (6(w1 − w0)T − 12(p1 − p0 − w0 T)) / T³ and
    α = (w1 − w0)/T − βT/2. Bisection on T (the peak falls as T grows, up to the ends' speeds)."""
    dx, dy = float(p1[0] - p0[0]), float(p1[1] - p0[1])
    vx, vy = float(w1[0] - w0[0]), float(w1[1] - w0[1])
    ux, uy = float(w0[0]), float(w0[1])
    lo, hi = 1e-4, 10.0
    for _ in range(40):
        T = math.sqrt(lo * hi)
        Dx, Dy = dx - ux * T, dy - uy * T
        bx, by = (6 * vx * T - 12 * Dx) / T**3, (6 * vy * T - 12 * Dy) / T**3
        ax, ay = vx / T - bx * T / 2, vy / T - by * T / 2
        peak = max(math.hypot(ax, ay), math.hypot(ax + bx * T, ay + by * T))
        lo, hi = (T, hi) if peak > accel else (lo, T)
    return hi


def transition(
    a: np.ndarray, ta: np.ndarray, b: np.ndarray, tb: np.ndarray,
    speed_m_s: float = DEFAULT_SPEED_M_S, accel_m_s2: float = DEFAULT_ACCEL_M_S2,
) -> np.ndarray:  # fmt: skip
    """Points after exit ``a`` (unit tangent ``ta``) up to entry ``b`` (``tb``): a straight
    lead-out to p0, the least-effort move's path to p1 (see :func:`flight_time`), a straight
    lead-in to b. That move is a cubic in time, so its path is the cubic Hermite curve with end
    tangents speed·T·ta and speed·T·tb, T its shortest time at ``accel_m_s2``: the curve the arm
    can fly fastest, not a detour. (The tangents used to be the chord's length, as if the move
    took chord ÷ speed, and a turn back went round a wide loop: the bracket's drawn order flew
    192 mm between points 74 mm apart, slower than stopping and starting again.) Where the
    next entry lies behind the exit, the curve turns back tightly; the arm slows there as
    its torques need."""
    p0, p1 = a + RUN_UP_M * ta, b - RUN_UP_M * tb
    T = flight_time(p0, speed_m_s * ta, p1, speed_m_s * tb, accel_m_s2)
    m = speed_m_s * T
    d = float(np.linalg.norm(p1 - p0))
    n = max(8, int(np.ceil(3.0 * max(d, m) / TRANSITION_STEP_M)))  # the curve ≤ ~3 × that
    u = np.linspace(0.0, 1.0, n + 1)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    curve = h00 * p0 + h10 * m * ta + h01 * p1 + h11 * m * tb
    return np.vstack([curve, b])  # with the previous exit a: a → p0 … p1 → b


Accel = Callable[[np.ndarray, np.ndarray], float]  # the arm's acceleration at a point, along u


def build_job_path(
    contours: list[Contour],
    visits: list[Visit],
    speed_m_s: float = DEFAULT_SPEED_M_S,
    accel: Accel | None = None,
) -> JobPath:
    """P through the visits in order (see the module docstring). ``speed_m_s``: the spot's speed
    where it leaves and meets a contour; ``accel(p, u)``: the arm's acceleration at p along u
    (m/s²; default a constant), which shapes each transition (:func:`transition`)."""
    pieces: list[tuple[np.ndarray, int, bool]] = []
    prev: np.ndarray | None = None
    for v in visits:
        pts = v.path(contours[v.index])
        if prev is not None:
            a, b = prev[-1], pts[0]
            acc = DEFAULT_ACCEL_M_S2
            if accel is not None and float(np.linalg.norm(b - a)) > 1e-9:
                got = accel(0.5 * (a + b), _unit(b - a))
                acc = got if math.isfinite(got) and got > 0 else acc
            tr = transition(a, _exit_tangent(prev), b, _entry_tangent(pts), speed_m_s, acc)
            pieces.append((tr, -1, False))
        pieces.append((pts, v.index, True))
        prev = pts
    chain = [pieces[0][0]]
    starts, ends, ids, on = [], [], [], []
    s = 0.0
    for k, (pts, cid, laser) in enumerate(pieces):
        if k > 0:  # joined to the previous piece's last point
            pts = np.vstack([chain[-1][-1:], pts])
        length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        if k > 0:
            chain.append(pts[1:])
        starts.append(s)
        s += length
        ends.append(s)
        ids.append(cid)
        on.append(laser)
    path = Contour(np.vstack(chain), closed=False, name="job")
    scale = path.length / s if s > 0 else 1.0  # dropped repeats change nothing but rounding
    arr = [np.asarray(x, dtype=float) for x in (starts, ends)]
    return JobPath(path, arr[0] * scale, arr[1] * scale, np.asarray(ids), np.asarray(on))


__all__ = ["RUN_UP_M", "JobPath", "build_job_path", "flight_time", "transition"]
