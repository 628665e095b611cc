"""Spot timing: the s ↔ S correspondence that keeps the spot at the process speed.

[P1]'s step 3 maps contour arc length s linearly onto the spline parameter S between knots, and
its planner bounds Ṡ. The spot then moves at ṡ = Ṡ·ds/dS, which rises wherever the micro covers
more length than the arm (a corner's knot interval: +70 % on the reference contour). Energy per
length — the quality of a cut, weld or mark — is lowest exactly there.

Timing ``spot`` plans the arm's path as a function of s itself: q(s) = IK(P_M(σ(s))) with σ a
smooth monotone map through the knots (σ(s_i) = S_i, so the micro offset P − P_M is still zero at
every knot). The planner's path parameter is then the spot's arc length, its constant level is
the spot's speed, and the torque limits bound the arm along the composed path (eqs 9–14 with
dP/ds = P_M'(σ) σ' and d²P/ds² = P_M''(σ) σ'² + P_M'(σ) σ'').
Timing ``paper`` keeps the linear map (the paper's result is reproduced with it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from mmlib.numerics.kernels import compiled, hermite_eval, tridiagonal_solve
from mmlib.stages.contour import Contour
from mmlib.stages.split import EndCondition, Spline

MIN_SLOPE_SHARE = 0.05  # σ' below this share of its mean: the C2 map is refused for PCHIP's
MAX_PERIODIC_KNOTS = 2000  # the periodic system is solved densely up to this many knots


@dataclass(frozen=True)
class Hermite:
    """A piecewise cubic Hermite map y(x) from values and slopes at the knots (written here:
    scipy.interpolate costs a second to import, and every spot-timed run needs one)."""

    x: np.ndarray = field(compare=False)
    y: np.ndarray = field(compare=False)
    m: np.ndarray = field(compare=False)  # dy/dx at the knots

    def __call__(self, s: np.ndarray, nu: int = 0) -> np.ndarray:
        """y (nu = 0) or its first or second derivative at s."""
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self.x, s, side="right") - 1, 0, len(self.x) - 2)
        h = self.x[i + 1] - self.x[i]
        u = (s - self.x[i]) / h
        y0, y1 = self.y[i], self.y[i + 1]
        m0, m1 = self.m[i] * h, self.m[i + 1] * h
        if nu == 0:
            u2 = u * u
            u3 = u2 * u
            return ((2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * m0
                    + (3 * u2 - 2 * u3) * y1 + (u3 - u2) * m1)  # fmt: skip
        if nu == 1:
            u2 = u * u
            return ((6 * u2 - 6 * u) * (y0 - y1) + (3 * u2 - 4 * u + 1) * m0
                    + (3 * u2 - 2 * u) * m1) / h  # fmt: skip
        return ((12 * u - 6) * (y0 - y1) + (6 * u - 4) * m0 + (6 * u - 2) * m1) / (h * h)


def _c2_slopes(x: np.ndarray, y: np.ndarray, periodic: bool) -> np.ndarray:
    """Slopes of the C2 cubic spline through (x, y): natural ends, or periodic (y[-1] = y[0] +
    a trend is fine: only the differences enter)."""
    h = np.diff(x)
    d = np.diff(y) / h
    n = len(x)
    if periodic:  # unknowns m_0 … m_{n−2}, m_{n−1} = m_0
        k = n - 1
        A = np.zeros((k, k))
        r = np.zeros(k)
        for i in range(k):
            hp, hn = h[i - 1], h[i]  # the interval before knot i (cyclic) and after it
            A[i, (i - 1) % k] += hn
            A[i, i] += 2 * (hp + hn)
            A[i, (i + 1) % k] += hp
            r[i] = 3 * (hn * d[i - 1] + hp * d[i])
        m = np.linalg.solve(A, r)
        return np.concatenate([m, m[:1]])
    sub, diag, sup, rhs = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 1))
    diag[0], sup[0], rhs[0, 0] = 2.0, 1.0, 3 * d[0]
    diag[-1], sub[-1], rhs[-1, 0] = 2.0, 1.0, 3 * d[-1]
    sub[1:-1], diag[1:-1], sup[1:-1] = h[1:], 2 * (h[:-1] + h[1:]), h[:-1]
    rhs[1:-1, 0] = 3 * (h[1:] * d[:-1] + h[:-1] * d[1:])
    return tridiagonal_solve(sub, diag, sup, rhs)[:, 0]


def _pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fritsch–Carlson slopes: monotone data give a monotone map (weighted harmonic means)."""
    h = np.diff(x)
    d = np.diff(y) / h
    m = np.empty(len(x))
    m[0], m[-1] = d[0], d[-1]
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        hm = (w1 + w2) / (w1 / d[:-1] + w2 / d[1:])
    m[1:-1] = np.where(d[:-1] * d[1:] > 0, hm, 0.0)
    return m


