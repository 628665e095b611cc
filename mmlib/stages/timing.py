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
    kind: str = "cubic"  # cubic (C2) | pchip (C1, monotone by construction)

    @property
    def breaks(self) -> np.ndarray:
        """The knots' s: where σ, and P_M(σ(s)) with it, changes piece."""
        return self.sigma.x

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


def spot_path(contour: Contour, spline: Spline) -> SpotPath:
    """σ through the knots (s_i, S_i): the C2 cubic spline (periodic for a closed contour,
    natural otherwise) when it is monotone with margin, else PCHIP (monotone, C1)."""
    ks = np.asarray(spline.knots_s, dtype=float)
    KS = np.asarray(spline.S, dtype=float)
    L = float(ks[-1])
    k = float(KS[-1]) / L
    periodic = spline.end is EndCondition.PERIODIC and 4 <= len(ks) <= MAX_PERIODIC_KNOTS
    sigma = Hermite(ks, KS, _c2_slopes(ks, KS, periodic))
    s = np.linspace(0.0, L, max(200, int(L / 2e-4)))
    if float(np.min(sigma(s, 1))) >= MIN_SLOPE_SHARE * k:
        return SpotPath(spline, sigma, L, "cubic")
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
