"""Cubic-spline split of the contour ([P1] §2, eqs 1–7).

P_M is the chord-length cubic spline through knots on P; P_m = P − P_M is left to the micro.
Between knots i−1 and i, contour arc length s maps linearly onto the spline parameter S ([P1] step 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from mmlib.errors import UserInputError
from mmlib.numerics.kernels import tridiagonal_solve
from mmlib.stages.contour import Contour


class EndCondition(StrEnum):
    NATURAL = "natural"  # eq 5b with X''0 = X''n = 0 (eq 7)
    CLAMPED = "clamped"  # eq 5a with the contour's end tangents (eq 6)
    PERIODIC = "periodic"  # closed contours


class SplitError(UserInputError):
    """Knots that cannot define a spline; the message names the problem."""


@dataclass(frozen=True)
class Spline:
    """Chord-length cubic spline P_M(S) with the s ↔ S correspondence of its knots."""

    knots_s: np.ndarray = field(compare=False)  # contour arc length at each knot (m)
    knots_xy: np.ndarray = field(compare=False)  # (n+1, 2) knot positions (m)
    S: np.ndarray = field(compare=False)  # cumulative chord length at each knot (m)
    M: np.ndarray = field(compare=False)  # (n+1, 2) second derivatives at the knots (1/m)
    end: EndCondition = EndCondition.NATURAL

    @property
    def length(self) -> float:
        """Total chord length S_n (m): the domain of the spline parameter."""
        return float(self.S[-1])

    @property
    def n_knots(self) -> int:
        return len(self.S)

    @property
    def breaks(self) -> np.ndarray:
        """The knots' S: where the third derivative jumps (the planning grid has a node on
        each)."""
        return self.S

    @property
    def curvature_steps(self) -> bool:
        """Whether the curvature may step: the unsplit polyline's (no moments) at its corners;
        a cubic spline through the knots is C2."""
        return bool(np.all(np.asarray(self.M) == 0.0))

    def _segment(self, S: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.S, S, side="right"), 1, len(self.S) - 1)

    def _locate(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment i (knots i−1, i), its chord h and the weight a of knot i−1 at each S."""
        S = np.clip(np.asarray(S, dtype=float), 0.0, self.length)
        i = self._segment(S)
        Si = np.take(self.S, i)
        h = Si - np.take(self.S, i - 1)
        return i, h, (Si - S) / h

    def _columns(self, i: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        """Per coordinate: y_i−1, y_i, M_i−1, M_i at segments i (np.take on 1-D columns: rows
        of an (n, 2) array picked by fancy indexing are an order of magnitude slower)."""
        out: list[tuple[np.ndarray, ...]] = []
        for c in (0, 1):
            y, M = self.knots_xy[:, c], self.M[:, c]
            out.append((np.take(y, i - 1), np.take(y, i), np.take(M, i - 1), np.take(M, i)))
        return out

    def evaluate(self, S: np.ndarray, order: int = 0) -> np.ndarray:
        """d^order P_M / dS^order at S (eq 3 and its derivatives), shape (..., 2)."""
        if order not in (0, 1, 2, 3):
            raise ValueError("order must be 0..3")
        i, h, a = self._locate(S)
        b = 1.0 - a
        a2, b2 = a * a, b * b  # (``**3`` calls pow, several times slower than products)
        out = np.empty((*np.shape(a), 2))
        for c, (y0, y1, M0, M1) in enumerate(self._columns(i)):
            if order == 0:  # eq 3
                v = a * y0 + b * y1 + h * h / 6.0 * ((a2 * a - a) * M0 + (b2 * b - b) * M1)
            elif order == 1:
                v = (y1 - y0) / h + h / 6.0 * ((1 - 3 * a2) * M0 + (3 * b2 - 1) * M1)
            elif order == 2:  # eq 2
                v = a * M0 + b * M1
            else:
                v = (M1 - M0) / h
            out[..., c] = v
        return out

    def derivatives(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """P_M, dP_M/dS and d²P_M/dS² at S with one segment search (the hot path of sampling)."""
        i, h, a = self._locate(S)
        b = 1.0 - a
        a2, b2 = a * a, b * b  # (``**3`` calls pow, several times slower than products)
        a3, b3 = a2 * a - a, b2 * b - b
        d0, d1 = 1 - 3 * a2, 3 * b2 - 1
        h26, h6 = h * h / 6.0, h / 6.0
        P, Ps, Pss = (np.empty((*np.shape(a), 2)) for _ in range(3))
        for c, (y0, y1, M0, M1) in enumerate(self._columns(i)):
            P[..., c] = a * y0 + b * y1 + h26 * (a3 * M0 + b3 * M1)
            Ps[..., c] = (y1 - y0) / h + h6 * (d0 * M0 + d1 * M1)
            Pss[..., c] = a * M0 + b * M1
        return P, Ps, Pss

    def s_to_S(self, s: np.ndarray) -> np.ndarray:
        """Spline parameter for contour arc length (piecewise linear, s_i ↔ S_i)."""
        return np.interp(s, self.knots_s, self.S)

    def S_to_s(self, S: np.ndarray) -> np.ndarray:
        return np.interp(S, self.S, self.knots_s)

    def ds_dS(self, S: np.ndarray) -> np.ndarray:
        """Ratio of contour arc to chord on the knot interval holding S (≥ 1)."""
        i = self._segment(np.asarray(S, dtype=float))
        return (self.knots_s[i] - self.knots_s[i - 1]) / (self.S[i] - self.S[i - 1])


def _rhs(y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """d_i of eq 4 for interior knots, shape (n−1, 2)."""
    slope = np.diff(y, axis=0) / h[:, None]
    return 6.0 * np.diff(slope, axis=0) / (h[:-1] + h[1:])[:, None]


def _solve_open(y: np.ndarray, h: np.ndarray, end: EndCondition, t0, t1) -> np.ndarray:
    """Tridiagonal system of eqs 4–5 solved in O(n) (the paper's 追赶法, a compiled kernel)."""
    n = len(h)  # intervals; n+1 unknowns M_0..M_n
    lam = np.zeros(n + 1)  # super-diagonal λ_i
    mu = np.zeros(n + 1)  # sub-diagonal μ_i
    d = np.zeros((n + 1, 2))
    if n >= 2:
        lam[1:n] = h[1:] / (h[:-1] + h[1:])
        mu[1:n] = h[:-1] / (h[:-1] + h[1:])
        d[1:n] = _rhs(y, h)
    if end is EndCondition.CLAMPED:  # eq 5a
        lam[0], mu[n] = 1.0, 1.0
        d[0] = 6.0 / h[0] * ((y[1] - y[0]) / h[0] - t0)
        d[n] = 6.0 / h[-1] * (t1 - (y[-1] - y[-2]) / h[-1])
    # natural (eq 5b, 7): λ0 = μn = 0, d0 = dn = 0 → M0 = Mn = 0
    return tridiagonal_solve(mu, np.full(n + 1, 2.0), lam, d)


def _solve_periodic(y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Cyclic tridiagonal system (M_n = M_0) by Sherman–Morrison on two tridiagonal solves: O(n)."""
    n = len(h)
    hp = np.roll(h, 1)  # h_i for equation i (interval before knot i), i = 0..n−1
    hn = h  # h_{i+1}
    lam = hn / (hp + hn)
    mu = hp / (hp + hn)
    yy = np.vstack([y[-2:-1], y])  # y_{-1} = y_{n-1}
    slope = np.diff(yy, axis=0) / np.concatenate([hp[:1], h])[:, None]
    d = 6.0 * (slope[1:] - slope[:-1]) / (hp + hn)[:, None]
    # A = T + u vᵀ with corners A[0, n−1] = μ0, A[n−1, 0] = λ_{n−1}
    gamma = -2.0
    diag = np.full(n, 2.0)
    diag[0] -= gamma
    diag[-1] -= lam[-1] * mu[0] / gamma
    u = np.zeros((n, 1))
    u[0], u[-1] = gamma, lam[-1]
    x = tridiagonal_solve(mu, diag, lam, d)
    z = tridiagonal_solve(mu, diag, lam, u)[:, 0]
    fact = (x[0] + mu[0] * x[-1] / gamma) / (1.0 + z[0] + mu[0] * z[-1] / gamma)
    Mk = x - fact[None, :] * z[:, None]
    return np.vstack([Mk, Mk[:1]])


def fit_spline(
    knots_xy: np.ndarray,
    knots_s: np.ndarray | None = None,
    end: EndCondition | str = EndCondition.NATURAL,
    end_tangents: tuple[np.ndarray, np.ndarray] | None = None,
) -> Spline:
    """Chord-length cubic spline through the knots (eqs 1–7).

    For ``periodic`` the first and last knot must coincide (a closed contour).
    ``end_tangents`` (dP/dS at both ends) is needed for ``clamped``.
    """
    end = EndCondition(end)
    y = np.array(knots_xy, dtype=float)  # a private copy: it is frozen below
    if y.ndim != 2 or y.shape[1] != 2 or len(y) < 2:
        raise SplitError("a split needs at least two knots")
    if not np.all(np.isfinite(y)):
        raise SplitError("a knot is not a finite number")
    if end is EndCondition.PERIODIC:
        if len(y) < 4:
            raise SplitError("a periodic split needs at least three distinct knots")
        if not np.allclose(y[0], y[-1], atol=1e-9):
            raise SplitError("a periodic split needs a closed knot loop (first knot = last)")
        y = y.copy()
        y[-1] = y[0]
    h = np.linalg.norm(np.diff(y, axis=0), axis=1)
    if np.any(h <= 1e-9):
        i = int(np.argmax(h <= 1e-9))
        raise SplitError(f"knots {i} and {i + 1} coincide (a zero chord): move or remove one")
    S = np.concatenate([[0.0], np.cumsum(h)])  # cumulative chord (eq after eq 1)
    if end is EndCondition.PERIODIC:
        M = _solve_periodic(y, h)
    else:
        if end is EndCondition.CLAMPED:
            if end_tangents is None:
                raise SplitError("clamped ends need end tangents")
            t0, t1 = (np.asarray(t, dtype=float) for t in end_tangents)
        else:
            t0 = t1 = np.zeros(2)
        M = _solve_open(y, h, end, t0, t1)
    ks = S.copy() if knots_s is None else np.array(knots_s, dtype=float)
    for a in (ks, y, S, M):
        a.setflags(write=False)
    return Spline(ks, y, S, M, end)


def split_contour(
    contour: Contour,
    knots_s: np.ndarray,
    end: EndCondition | str | None = None,
) -> Spline:
    """Spline through P(knots_s); the ends of P must be knots (s = 0 and s = L)."""
    ks = np.asarray(knots_s, dtype=float)
    L = contour.length
    if ks.ndim != 1 or len(ks) < 2:
        raise SplitError("a split needs at least two knots")
    if not np.all(np.isfinite(ks)):
        raise SplitError("a knot position is not a finite number")
    if np.any(np.diff(ks) <= 0):
        raise SplitError("knot arc lengths must increase strictly along the contour")
    if abs(ks[0]) > 1e-9 or abs(ks[-1] - L) > 1e-9:
        raise SplitError("the contour's ends must be knots (s = 0 and s = length)")
    ks = ks.copy()
    ks[0], ks[-1] = 0.0, L
    if end is None:
        end = EndCondition.PERIODIC if contour.closed else EndCondition.NATURAL
    end = EndCondition(end)
    if end is EndCondition.PERIODIC and not contour.closed:
        raise SplitError("periodic ends need a closed contour")
    xy = contour.at(ks)
    if contour.closed:
        xy[-1] = xy[0]
    tangents = None
    if end is EndCondition.CLAMPED:
        tangents = (contour.tangent(np.array(0.0)), contour.tangent(np.array(L * (1 - 1e-12))))
    return fit_spline(xy, ks, end, tangents)


def micro_residual(contour: Contour, spline: Spline, s: np.ndarray) -> np.ndarray:
    """P_m = P(s) − P_M(S(s)) in the base frame (what the micro must add)."""
    return contour.at(s) - spline.evaluate(spline.s_to_S(s))


def unsplit(contour: Contour) -> Spline:
    """The contour itself as a degenerate 'spline' (linear pieces, zero curvature): P_M = P.

    Every vertex is a knot and M = 0, so P_M is the polyline and S = s (the unsplit reference case).
    """
    xy = contour.path_points.copy()
    s = contour.vertex_s.copy()
    M = np.zeros_like(xy)
    for a in (xy, s, M):
        a.setflags(write=False)
    return Spline(s, xy, s.copy(), M, EndCondition.NATURAL)