class Timing(StrEnum):
    SPOT = "spot"  # the spot at the process speed along P (default)
    PAPER = "paper"  # [P1] step 3: s ↔ S linear between knots, the planner bounds Ṡ


@dataclass(frozen=True)
class SpotPath:
    """The arm's path P_M(σ(s)) parameterised by contour arc length s (duck-types the planner's
    path: ``length`` and ``derivatives``)."""

    spline: Spline = field(compare=False)
    sigma: Hermite = field(compare=False)  # S = σ(s), C2 (or C1 when PCHIP had to be used)
    length: float = 0.0  # the contour's length: the domain of s
    kind: str = "cubic"  # cubic (C2) | monotone (C2, free knots inside) | pchip (C1)

    @property
    def breaks(self) -> np.ndarray:
        """The knots' s: where σ, and P_M(σ(s)) with it, changes piece."""
        return self.sigma.x

    @property
    def curvature_steps(self) -> bool:
        """Whether P_M(σ(s)) may step in curvature: at the knots of a C1 map (PCHIP's)."""
        return self.kind == "pchip" or self.spline.curvature_steps

    def S_of(self, s: np.ndarray) -> np.ndarray:
        return np.clip(self.sigma(np.clip(s, 0.0, self.length)), 0.0, self.spline.length)

    def dS(self, s: np.ndarray, order: int = 1) -> np.ndarray:
        return np.asarray(self.sigma(np.clip(s, 0.0, self.length), order))

    def S_slopes(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """S = σ(s), σ' and σ'' at once (s a 1-D array): one compiled pass, or the three
        numpy evaluations (``MMLIB_JIT=0``)."""
        s = np.asarray(s, dtype=float)
        if compiled() and s.ndim == 1:
            sg = self.sigma
            return hermite_eval(sg.x, sg.y, sg.m, s, 0.0, self.spline.length)
        return self.S_of(s), self.dS(s, 1), self.dS(s, 2)

    def derivatives(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """P_M(σ(s)) and its first two derivatives in s (the chain rule above)."""
        S, d1, d2 = self.S_slopes(s)
        P, Ps, Pss = self.spline.derivatives(S)
        return P, Ps * d1[..., None], Pss * (d1 * d1)[..., None] + Ps * d2[..., None]


_PARTS = 3  # pieces per knot interval of the monotone C2 map (two free knots in each)
_MONOTONE_SHARE = 0.5  # its slope stays over this share of each knot interval's mean slope
# (or MIN_SLOPE_SHARE of the whole map's, whichever is less)


def _monotone_c2(x: np.ndarray, y: np.ndarray, periodic: bool) -> Hermite | None:
    """A C2 cubic spline through (x, y), y increasing, with _PARTS − 1 free knots inside each
    interval, that is monotone: its slope's Bernstein coefficients on every piece (m_j,
    3Δ − m_j − m_j+1, m_j+1) over a floor, so the slope, their convex combination, is too.
    Among those, the one whose largest |σ''| is least (then the least ∫|σ''|): a linear
    program, HiGHS through scipy. None when it finds none.

    The C2 cubic through the knots alone runs backwards where an interval's mean slope is far
    below its neighbours' (the arm's spline passing under a narrow detour of the contour);
    PCHIP keeps it monotone but only C1, and P_M(σ(s)) then steps in curvature at those knots,
    which no speed but zero lets the arm follow within a jerk limit."""
    from scipy import sparse  # (only here: their import takes a while, for the rare case)
    from scipy.optimize import Bounds, LinearConstraint, milp

    xs = (x[:-1, None] + np.diff(x)[:, None] * (np.arange(_PARTS) / _PARTS)[None, :]).ravel()
    xs = np.concatenate([xs, x[-1:]])
    M = len(xs) - 1  # pieces
    h = np.diff(xs)
    mean = np.repeat(np.diff(y) / np.diff(x), _PARTS)
    floor = np.minimum(_MONOTONE_SHARE * mean, MIN_SLOPE_SHARE * (y[-1] - y[0]) / (x[-1] - x[0]))
    K = M + 1
    # the variables: y, m and c = σ'' at the knots, t ≥ every a_j, a_j ≥ |c_j|
    iy, im, ic, it, ia = 0, K, 2 * K, 3 * K, 3 * K + 1
    nv = 4 * K + 1
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    lo: list[np.ndarray] = []
    hi: list[np.ndarray] = []

    def block(entries: list[tuple[Any, Any]], low: Any, high: Any, count: int) -> None:
        first = sum(len(b) for b in lo)
        for c, v in entries:
            rows.append(first + np.arange(count))
            cols.append(np.broadcast_to(c, (count,)))
            vals.append(np.broadcast_to(np.asarray(v, dtype=float), (count,)))
        lo.append(np.broadcast_to(np.asarray(low, dtype=float), (count,)))
        hi.append(np.broadcast_to(np.asarray(high, dtype=float), (count,)))

    a, b = np.arange(M), np.arange(1, K)  # each piece's two knots
    # σ'' at both ends of each piece from its values and slopes (C2: one c per knot)
    block([(ic + a, h), (iy + b, -6 / h), (iy + a, 6 / h), (im + a, 4.0), (im + b, 2.0)],
          0.0, 0.0, M)  # fmt: skip
    block([(ic + b, h), (iy + b, 6 / h), (iy + a, -6 / h), (im + a, -2.0), (im + b, -4.0)],
          0.0, 0.0, M)  # fmt: skip
    # the slope's middle Bernstein coefficient (its ends are the m bounds)
    block([(iy + b, 3 / h), (iy + a, -3 / h), (im + a, -1.0), (im + b, -1.0)], floor, np.inf, M)
    j = np.arange(K)
    block([(ia + j, 1.0), (ic + j, -1.0)], 0.0, np.inf, K)
    block([(ia + j, 1.0), (ic + j, 1.0)], 0.0, np.inf, K)
    block([(it, 1.0), (ia + j, -1.0)], 0.0, np.inf, K)
    if periodic:  # σ' and σ'' the same at both ends
        block([(im, 1.0), (im + M, -1.0)], 0.0, 0.0, 1)
        block([(ic, 1.0), (ic + M, -1.0)], 0.0, 0.0, 1)
    cat = np.concatenate
    r = sum(len(b) for b in lo)
    A = sparse.csr_array((cat(vals), (cat(rows), cat(cols))), shape=(r, nv))
    lb = np.full(nv, -np.inf)
    ub = np.full(nv, np.inf)
    at = np.arange(0, K, _PARTS)  # the given knots' values are fixed
    lb[iy + at] = ub[iy + at] = y
    node_floor = np.minimum(np.concatenate([floor, floor[-1:]]), np.concatenate([floor[:1], floor]))
    lb[im : im + K] = node_floor
    lb[it:] = 0.0
    w = np.concatenate([h[:1], h[:-1] + h[1:], h[-1:]]) / (2.0 * (x[-1] - x[0]))
    cost = np.zeros(nv)
    cost[it] = 1.0
    cost[ia:] = 0.1 * w
    res = milp(cost, constraints=LinearConstraint(A, cat(lo), cat(hi)), bounds=Bounds(lb, ub))
    if res.status != 0 or res.x is None:
        return None
    z = res.x
    values = z[iy : iy + K].copy()
    values[at] = y  # exactly the knots' values
    return Hermite(xs, values, z[im : im + K].copy())


def spot_path(contour: Contour, spline: Spline) -> SpotPath:
    """σ through the knots (s_i, S_i): the C2 cubic spline (periodic for a closed contour,
    natural otherwise) when it is monotone with margin; else a monotone C2 cubic spline with
    free knots inside each interval (:func:`_monotone_c2`); else PCHIP (monotone, C1)."""
    ks = np.asarray(spline.knots_s, dtype=float)
    KS = np.asarray(spline.S, dtype=float)
    L = float(ks[-1])
    k = float(KS[-1]) / L
    periodic = spline.end is EndCondition.PERIODIC and 4 <= len(ks) <= MAX_PERIODIC_KNOTS
    sigma = Hermite(ks, KS, _c2_slopes(ks, KS, periodic))
    s = np.linspace(0.0, L, max(200, int(L / 2e-4)))
    if float(np.min(sigma(s, 1))) >= MIN_SLOPE_SHARE * k:
        return SpotPath(spline, sigma, L, "cubic")
    mono = _monotone_c2(ks, KS, periodic)
    if mono is not None and float(np.min(mono(s, 1))) > 0.0:
        return SpotPath(spline, mono, L, "monotone")
    return SpotPath(spline, Hermite(ks, KS, _pchip_slopes(ks, KS)), L, "pchip")


def spot_speed_paper(spline: Spline, S: np.ndarray, Sd: np.ndarray) -> np.ndarray:
    """The spot's speed ṡ = Ṡ·ds/dS under the paper's linear map."""
    return spline.ds_dS(S) * Sd


def power_rel(spot_speed: np.ndarray, v_const: float, laser_on: np.ndarray) -> np.ndarray:
    """Relative laser power: speed ÷ v_const clipped to [0, 1] while on (constant energy per
    length in the ramps and where the spot slows), 0 while off."""
    if v_const <= 0:
        return np.where(laser_on, 1.0, 0.0)
    return np.where(laser_on, np.clip(spot_speed / v_const, 0.0, 1.0), 0.0)


__all__ = ["Hermite", "SpotPath", "Timing", "power_rel", "spot_path", "spot_speed_paper"]
