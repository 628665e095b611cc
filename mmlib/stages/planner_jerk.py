"""Third-order time parameterisation: the drives' jerk and torque-rate limits (docs/drives.md).

Along the path, with θ' = f_sp, θ'' = f_sh, θ''' = g = df_sh/dS and eq 14's a, b, c, per joint:

    dα/dt = f_sp S⃛ + 3 f_sh Ṡ S̈ + g Ṡ³
    dτ/dt = a S⃛ + (a' + 2 b) Ṡ S̈ + b' Ṡ³ + c' Ṡ

Both read Ṡ (P d + Q u + R x + Z) with u = S̈, x = Ṡ² and d = du/dS = S⃛ / Ṡ, so a limit
|·| ≤ L is linear in (x, u, d) once Ṡ is fixed: |P d + Q u + R x + Z| ≤ L / Ṡ.

Discretisation on the planning grid: node values x_k and u_k, S̈ linear in S between nodes, so
x_k+1 − x_k = (u_k + u_k+1) ΔS_k and d_k = (u_k+1 − u_k) / ΔS_k. A plan starts and ends with
S̈ = 0 (the torque cannot step); an interval that starts or ends at rest is a constant-jerk move,
x = 3/2 u ΔS and d = u / (3 ΔS) against the moving node's Ṡ. The torque rows of eq 14 hold at
the nodes, the limit rows at both ends of every interval.

Solution: a short sequence of linear programs (HiGHS's dual simplex, each program from the
previous one's basis, :class:`_Warm`; :func:`scipy.optimize.milp` without highspy). Each
replaces a row's L / Ṡ = L / √x by its tangent at the previous iterate x̄: L / √x is convex, so
the tangent lies under it for every x, every iterate meets the true (nonlinear) rows, and at
x = x̄ the rows are the true ones, so the plan the sequence settles on is a KKT point of the
nonlinear problem (a convex-concave procedure; freezing Ṡ at x̄ instead settles where the
frozen rows are optimal, about 3 % slower on the star). Each program minimises the duration
to first order about x̄ (:func:`_time_weights`). The first x̄ is the second-order plan; the sequence
stops when the duration settles, four to six programs on the benchmark's contours
(:data:`_PROGRAMS`). Sampled in time (:func:`sample_profile`), the plan is that profile itself,
S̈ continuous, so the exported trajectory's finite differences see the rows' rates, not steps.

A program gives HiGHS only the rows used to 80 % of their band at the last answer (at the
second-order plan, for the first); the rows the answer then passes join the same solver, which
keeps its basis, until it passes none, the last round every row left (:func:`_solve_lp`): the
same optimum from a program a third to half the size. A replan after a small change (a moved
knot, a changed limit) passes the last plan under the limits as ``prior``: one program, the
one that left the basis it kept (:class:`Basis`, with the x̄ of that program's tangents) with
the change in it, where the cold sequence takes four to six.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from scipy import sparse
from scipy.ndimage import maximum_filter1d
from scipy.optimize import Bounds, LinearConstraint, milp

from mmlib.model.params import MacroParams

# HiGHS itself, where installed: a basis carried from one program of a sequence to the next
# (_Warm); without it scipy's HiGHS solves each program cold
highspy: Any = importlib.import_module("highspy") if importlib.util.find_spec("highspy") else None

# the most programs of a sequence, each with its rows' tangents at the previous answer (they
# alone keep every answer under the true rows: no trust region); it stops when the duration
# settles (_STOP), after four to six programs on the benchmark's contours
_PROGRAMS = 8
_REPLAN = 4  # from a plan under the limits already (tightened by its share)
_WARM = 1  # from a plan under the limits of a nearby problem (a knot moved, a limit)
# a warm replan that came out this much slower or faster than the last plan followed no small
# change: the cold sequence plans it (on the benchmark's small changes the duration moved
# under 0.5 %; lifting the jerk limits or halving them moves it by a third)
_SMALL = 0.01
_STOP = 2e-4  # relative change of the duration under which the sequence stops
_X_TINY = 1e-18  # m²/s²: a node this slow (and not at rest) has no rate rows
# the tangent is taken at x̂ = x̄, at least this share of the top Ṡ² (x̂ above x̄ makes the row
# stricter there, and still a bound under the true one): its slope ∝ x̂^−3/2 beside the
# row's other coefficients would leave the program unscaled near a stop
_TANGENT_FLOOR = 1e-4
_WEIGHT_FLOOR = 1e-2  # share of the top Ṡ² under which a node's time weight stops growing
# share of each rate limit the rows use: the rows hold at the nodes, and the trajectory between
# them (the spot timing's path, its derivatives changing within a grid step) can pass the
# limit a little; rows at the full limit left that to the rounds on the sampled trajectory,
# which cost 1–5 % of a small drawing's time (trimesh's 125_cycloidal 0.311 → 0.327 s), where
# half a per cent of the limit costs about 0.2 % of the jerk-bound stretches' time (the
# reference contour's peaks stay within 1 % of the limits)
_MARGIN = 0.995
_IDLE = 0.6  # a rate row kind used under this share of its limit sits out the next program
# (and comes back, the program again, if the result passes it); the torques always stay
_STALL = 100.0  # an iterate this many times slower than the plan it started from has stalled
_UNSTALL = 3  # the most re-solves of a stalled program with floors under its stopped nodes
_STALLED = 1e-6  # a node this share of its x̄ has stopped
_FLOOR_SHARE = 0.1  # the floor under such a node, as a share of its x̄
_COLLAPSED = 0.01  # a node an answer slows below this share of its x̄ (:func:`_next_centre`)
_NEAR = 0.99  # a limit counts as binding where it is used to this share
_GL = np.polynomial.legendre.leggauss(4)  # Gauss–Legendre nodes and weights on [−1, 1]
_AT = 0.999  # a row used to this share of its band at the first program's guess starts nonbasic
# From a carried basis the dual simplex prices with Devex first (cheap per iteration; most warm
# programs take a few dozen iterations), but Devex can cycle on these degenerate programs (a
# million iterations where a cold start takes 900; 70 000 on a job's program where dual
# steepest edge takes 1 400), so it gets a short budget; past it the same basis is tried with
# steepest edge (fewer, dearer iterations), and past that the caller solves it cold. A cold
# start past its own budget is a failure. Budgets: (pricing, base, share per row and column).
_DEVEX, _STEEPEST = 1, 2  # HiGHS's simplex_dual_edge_weight_strategy
_WARM_TRIES = ((_DEVEX, 500, 0.1), (_STEEPEST, 100, 1.0))
# a cold start's budget per row and column: about ten times what a cold start of these
# programs takes (0.24–0.32 on the benchmark's contours) and what any of 300 programs on 22
# drawings nobody here made took from a basis (0.31 at most); one that stalls past it (a 4 mm
# path on a 4 µm grid: 180 000 iterations, 80 s, no optimum) fails in seconds, and the
# sequence keeps its best plan so far
_COLD_ITERATIONS = 3.0


@dataclass(frozen=True)
class DriveLimits:
    """Per-joint rate limits of the drives; None lifts one kind."""

    jerk_rad_s3: tuple[float, float] | None = None
    torque_rate_Nm_s: tuple[float, float] | None = None

    @property
    def active(self) -> bool:
        return self.jerk_rad_s3 is not None or self.torque_rate_Nm_s is not None

    @staticmethod
    def of(macro: MacroParams) -> DriveLimits:
        return DriveLimits(macro.jerk_limit_rad_s3, macro.torque_rate_limit_Nm_s)


@dataclass(frozen=True)
class DriveReport:
    """What the limits did to a plan: the binding limit and the time they cost."""

    binding: str  # jerk_M1 | jerk_M2 | torque_rate_M1 | torque_rate_M2 | torque | speed
    unlimited_duration_s: float  # the same planner without the rate limits
    duration_s: float
    peak_ratio: dict[str, float] = field(compare=False)  # largest |rate| / limit on the grid
    iterations: int = 0
    # what a replan needs: the limits, the bound on Ṡ² per node and each interval's share of
    # each rate limit (below 1 where the sampled trajectory showed more than the nodes)
    limits: DriveLimits = field(default_factory=DriveLimits, compare=False)
    x_hi: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False)
    x_free: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False)  # unlimited
    share: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), compare=False)
    basis: Basis | None = field(default=None, compare=False, repr=False)  # the last program's
    # the replans that held the sampled trajectory (hold_on_trajectory), and whether the next
    # one found no plan under its tightened limits
    hold_rounds: int = 0
    hold_failed: bool = False

    @property
    def cost_s(self) -> float:
        return self.duration_s - self.unlimited_duration_s


Rows = tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def rate_rows(pd, limits: DriveLimits) -> Rows:
    """Names and coefficients of the rate rows Ṡ (P d + Q u + R x + Z) and their limits (m,).

    P (N+1, m) at the nodes; Q, R, Z (N, 2, m) per interval and end (0: node k, 1: node k+1),
    the path's derivatives along S (g, a', b') just inside each end (``pd.ends``), else each
    interval's own slope; c' as the interval's slope (zero in the horizontal plane). Never a
    central difference: a cubic spline's third derivative jumps at its knots, and one there
    would hide the larger side from the interval that has it.
    """
    S = np.asarray(pd.S, dtype=float)
    h = np.diff(S)[:, None]

    def slope(m: np.ndarray) -> np.ndarray:  # (N, 2) per interval
        return np.diff(np.asarray(m, dtype=float), axis=0) / h

    def ends(m: np.ndarray) -> np.ndarray:  # (N, 2 ends, joints) of a node array
        return np.stack([m[:-1], m[1:]], axis=1)

    def both(m: np.ndarray) -> np.ndarray:  # an interval array at both ends
        return np.stack([m, m], axis=1)

    def inside(q: int, m: np.ndarray) -> np.ndarray:  # (N, 2 ends, joints): d/dS at each end
        return both(slope(m)) if pd.ends is None else np.asarray(pd.ends[:, :, q, :])

    names: list[str] = []
    cols: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    lims: list[float] = []
    if limits.jerk_rad_s3 is not None:
        g = inside(0, pd.f_sh)
        for i in range(2):
            names.append(f"jerk_M{i + 1}")
            cols.append((pd.f_sp[:, i], 3.0 * ends(pd.f_sh)[:, :, i], g[:, :, i],
                         np.zeros((len(h), 2))))  # fmt: skip
            lims.append(float(limits.jerk_rad_s3[i]))
    if limits.torque_rate_Nm_s is not None:
        da, db, dc = inside(1, pd.a), inside(2, pd.b), slope(pd.c)
        for i in range(2):
            names.append(f"torque_rate_M{i + 1}")
            q = da[:, :, i] + 2.0 * ends(pd.b)[:, :, i]
            cols.append((pd.a[:, i], q, db[:, :, i], both(dc)[:, :, i]))
            lims.append(float(limits.torque_rate_Nm_s[i]))
    P = np.stack([c[0] for c in cols], axis=-1)
    Q, R, Z = (np.stack([c[j] for c in cols], axis=-1) for j in (1, 2, 3))
    return names, P, Q, R, Z, np.asarray(lims)


class _Keys(NamedTuple):
    keys: np.ndarray  # each row's own
    family: np.ndarray  # shared by the rows of one limit at one interval (:class:`_Blocks`)


class _Blocks:
    """A program's rows, block by block, each block's rows with as many entries (their columns
    and values, one array per entry) and keys ``block·stride + index`` (a basis carries over to
    a later program by them), put together as CSR at once: no COO to sort and sum (a
    millisecond of a warm replan's ten). A row's family key ``family·stride + index`` is
    shared by the rows of one limit at one interval (its two ends and two sides): where the
    answer of a program passes one, it moved there, and the others pass next."""

    def __init__(self, stride: int) -> None:
        self.stride = stride
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.lo: list[np.ndarray] = []
        self.hi: list[np.ndarray] = []
        self.keys: list[np.ndarray] = []
        self.family: list[np.ndarray] = []

    def add(
        self, block: int, idx: np.ndarray, cols: tuple, vals: tuple, lo, hi,
        family: int | None = None,
    ) -> None:  # fmt: skip
        n = len(idx)
        c_out = np.empty((n, len(cols)), dtype=np.int32)
        v_out = np.empty((n, len(vals)))
        for i, (c, v) in enumerate(zip(cols, vals, strict=True)):
            c_out[:, i] = c
            v_out[:, i] = v
        self.cols.append(c_out)
        self.vals.append(v_out)
        lo_out, hi_out = np.empty(n), np.empty(n)
        lo_out[:] = lo
        hi_out[:] = hi
        self.lo.append(lo_out)
        self.hi.append(hi_out)
        self.keys.append(block * self.stride + idx)
        self.family.append((block if family is None else family) * self.stride + idx)

    def program(self, nv: int) -> tuple[sparse.csr_array, np.ndarray, np.ndarray, _Keys]:
        """The rows' matrix (columns ascending in each row), bounds and keys."""
        widths = np.concatenate([np.full(len(c), c.shape[1]) for c in self.cols])
        indptr = np.concatenate([[0], np.cumsum(widths)]).astype(np.int32)
        indices = np.concatenate([c.ravel() for c in self.cols])
        data = np.concatenate([v.ravel() for v in self.vals])
        A = sparse.csr_array((data, indices, indptr), shape=(len(widths), nv))
        cat = np.concatenate
        return A, cat(self.lo), cat(self.hi), _Keys(cat(self.keys), cat(self.family))


@dataclass(frozen=True)
class _Problem:
    """The discretised third-order problem on one grid (see the module's docstring)."""

    S: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    tau: np.ndarray
    names: list[str]
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    Z: np.ndarray
    L: np.ndarray
    x_hi: np.ndarray
    x0: float
    xn: float
    share: np.ndarray  # (N, m) each interval's share of each limit

    @property
    def n(self) -> int:
        return len(self.S) - 1

    def rest(self) -> np.ndarray:
        """Nodes where the plan is at rest (S̈ = 0 too): the ends at zero speed, and where the
        bound allows no speed (a cusp's stop)."""
        at = self.x_hi <= 1e-10  # m²/s²: a stop (and no float dust of one)
        at[0] |= self.x0 == 0.0
        at[-1] |= self.xn == 0.0
        return at

    def solve(
        self, x_bar: np.ndarray, kinds: np.ndarray | None = None,
        warm: _Warm | None = None, near: np.ndarray | None = None,
        x_lo: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray] | None:  # fmt: skip
        """One linear program, the rows' tangents at x̄, the rows of ``kinds`` (a mask over
        the rate rows' names and the two joints' torques; None: all); (x, u) or None when it
        fails. ``warm`` carries HiGHS's basis from the previous program of a sequence; ``near``
        (x, u of a plan close to the answer) lets HiGHS see only the rows that bind near it
        (:func:`_solve_lp`)."""
        n, N1 = self.n, self.n + 1
        h = np.diff(self.S)
        rest = self.rest()
        start, stop = interval_kinds(rest)
        f = np.where(start | stop, 3.0, 1.0)
        xi = lambda k: k  # noqa: E731 - the variables: x_0..x_N, then u_0..u_N
        ui = lambda k: N1 + k  # noqa: E731
        rows = _Blocks(N1 + 1)
        k = np.arange(n)
        # x_k+1 − x_k − ΔS_k (w_k u_k + w'_k u_k+1) = 0, the rest intervals' 3/2 on the moving node
        wl = np.where(start, 0.0, np.where(stop, 1.5, 1.0)) * h
        wr = np.where(stop, 0.0, np.where(start, 1.5, 1.0)) * h
        one = np.ones(n)
        rows.add(0, k, (xi(k), xi(k + 1), ui(k), ui(k + 1)), (-one, one, -wl, -wr), 0.0, 0.0)
        # the speed bound between the nodes: x(σ) peaks under x_k + ΔS u_k (and x_k+1 − ΔS u_k+1),
        top = np.fmin(self.x_hi[:-1], self.x_hi[1:])
        # and over zero: x(σ) stays above x_k + ΔS u_k (x_k+1 − ΔS u_k+1) where it dips
        rows.add(1, k, (xi(k), ui(k)), (one, h), 0.0, top)
        rows.add(2, k, (xi(k + 1), ui(k + 1)), (one, -h), 0.0, top)
        # torques at the nodes (eq 14): −τ − c ≤ a u + b x ≤ τ − c
        kk = np.arange(N1)
        m_rates = len(self.names)
        for i in range(2):
            if kinds is None or kinds[m_rates + i]:
                rows.add(3 + i, kk, (xi(kk), ui(kk)), (self.b[:, i], self.a[:, i]),
                         -self.tau[i] - self.c[:, i], self.tau[i] - self.c[:, i])  # fmt: skip
        # rate rows at both ends of every interval: |P d + Q u + R x + Z| ≤ L / √x of the node
        # whose Ṡ the row has, L / √x replaced by its tangent at x̂ = x̄ there (L / √x is convex,
        # so the tangent lies under it for every x: the rows hold the true limit, and at x = x̄
        # they are the true rows, so a fixed point of the sequence is a KKT point of the
        # nonlinear problem): ±(P d + Q u + R x + Z) + c x ≤ 3/2 L / √x̂, c = L / (2 x̂^3/2),
        # the upper and the lower side two rows of one band (the other side of each is implied)
        x_tan = np.maximum(x_bar, _TANGENT_FLOOR * max(float(np.max(x_bar)), 0.0))
        for end in (0, 1):
            m = k + end
            # a move from (into) rest: its S⃛ against the moving node's speed; Q, R, Z vanish
            # at the node at rest (so its x is the moving node's alone)
            mv = np.where(start, k + 1, np.where(stop, k, m))
            keep = x_tan[mv] > _X_TINY
            kq, mq, vq = k[keep], m[keep], mv[keep]
            xt = x_tan[vq]
            live = (~rest[mq]).astype(float)
            inv = 1.0 / (f[kq] * h[kq])
            for j in range(len(self.names)):
                if kinds is not None and not kinds[j]:
                    continue
                lim = self.L[j] * self.share[kq, j]
                slope_ = lim / (2.0 * xt * np.sqrt(xt))
                bound = 1.5 * lim / np.sqrt(xt)
                p = self.P[mq, j] * inv
                q, rr_, z = (c[kq, end, j] for c in (self.Q, self.R, self.Z))
                # d = (u_k+1 − u_k) / ΔS, and Q u of the row's own node
                u_k, u_k1 = (-p + q * live, p) if end == 0 else (-p, p + q * live)
                for side, sign in enumerate((1.0, -1.0)):
                    rows.add(5 + 2 * (end * len(self.names) + j) + side, kq,
                             (xi(vq), ui(kq), ui(kq + 1)),
                             (rr_ * live + sign * slope_, u_k, u_k1),
                             -bound - z * live, bound - z * live, _FAMILY + j)  # fmt: skip
        A, lo, hi, keys = rows.program(2 * N1)
        xb = np.maximum(self.x_hi, 0.0)
        if self.x0 > xb[0] + 1e-12 or self.xn > xb[n] + 1e-12:
            return None
        lb = np.concatenate([np.zeros(N1), np.full(N1, -np.inf)])
        ub = np.concatenate([xb, np.full(N1, np.inf)])
        if x_lo is not None:  # a floor under the nodes a stalled answer stopped at
            lb[:N1] = np.minimum(np.maximum(lb[:N1], x_lo), xb)
        lb[xi(0)] = ub[xi(0)] = self.x0
        lb[xi(n)] = ub[xi(n)] = self.xn
        fixed_u = rest.copy()
        fixed_u[[0, n]] = True  # a plan starts and ends with S̈ = 0
        lb[N1:][fixed_u] = 0.0
        ub[N1:][fixed_u] = 0.0
        lb[:N1][rest] = np.minimum(lb[:N1][rest], 0.0)
        ub[:N1][rest] = lb[:N1][rest]
        cost = np.concatenate([-_time_weights(self.S, x_bar), np.zeros(N1)])
        z = _solve_lp(cost, A, lo, hi, Bounds(lb, ub), keys.keys, warm, near, keys.family)
        if z is None:
            return None
        x = np.clip(z[:N1], 0.0, ub[:N1])
        u = z[N1:].copy()
        x[rest] = lb[:N1][rest]
        u[fixed_u] = 0.0
        return x, u

    def usage(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Each rate row kind's largest |rate| against its limit and share, then each joint's
        largest |τ| against τmax (m + 2,)."""
        vals = rate_values(self, x, u)
        rates = np.max(vals / (self.L[None, None, :] * self.share[:, None, :]), axis=(0, 1))
        tq = np.abs(self.a * u[:, None] + self.b * x[:, None] + self.c) / self.tau
        return np.concatenate([rates, np.max(tq, axis=0)])

    def ratios(self, x: np.ndarray, u: np.ndarray, vals: np.ndarray) -> dict[str, float]:
        """Largest |rate| / limit on the grid (``vals``: :func:`rate_values`) and |τ| / τmax,
        per row."""
        out = {name: float(np.max(vals[..., j])) / (self.L[j] / _MARGIN)
               for j, name in enumerate(self.names)}  # fmt: skip
        tq = np.abs(self.a * u[:, None] + self.b * x[:, None] + self.c) / self.tau
        for i in range(2):
            out[f"torque_M{i + 1}"] = float(np.max(tq[:, i]))
        return out


def _lp(cost: np.ndarray, A, lo: np.ndarray, hi: np.ndarray, bounds: Bounds) -> np.ndarray | None:
    res = milp(cost, constraints=LinearConstraint(A, lo, hi), bounds=bounds,
               options={"presolve": True})  # fmt: skip
    return res.x


class _Warm:
    """HiGHS's last basis in a sequence of programs and its rows' keys: the programs differ
    in their coefficients (the tangents) and bounds, hardly in the optimal basis, so the dual
    simplex started from it takes tens of iterations where a cold start takes thousands. The
    statuses are kept as codes (HighsBasisStatus's values): a list of the enum's objects costs
    milliseconds to make and to pass at every program."""

    def __init__(self, guess: np.ndarray | None = None) -> None:
        self.keys: np.ndarray | None = None
        self.rows: Any = np.zeros(0, dtype=np.int8)  # codes, or HighsBasisStatus objects
        self.cols: Any = np.zeros(0, dtype=np.int8)
        self.values = np.zeros(0)  # the rows' values at that basis's answer
        self.guess = guess  # (x, u) of the plan the first program starts from (_crash)
        self.x_ref: np.ndarray | None = None  # the x̄ of the program that left this basis

    def kept(self) -> Basis | None:
        """The basis to carry to a later plan (:class:`DriveReport`'s ``basis``)."""
        if self.keys is None:
            return None
        return Basis(self.keys, _codes(self.rows), _codes(self.cols), self.values, self.x_ref)

    @staticmethod
    def of(basis: Basis | None, guess: np.ndarray | None) -> _Warm:
        out = _Warm(guess)
        if basis is not None:
            out.keys, out.rows, out.cols = basis.keys, basis.rows, basis.cols
            out.values = basis.values
        return out


@dataclass(frozen=True, eq=False)
class Basis:
    """The last program's optimal basis of a plan under the limits, by row key: a later plan
    on the same grid (a moved knot, a changed limit) starts its program from it."""

    keys: np.ndarray
    rows: np.ndarray  # HighsBasisStatus codes
    cols: np.ndarray
    values: np.ndarray  # the rows' values at its answer
    x_ref: np.ndarray | None = None  # the x̄ its program's tangents were taken at


def _codes(statuses: Any) -> np.ndarray:
    if isinstance(statuses, np.ndarray):
        return statuses.astype(np.int8, copy=False)
    return np.fromiter((s.value for s in statuses), dtype=np.int8, count=len(statuses))


def _statuses_by_code() -> np.ndarray:
    """HighsBasisStatus's members indexed by their codes (an object array: a basis's
    thousands of statuses are then one fancy index, not a Python loop)."""
    table = list(highspy.HighsBasisStatus.__members__.values())
    out = np.empty(1 + max(int(t) for t in table), dtype=object)
    for t in table:
        out[int(t)] = t
    return out


def _basis(cols: np.ndarray, rows: np.ndarray):
    by_code = _statuses_by_code()
    out = highspy.HighsBasis()
    out.col_status = by_code[cols].tolist()
    out.row_status = by_code[rows].tolist()
    out.valid = True
    return out


_BASIC = 1  # HighsBasisStatus.kBasic's code
_LOWER, _UPPER, _ZERO = 0, 2, 3
# a program from a nearby plan (``near``) gives HiGHS the rows used to this share of their
# band there (and the carried basis's rows at a bound); rows it left out that the answer
# passes, or uses to _NEAR_AGAIN, join, and the program is solved again from its own basis
_NEAR_USE = 0.8
_NEAR_AGAIN = 0.95
_NEAR_ROUNDS = 8
_BESIDE = 2
_FAMILY = 5  # a rate row's family block is _FAMILY + its limit's index (the others': their own)


def _solve_lp(
    cost: np.ndarray, A, lo: np.ndarray, hi: np.ndarray, bounds: Bounds, keys: np.ndarray,
    warm: _Warm | None, near: np.ndarray | None = None, family: np.ndarray | None = None,
) -> np.ndarray | None:  # fmt: skip
    """The program's optimum, from ``warm``'s basis where highspy is installed, else by
    scipy's HiGHS; None when it fails. With ``near`` (a point close to the optimum) HiGHS
    sees the rows that bind near it, then, added to the same solver (which keeps its basis),
    the others that the answer passes and their families' (``family``, :class:`_Blocks`; by
    default each row its own) beside them, until it passes none: the same optimum from a
    program a third the size (most rows of the full one are rate rows far from their
    limits)."""
    if highspy is None or warm is None:
        return _lp(cost, A, lo, hi, bounds)
    A = sparse.csr_array(A)
    if near is None:
        return _solve_rows(cost, A, lo, hi, bounds, keys, warm)
    keep = (_use(A @ near, lo, hi) >= _NEAR_USE) | _held(warm, keys)
    sub = np.flatnonzero(keep)
    basis = _carried(warm, keys[sub], lo[sub], hi[sub], len(cost))
    if basis is None and warm.guess is not None:
        basis = _crash(A[sub] @ warm.guess, lo[sub], hi[sub], len(cost))
    warm.guess = None
    h = _model(cost, A[sub], lo[sub], hi[sub], bounds)
    tol = 1e-7 * (1.0 + np.fmin(np.abs(np.nan_to_num(lo)), np.abs(np.nan_to_num(hi))))
    for i in range(_NEAR_ROUNDS):
        # from the second round on, from the basis the solver kept (the new rows basic)
        z = _run(h, len(sub) + len(cost), basis, warm=i > 0 or basis is not None)
        basis = None
        if z is None:
            break
        r = A @ z
        out = ~keep & ((r < lo - tol) | (r > hi + tol))
        if not np.any(out):
            # the basis on every row of the program (those left out basic), for the next one
            cols, rows = _statuses(h, bounds, lo[sub], hi[sub], z, r[sub])
            warm.keys, warm.values, warm.cols = keys, r, cols
            warm.rows = _widen(rows, sub, len(keys))
            return z
        passed = np.flatnonzero(out | (~keep & (_use(r, lo, hi) >= _NEAR_AGAIN)))
        more = _beside(keys if family is None else family, passed, keep)
        if i == _NEAR_ROUNDS - 2:  # the last round: every row left, from the basis so far
            more = np.flatnonzero(~keep)
        keep[more] = True
        sub = np.concatenate([sub, more])
        Am = A[more]
        h.addRows(len(more), lo[more], hi[more], Am.nnz, Am.indptr[:-1].astype(np.int32),
                  Am.indices.astype(np.int32), Am.data.astype(float))  # fmt: skip
    return _solve_rows(cost, A, lo, hi, bounds, keys, warm)


def _beside(keys: np.ndarray, rows: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """``rows`` and, of the rows the program left out, those of the same kind (or family) at
    the _BESIDE nodes either side of each (consecutive keys): where the answer passed a row it
    moved, and the rows beside it pass next, each round of rows costing a solve (on the
    benchmark's replans, four rounds became two, and with the families one)."""
    if len(rows) == 0:
        return rows
    want = (keys[rows][:, None] + np.arange(-_BESIDE, _BESIDE + 1)[None, :]).ravel()
    hit = np.flatnonzero(np.isin(keys, want) & ~keep)
    return np.union1d(rows, hit)


def _statuses(
    h, bounds: Bounds, lo: np.ndarray, hi: np.ndarray, z: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The optimal basis ``h`` holds as status codes of its columns and rows, from its basic
    variables and the answer (columns ``z``, rows ``r``): a nonbasic one sits at its nearer
    bound (kZero where it has none). Reading ``getBasis()``'s statuses instead makes a Python
    object of each, about 0.4 ms a thousand: more than the warm solve itself."""
    basic = np.asarray(h.getBasicVariables()[1], dtype=np.int64)
    col_basic = np.zeros(len(z), dtype=bool)
    row_basic = np.zeros(len(r), dtype=bool)
    col_basic[basic[basic >= 0]] = True
    row_basic[-1 - basic[basic < 0]] = True

    def codes(v: np.ndarray, low: np.ndarray, up: np.ndarray, at: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            lower = np.abs(v - low) <= np.abs(up - v)
        none = ~np.isfinite(low) & ~np.isfinite(up)
        out = np.where(lower, _LOWER, _UPPER)
        out = np.where(none, _ZERO, out)
        return np.where(at, _BASIC, out).astype(np.int8)

    lb, ub = np.asarray(bounds.lb, dtype=float), np.asarray(bounds.ub, dtype=float)
    return codes(z, lb, ub, col_basic), codes(r, lo, hi, row_basic)


def _widen(rows: np.ndarray, sub: np.ndarray, m: int) -> np.ndarray:
    """A sub-program's row statuses on all ``m`` rows of the program (the others basic)."""
    out = np.full(m, _BASIC, dtype=np.int8)
    out[sub] = _codes(rows)
    return out


def _use(r: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """How far each row's value r is into its band, 1 at a bound (an equality: always 1;
    a one-sided row against its value's size)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        two = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(two, 0.5 * (lo + hi), 0.0)
        half = np.where(two, 0.5 * (hi - lo), np.inf)
        use = np.where(two, np.abs(r - mid) / half, 0.0)
        one = np.where(np.isfinite(lo), r - lo, np.where(np.isfinite(hi), hi - r, np.inf))
        use = np.where(two, use, 1.0 - one / (np.abs(r) + 1.0))
    return np.where(two & (half <= 0.0), 1.0, np.nan_to_num(use, nan=1.0))


def _held(warm: _Warm, keys: np.ndarray) -> np.ndarray:
    """Rows that ``warm``'s basis holds at a bound (a carried basis needs them)."""
    if warm.keys is None:
        return np.zeros(len(keys), dtype=bool)
    rows = _codes(warm.rows)
    at = warm.keys[rows != _BASIC]
    return np.isin(keys, at)


def _solve_rows(
    cost: np.ndarray, A: sparse.csr_array, lo: np.ndarray, hi: np.ndarray, bounds: Bounds,
    keys: np.ndarray, warm: _Warm,
) -> np.ndarray | None:  # fmt: skip
    basis = _carried(warm, keys, lo, hi, len(cost))
    if basis is None and warm.guess is not None:
        basis = _crash(A @ warm.guess, lo, hi, len(cost))
    warm.guess = None
    z = _highs(cost, A, lo, hi, bounds, basis, warm, keys)
    if z is None and basis is not None:  # a carried basis that misled: once more, cold
        z = _highs(cost, A, lo, hi, bounds, None, warm, keys)
    return z


def _highs(
    cost: np.ndarray, A: sparse.csr_array, lo: np.ndarray, hi: np.ndarray, bounds: Bounds,
    basis, warm: _Warm, keys: np.ndarray,
) -> np.ndarray | None:  # fmt: skip
    """HiGHS's dual simplex on the program, from ``basis`` (None: cold); ``warm`` keeps the
    optimal basis. None when it finds no optimum."""
    h = _model(cost, A, lo, hi, bounds)
    z = _run(h, len(lo) + len(cost), basis, warm=basis is not None)
    if z is None:
        warm.keys = None
        return None
    r = A @ z
    warm.cols, warm.rows = _statuses(h, bounds, lo, hi, z, r)
    warm.keys, warm.values = keys, r
    return z


def _model(cost: np.ndarray, A: sparse.csr_array, lo: np.ndarray, hi: np.ndarray, bounds: Bounds):
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    nv = len(cost)
    h.addVars(nv, np.asarray(bounds.lb, dtype=float), np.asarray(bounds.ub, dtype=float))
    h.changeColsCost(nv, np.arange(nv, dtype=np.int32), cost)
    h.addRows(len(lo), lo, hi, A.nnz, A.indptr[:-1].astype(np.int32),
              A.indices.astype(np.int32), A.data.astype(float))  # fmt: skip
    return h


def _run(h, size: int, basis, warm: bool) -> np.ndarray | None:
    """``h`` solved by the dual simplex from ``basis`` (None: from the one ``h`` holds, none
    before its first run): its columns' values, or None when it finds no optimum within its
    iterations (a warm start tries each of :data:`_WARM_TRIES`: it may cycle)."""
    if not warm:
        h.setOptionValue("simplex_iteration_limit", int(_COLD_ITERATIONS * size) + 100)
        if basis is not None:
            h.setBasis(basis)
        return _optimum(h)
    start = basis if basis is not None else h.getBasis()
    h.setOptionValue("presolve", "off")  # its set-up costs more than a solve from a close basis
    for k, (pricing, base, per_row) in enumerate(_WARM_TRIES):
        h.setOptionValue("simplex_dual_edge_weight_strategy", pricing)
        h.setOptionValue("simplex_iteration_limit", base + int(per_row * size))
        if k > 0:  # what the failed run left (its perturbed costs) would mislead the next
            h.clearSolver()
        if k > 0 or basis is not None:  # (else the basis and factors ``h`` holds)
            h.setBasis(start)
        z = _optimum(h)
        if z is not None:
            return z
    return None


def _optimum(h) -> np.ndarray | None:
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.asarray(h.getSolution().col_value)


def _crash(r: np.ndarray, lo: np.ndarray, hi: np.ndarray, nv: int):
    """A first basis from the rows' values ``r`` at a nearby plan: the rows it holds at a bound
    nonbasic there (the equalities too), the rest and the variables basic, as many basic ones
    as rows (the rows used least move first). It halves a cold start's iterations."""
    with np.errstate(invalid="ignore", divide="ignore"):
        half = 0.5 * (hi - lo)
        use = np.nan_to_num((r - 0.5 * (hi + lo)) / half, nan=0.0, posinf=1.0, neginf=-1.0)
    eq = half <= 0.0
    use[eq] = -1.0
    at = eq | (np.abs(use) >= _AT)
    extra = nv + int(np.sum(~at)) - len(lo)
    order = np.argsort(np.abs(use), kind="stable")
    if extra < 0:  # too few basic: the least used of the rows at a bound go basic
        at[order[at[order] & ~eq[order]][:-extra]] = False
    elif extra > 0:  # too many: the most used of the others go to their nearer bound
        at[order[~at[order]][::-1][:extra]] = True
    if nv + int(np.sum(~at)) != len(lo):
        return None
    rows = np.where(~at, _BASIC, np.where(use < 0.0, _LOWER, _UPPER)).astype(np.int8)
    # a one-sided row at a bound: its finite side
    side = np.where(rows == _LOWER, lo, hi)
    flip = at & ~np.isfinite(side)
    rows[flip] = np.where(rows[flip] == _LOWER, _UPPER, _LOWER)
    return _basis(np.full(nv, _BASIC, dtype=np.int8), rows)


def _carried(warm: _Warm, keys: np.ndarray, lo: np.ndarray, hi: np.ndarray, nv: int):
    """The previous basis on this program's rows (matched by key; a new row basic), with as
    many basic variables as rows (HiGHS's condition), or None. Rows at a bound that are gone
    (a kind left out) leave too many basic ones: the rows that were nearest a bound at the
    last answer go to it."""
    if warm.keys is None or len(warm.cols) != nv:
        return None
    old_rows, cols = _codes(warm.rows), _codes(warm.cols)
    order = np.argsort(warm.keys, kind="stable")
    sk = warm.keys[order]
    pos = np.clip(np.searchsorted(sk, keys), 0, len(sk) - 1)
    found = sk[pos] == keys
    src = order[pos]
    rows = np.where(found, old_rows[src], _BASIC).astype(np.int8)
    basic = rows == _BASIC
    extra = int(np.sum(cols == _BASIC) + basic.sum()) - len(keys)
    if extra < 0:  # not from rows gone or new (basic) rows: a basis that does not fit
        return None
    if extra > 0:
        values = warm.values[src] if len(warm.values) == len(warm.keys) else np.nan
        val = np.where(found, values, 0.5 * (np.nan_to_num(lo) + np.nan_to_num(hi)))
        width = np.where(np.isfinite(hi - lo), hi - lo, np.abs(val) + 1.0)  # one-sided: |r|
        with np.errstate(invalid="ignore", divide="ignore"):
            gap = np.fmin(val - lo, hi - val) / np.fmax(width, 1e-300)
        gap = np.where(basic & found, np.nan_to_num(gap, nan=np.inf), np.inf)
        spare = np.argsort(gap, kind="stable")[:extra]
        if not np.all(np.isfinite(gap[spare])):
            return None
        low = np.isfinite(lo[spare]) & (val[spare] - lo[spare] <= hi[spare] - val[spare])
        rows[spare] = np.where(low, _LOWER, _UPPER)
    return _basis(cols, rows)


def interval_kinds(rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intervals that start from rest and that end at rest (a constant-jerk move each)."""
    return rest[:-1] & ~rest[1:], rest[1:] & ~rest[:-1]


def _time_weights(S: np.ndarray, x_bar: np.ndarray) -> np.ndarray:
    """−∂T/∂x_k of the duration T = Σ 2 ΔS / (√x_k + √x_k+1) at x̄, scaled to 1 at most: the
    programs minimise the duration to first order (Σ x instead, on the plate, ends 2.6 %
    slower: the limits make the fast stretches and the slow ones trade). Under _WEIGHT_FLOOR
    of the top Ṡ² a node weighs as at it (the ends' nodes, where x̄ → 0)."""
    x = np.maximum(np.asarray(x_bar, dtype=float), _WEIGHT_FLOOR * max(float(np.max(x_bar)), 1e-12))
    s = np.sqrt(x)
    d = np.diff(S) / (s[:-1] + s[1:]) ** 2
    w = np.zeros_like(x)
    w[:-1] += d / s[:-1]
    w[1:] += d / s[1:]
    return w / np.max(w)


def at_rest(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Nodes of a planned profile at rest: no speed and no acceleration."""
    return (np.asarray(x) == 0.0) & (np.asarray(u) == 0.0)


def rate_values(prob: _Problem, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """|rate| of every row at both ends of every interval (N, 2, m), with the true Ṡ."""
    v = np.sqrt(np.maximum(x, 0.0))
    start, stop = interval_kinds(at_rest(x, u))
    n = prob.n
    k = np.arange(n)
    d = np.diff(u) / (np.where(start | stop, 3.0, 1.0) * np.diff(prob.S))
    out = np.zeros((n, 2, len(prob.names)))
    for end in (0, 1):
        m = k + end
        vm = np.where(start, v[k + 1], np.where(stop, v[k], v[m]))
        for j in range(len(prob.names)):
            inner = prob.Q[k, end, j] * u[m] + prob.R[k, end, j] * x[m] + prob.Z[k, end, j]
            out[:, end, j] = np.abs(vm * prob.P[m, j] * d + v[m] * inner)
    return out


def node_times(S: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Time at each node of x(S) quadratic between nodes (S̈ linear in S), a move from or into
    rest the constant-jerk one: Δt = √(6 ΔS / |u|) with u the moving node's S̈."""
    h = np.diff(S)
    d = np.diff(u) / h
    z, w = _GL
    sig = 0.5 * (z[None, :] + 1.0) * h[:, None]
    xs = x[:-1, None] + 2.0 * u[:-1, None] * sig + d[:, None] * sig**2
    start, stop = interval_kinds(at_rest(x, u))
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = 0.5 * h * np.sum(w[None, :] / np.sqrt(np.maximum(xs, 1e-300)), axis=1)
        moving = np.where(start, np.abs(u[1:]), np.abs(u[:-1]))
        dt = np.where(start | stop, np.sqrt(6.0 * h / np.maximum(moving, 1e-300)), dt)
    return np.concatenate([[0.0], np.cumsum(dt)])


def sample_profile(
    t_in: np.ndarray, t: np.ndarray, S: np.ndarray, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S, Ṡ, S̈ at times t_in of the profile the linear programs plan: on each interval
    x(σ) = x_k + 2 u_k σ + d_k σ² (S̈ linear in S), whose time σ ↦ ∫ dσ/√x is inverted by
    Newton's method; an interval from or into rest is the constant-jerk move. At rest on S_N
    after the end."""
    t_in = np.asarray(t_in, dtype=float)
    tc = np.clip(t_in, 0.0, t[-1])
    n = len(S) - 1
    k = np.clip(np.searchsorted(t, tc, side="right") - 1, 0, n - 1)
    tau = tc - t[k]
    h = np.diff(S)
    dk = np.diff(u) / h
    xk, uk, d, hk = x[k], u[k], dk[k], h[k]
    sig = np.clip(np.sqrt(xk) * tau + 0.5 * uk * tau**2, 0.0, hk)
    z, w = _GL
    for _ in range(6):
        xs = np.maximum(xk + 2 * uk * sig + d * sig**2, 1e-300)
        q = 0.5 * sig[:, None] * (z[None, :] + 1.0)
        T = (
            0.5
            * sig
            * np.sum(
                w
                / np.sqrt(
                    np.maximum(xk[:, None] + 2 * uk[:, None] * q + d[:, None] * q**2, 1e-300)
                ),
                axis=1,
            )
        )
        sig = np.clip(sig - (T - tau) * np.sqrt(xs), 0.0, hk)  # fmt: skip
    xs = np.maximum(xk + 2 * uk * sig + d * sig**2, 0.0)
    Sv, Sd, Sdd = S[k] + sig, np.sqrt(xs), uk + d * sig
    start, stop = interval_kinds(at_rest(x, u))
    m = (start | stop)[k]
    if np.any(m):  # constant jerk from (into) rest: S̈ linear in time over the interval
        km, tm = k[m], tau[m]
        jerk = (u[km + 1] - u[km]) / (t[km + 1] - t[km])
        v0 = np.sqrt(np.maximum(x[km], 0.0))
        Sv[m] = S[km] + v0 * tm + 0.5 * u[km] * tm**2 + jerk * tm**3 / 6.0
        Sd[m] = np.maximum(v0 + u[km] * tm + 0.5 * jerk * tm**2, 0.0)
        Sdd[m] = u[km] + jerk * tm
    after = t_in > t[-1]
    return (
        np.where(after, S[-1], np.minimum(Sv, S[-1])),
        np.where(after, 0.0, Sd),
        np.where(after, 0.0, Sdd),
    )


def _binding(ratios: dict[str, float], counts: dict[str, int]) -> str:
    """The limit used to its full value at the most nodes: a rate limit, else torque or speed."""
    used = _NEAR * _MARGIN  # the rows use _MARGIN of each rate limit
    rates = {k: counts[k] for k in counts if not k.startswith("torque_M") and ratios[k] >= used}
    if rates:
        return max(rates, key=lambda k: rates[k])
    if max(ratios.get("torque_M1", 0.0), ratios.get("torque_M2", 0.0)) >= _NEAR:
        return "torque"
    return "speed"


def third_order(
    pd, base, limits: DriveLimits, x_hi: np.ndarray, v0: float = 0.0, vn: float = 0.0,
    share: np.ndarray | None = None, unlimited_s: float | None = None,
    check: Callable[[], None] | None = None, prior=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, DriveReport] | str:  # fmt: skip
    """The third-order plan under ``limits`` beside eq 14's torques and the bound ``x_hi`` on Ṡ²
    per node (the level or the speed cap, a slow-down's dips), from the plan ``base`` (the
    second-order one, or a previous third-order one when the limits are tightened by
    ``share``): (x, u, t at the nodes, report), or a message when the programs fail.
    ``prior``, a plan under the limits of a nearby problem (the same path before a knot moved
    or a limit changed), makes it one program from that plan and its basis."""
    names, P, Q, R, Z, L = rate_rows(pd, limits)
    n = len(pd.S) - 1
    share = np.ones((n, len(names))) if share is None else np.asarray(share, dtype=float)
    x_free = base.drive.x_free if base.drive is not None else np.asarray(base.x, dtype=float)
    if pd.curvature_steps:  # (a C2 path's rows hold at some speed everywhere)
        share = np.maximum(share, _path_share(R, Z, L, x_free))
    prob = _Problem(
        np.asarray(pd.S, dtype=float), pd.a, pd.b, pd.c, np.asarray(pd.tau_max, dtype=float),
        names, P, Q, R, Z, L * _MARGIN, np.asarray(x_hi, dtype=float), v0**2, vn**2, share,
    )  # fmt: skip
    if prob.n < 3:
        return "the planning grid needs at least four points for the drive limits"
    best, it, basis, planned = _programs(prob, base, prior, names, check, lift=True)
    if best is None or not np.isfinite(best[2][-1]):
        # the tangents off the stopped nodes led nowhere (a stop they found can hold its
        # neighbours at rest): the sequence with x̄ the answers themselves
        best, more, basis, planned = _programs(prob, base, prior, names, check, lift=False)
        it += more
    prob = planned
    if best is None or not np.isfinite(best[2][-1]):
        return "no plan meets the drive limits here: raise the jerk or torque-rate limits"
    x, u, t = best
    vals = rate_values(prob, x, u)
    ratios = prob.ratios(x, u, vals)
    counts = _counts(prob, vals)
    free = base.duration if unlimited_s is None else unlimited_s
    report = DriveReport(_binding(ratios, counts), free, float(t[-1]), ratios, it, limits,
                         prob.x_hi, x_free, share, basis)  # fmt: skip
    return x, u, t, report


def _programs(
    prob: _Problem, base, prior, names: list[str], check: Callable[[], None] | None,
    lift: bool,
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray] | None, int, Basis | None, _Problem]:  # fmt: skip
    """The sequences of :func:`third_order` (``lift``: :func:`_next_centre` between the
    programs): the plan or None, the programs' count, the last basis and the problem with
    the stops it found."""
    warm_start = prior is not None and prior.drive is not None
    start = prior if warm_start else base
    best, it, basis = _sequence(
        prob, base, start, names, _WARM if warm_start else None, check, lift
    )
    if warm_start and not _small_change(best, prior):
        best, more, basis = _sequence(prob, base, base, names, None, check, lift)
        it += more
    for _ in range(_STOPS):
        if best is None:
            break
        stops = _new_stops(prob, best)
        if stops is None:
            break
        # the plan comes to rest at a node inside the path, which its program held a moving
        # one (an interval x(σ) ∝ (ΔS − σ)² into it: an endless approach): planned again with
        # a stop there, both intervals beside it constant-jerk moves as the trajectory has them
        prob = dataclasses.replace(prob, x_hi=np.where(stops, 0.0, prob.x_hi))
        # from that plan: tangents taken at the second-order plan's speeds would be far
        # tighter than the true rows near the new stop, where the arm moves slowly
        last = _Start(prob.S, best[0], best[1])
        best, more, basis = _sequence(prob, base, last, names, None, check, lift)
        it += more
    return best, it, basis, prob


_STOPS = 3  # the most replans with stops where the plan came to rest inside the path


class _Start(NamedTuple):
    """A plan's nodes to start a sequence from (as :func:`_on_grid` reads a plan)."""

    S: np.ndarray
    x: np.ndarray
    sdd_node: np.ndarray
    drive: None = None


def _new_stops(prob: _Problem, best) -> np.ndarray | None:
    """Nodes (a mask) where the plan ``best`` is at rest and its problem has no stop, or None."""
    x, u, _t = best
    stops = at_rest(x, u) & ~prob.rest()
    stops[[0, -1]] = False
    return stops if np.any(stops) else None


def _sequence(
    prob: _Problem, base, start, names: list[str], programs: int | None,
    check: Callable[[], None] | None, lift: bool = True,
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray] | None, int, Basis | None]:  # fmt: skip
    """Up to ``programs`` programs (None: the cold sequence, or :data:`_REPLAN` from a plan
    under the limits already) from the plan ``start``: the fastest (x, u, t) that meets the
    rows, or None; the number of programs; the last program's basis."""
    x_bar, u_bar = _on_grid(start, prob.S)
    x_bar = np.minimum(x_bar, prob.x_hi)
    best: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    it = 0
    kinds: np.ndarray | None = None  # all rows at first
    # every program sees the rows that bind near the plan it starts from; from a plan under
    # the limits, its basis where the grid is the same (rows matched by key: as many nodes and
    # the same rate rows), else a basis read off that plan
    near = np.concatenate([x_bar, u_bar])
    same = start.drive is not None and len(start.S) == len(prob.S)
    same = same and _row_names(start.drive.limits) == names
    warm = _Warm.of(start.drive.basis if same else None, near)
    if programs is None:
        programs = _PROGRAMS if start.drive is None else _REPLAN
        if start.drive is None:
            # the second-order plan can dip to zero at a node (its bound touches zero there),
            # and a tangent at x̄ → 0 holds that node at rest; any x̂ gives valid rows, and the
            # largest x̄ two nodes either side is one the third-order plan stays under
            x_bar = np.minimum(maximum_filter1d(x_bar, 2 * _BESIDE + 1), prob.x_hi)
    else:  # a warm replan: the prior's last program with the change in it
        x_bar = _warm_centre(start, prob)
    x_plain = None  # the last answer, where _next_centre moved x̄ off it
    for _ in range(programs):
        it += 1
        if check is not None:  # a caller's cancel (mmlib.control) between the programs
            check()
        sol = prob.solve(x_bar, kinds, warm, near)
        warm.x_ref = x_bar
        if sol is None and kinds is not None:  # a left-out kind held the program bounded
            kinds = None
            sol = prob.solve(x_bar, kinds, warm, near)
        if sol is None and x_plain is not None:  # the tangents of _next_centre hold no plan
            x_bar, x_plain = x_plain, None
            sol = prob.solve(x_bar, kinds, warm, near)
            warm.x_ref = x_bar
        if sol is None:
            break
        x, u = sol
        t = node_times(prob.S, x, u)
        floor = None
        for _ in range(_UNSTALL):
            if t[-1] < _STALL * base.duration:
                break
            # a stop over a whole interval: the program's first-order time took a node's
            # speed to nothing where its weight is small; the same program with a floor under
            # such nodes (a tenth of x̄) finds a way through where there is one
            low = (x < _STALLED * x_bar) & (x_bar > _X_TINY)
            floor = np.where(low, _FLOOR_SHARE * x_bar, 0.0 if floor is None else floor)
            again = prob.solve(x_bar, kinds, warm, near, floor)
            if again is None:
                break
            x, u = again
            t = node_times(prob.S, x, u)
        near = np.concatenate([x, u])  # the next program starts near this answer
        if not t[-1] < _STALL * base.duration:
            lifted = _next_centre(x, x_bar) if lift else x
            if lifted is x or programs == 1:
                break  # the programs found no way through there
            x_bar, x_plain = lifted, None  # the next program's tangents off its stopped nodes
            continue
        if programs == 1:  # one program: no next one to leave rows out of
            return (x, u, t), it, warm.kept()
        use = prob.usage(x, u)
        if kinds is not None and np.any(use[~kinds] > 1.0):  # a dropped kind came back
            kinds = None
            continue
        kinds = use >= _IDLE  # the next program leaves out the rate kinds far from their limits
        kinds[len(prob.names) :] = True  # the torques bound the program on every path
        last = best  # every answer meets the true rows (the tangents): keep the fastest
        if best is None or t[-1] < best[2][-1]:
            best = (x, u, t)
        x_bar = _next_centre(x, x_bar) if lift else x
        x_plain = None if x_bar is x else x
        if last is not None and abs(t[-1] - last[2][-1]) < _STOP * t[-1]:
            break
    return best, it, warm.kept()


def _next_centre(x: np.ndarray, x_bar: np.ndarray) -> np.ndarray:
    """The next program's x̄: the answer, except at a node whose Ṡ² the answer took below
    _COLLAPSED of x̄, where it is _FLOOR_SHARE of x̄. A tangent at x̂ → 0 has the slope
    c = L / (2 x̂^3/2) and holds that node near rest in every later program, so the sequence
    could not leave it (far below a drive's limits, 1–3 rad/s³ on one joint, the replans
    ended there with no plan and the trajectory over the limit). Any x̂ gives valid rows, and
    at a fixed point (x = x̄) this is the answer."""
    fell = x < _COLLAPSED * x_bar
    return np.where(fell, _FLOOR_SHARE * x_bar, x) if np.any(fell) else x


def _small_change(best, prior) -> bool:
    """Whether a warm replan's one program ``best`` followed a small change: a plan that came
    out much slower or faster than the last one (a tightened or a loosened limit) is still on
    its way, and the cold sequence plans it (so that a design's plan does not hang on the
    order of its large changes)."""
    if best is None:
        return False
    return bool(abs(best[2][-1] - prior.duration) <= _SMALL * prior.duration)


def _node_sdd(S: np.ndarray, x: np.ndarray) -> np.ndarray:
    """S̈ = ½ dṠ²/dS at the nodes of a second-order plan."""
    return 0.5 * np.gradient(x, S)


def _on_grid(plan, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A plan's Ṡ² and S̈ at the nodes S (by the share of the path's length where the grids
    differ: a moved knot changes the length a little); S̈ of a second-order plan from Ṡ²."""
    x = np.asarray(plan.x, dtype=float)
    u = _node_sdd(np.asarray(plan.S), x) if plan.sdd_node is None else np.asarray(plan.sdd_node)
    return _regrid(plan.S, x, S), _regrid(plan.S, u, S)


def _regrid(S0, values: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Node values on the grid S0 at the nodes S, by the share of the path's length (the
    values themselves where the grids agree)."""
    S0 = np.asarray(S0, dtype=float)
    if len(S0) == len(S) and np.allclose(S0, S, rtol=0.0, atol=1e-12):
        return np.asarray(values, dtype=float)
    return np.interp(S / S[-1] * S0[-1], S0, values)


def _warm_centre(prior, prob: _Problem) -> np.ndarray:
    """The x̄ of a warm replan's program: the one the prior's last program took its tangents
    at, where its basis has one on as many nodes (by the share of the path's length), else the
    prior's Ṡ². So the program is the one that left the basis, with the change in it: the basis
    stays nearly optimal, and an unchanged design replans to the same plan."""
    basis = prior.drive.basis
    if basis is not None and basis.x_ref is not None and len(basis.x_ref) == len(prob.S):
        x = _regrid(prior.S, basis.x_ref, prob.S)
    else:
        x = _on_grid(prior, prob.S)[0]
    return np.minimum(x, prob.x_hi)


def _path_share(R: np.ndarray, Z: np.ndarray, L: np.ndarray, x_free: np.ndarray) -> np.ndarray:
    """The least share of each limit per interval (N, m) that lets the arm through at _FLOOR
    of the unlimited plan's speed: where the path's own rate (g Ṡ³, b' Ṡ³) passes the limit
    even there and the interval carries a step in the path's curvature (:func:`_steps`),
    which no speed but zero would hold, the plan keeps that speed and the step shows in the
    trajectory (and the summary's peaks) instead of stopping the arm. Where the curvature
    only changes fast (a smooth path's large g over many intervals) the rows hold: the plan
    slows as far as they need, which the sampled trajectory then holds too."""
    x_top = np.maximum(x_free[:-1], x_free[1:])[:, None, None]
    xf = _FLOOR**2 * x_top
    own = np.max(np.abs(R) * xf**1.5 + np.abs(Z) * np.sqrt(xf), axis=1)
    # a row's tangent at x̂ allows L (3/2 − x / 2x̂) / √x̂ at x: over L / √x̂ from x̂ up to
    # twice the unlimited Ṡ² (the first program's x̄ is the largest two nodes either side)
    row = np.max((np.abs(R) * xf + np.abs(Z)) * np.sqrt(2.0 * x_top), axis=1)
    return np.where((own > _FLOOR * L) & _steps(own), 1.5 * row / L, 0.0)


_STEP = 4.0  # an interval's own rate this many times both neighbours' is a curvature step


def _steps(own: np.ndarray) -> np.ndarray:
    """Intervals (N, m) whose path rate (the path's derivatives' slope over the interval) is
    over _STEP times both neighbours': a jump in the path's curvature lies within one grid
    step whatever the grid, where a smooth path's slope (a cubic's third derivative, constant
    between its knots) is its neighbours' on at least one side once its spans are two grid
    steps long."""
    zero = np.zeros_like(own[:1])
    beside = np.maximum(np.concatenate([zero, own[:-1]]), np.concatenate([own[1:], zero]))
    return own > _STEP * beside


def _counts(prob: _Problem, values: np.ndarray) -> dict[str, int]:
    """Intervals at which each rate row is used to _NEAR of its limit (at either end), from
    the rows' values (:func:`rate_values`)."""
    vals = np.max(values, axis=1)
    return {name: int(np.sum(vals[:, j] >= _NEAR * prob.L[j] * prob.share[:, j]))
            for j, name in enumerate(prob.names)}  # fmt: skip


def with_limits(pd, base, limits: DriveLimits, x_hi: np.ndarray, v0: float = 0.0,
                vn: float = 0.0, share: np.ndarray | None = None,
                check: Callable[[], None] | None = None, prior=None):  # fmt: skip
    """``base`` (a PlanResult on ``pd``) replanned under the drive limits: its fields with the
    third-order x, node times and node S̈, and its :class:`DriveReport` (``drive``); an
    INFEASIBLE result naming the problem when no plan meets them. ``prior``: the last plan
    under the limits of a nearby problem (:func:`third_order`), for a warm replan."""
    if not base.ok or not limits.active:
        return base
    free = base.drive.unlimited_duration_s if base.drive is not None else None
    out = third_order(pd, base, limits, x_hi, v0, vn, share, free, check, prior)
    if isinstance(out, str):
        return dataclasses.replace(base, status=type(base.status)("infeasible"), message=out)
    x, u, t, report = out
    for arr in (x, u, t):
        arr.setflags(write=False)
    return dataclasses.replace(base, x=x, t=t, sdd_node=u, drive=report)


def rate_peaks(t: np.ndarray, alpha: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest |Δα/Δt| (rad/s³) and |Δτ/Δt| (N·m/s) per joint between a trajectory's rows: what
    a drive sees of the exported plan."""
    return _peak_rates(t, alpha), _peak_rates(t, tau)


def _peak_rates(t: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """Largest |Δ/Δt| of each column (N, k) between a trajectory's rows (zeros with one row)."""
    columns = np.asarray(columns, dtype=float)
    if len(t) < 2:
        return np.zeros(columns.shape[1])
    return np.max(np.abs(np.diff(columns, axis=0)) / np.diff(t)[:, None], axis=0)


def drive_summary(macro: MacroParams, plan, traj) -> dict[str, object]:
    """The summary's drive keys (docs/drives.md): the limits, the exported trajectory's peaks,
    the binding limit and what the limits cost against the same plan without them."""
    lim = DriveLimits.of(macro)
    out: dict[str, object] = {
        "jerk_limit_rad_s3": None if lim.jerk_rad_s3 is None else list(lim.jerk_rad_s3),
        "torque_rate_limit_Nm_s": None
        if lim.torque_rate_Nm_s is None
        else list(lim.torque_rate_Nm_s),
        "max_jerk_rad_s3": None,
        "max_elbow_jerk_rad_s3": None,
        "max_torque_rate_Nm_s": None,
        "binding_limit": None,
        "limits_cost_s": None,
        "unlimited_duration_s": None,
        "within_drive_limits": None,
        "drive_limits_over": None,
        "drive_hold_rounds": None,
        "drive_hold_failed": None,
    }
    if traj is not None:
        jerk, rate = rate_peaks(traj.t, traj.alpha, traj.tau)
        out["max_jerk_rad_s3"] = [round(float(v), 1) for v in jerk]
        # the drives move θM1 and θM2 (eq 14's torques are theirs); a controller's joint 2 is
        # the elbow angle θM2 − θM1 (the MCAP's), whose jerk is their difference's
        elbow = traj.alpha[:, 1:2] - traj.alpha[:, 0:1]
        out["max_elbow_jerk_rad_s3"] = round(float(_peak_rates(traj.t, elbow)[0]), 1)
        out["max_torque_rate_Nm_s"] = [round(float(v), 1) for v in rate]
        if lim.active:
            over = limits_over(lim, traj)
            out["within_drive_limits"] = not over
            out["drive_limits_over"] = over or None
    rep = getattr(plan, "drive", None) if plan is not None else None
    if rep is not None:
        out["binding_limit"] = rep.binding
        out["limits_cost_s"] = round(float(plan.duration - rep.unlimited_duration_s), 6)
        out["unlimited_duration_s"] = round(float(rep.unlimited_duration_s), 6)
        out["drive_hold_rounds"] = rep.hold_rounds
        out["drive_hold_failed"] = rep.hold_failed
    return out


_COLUMNS = {"jerk": "alpha", "torque_rate": "tau"}
# what the exported trajectory may show of a limit and still hold it: the rows are rounded
# for the CSV, and a drive's own monitoring has a margin of this order
_HOLD = 1.01
_UNITS = {"jerk": "rad/s³", "torque_rate": "N·m/s"}


def _rates(limits: DriveLimits, traj) -> Iterator[tuple[str, float, np.ndarray]]:
    """Each rate row's name, limit and |rate| between the trajectory's rows (what a drive
    sees of it: |Δα/Δt| for a jerk limit, |Δτ/Δt| for a torque-rate one)."""
    dt = np.diff(traj.t)
    for name, lim in zip(_row_names(limits), _row_limits(limits), strict=True):
        kind, joint = name.rsplit("_M", 1)
        col = np.asarray(getattr(traj, _COLUMNS[kind]))[:, int(joint) - 1]
        yield name, float(lim), np.abs(np.diff(col)) / dt


def limits_over(limits: DriveLimits, traj) -> list[dict[str, float | str]]:
    """The limits the trajectory's finite differences pass by more than _HOLD: for each, its
    name, limit, largest rate, their ratio, the time there and the share of the motion over it
    (empty when every limit holds). The planner holds the limits where the arm can move at all:
    where the arm path's own rate at the slowest speed the replans keep (_FLOOR of the
    unlimited plan's) passes a limit, the plan keeps that speed and this says so."""
    out: list[dict[str, float | str]] = []
    if len(traj.t) < 2:
        return out
    dt = np.diff(traj.t)
    for name, lim, rate in _rates(limits, traj):
        k = int(np.argmax(rate))
        if rate[k] <= _HOLD * lim:
            continue
        share = float(np.sum(dt[rate > _HOLD * lim]) / (traj.t[-1] - traj.t[0]))
        out.append({"limit": name, "limit_value": float(lim), "max": round(float(rate[k]), 1),
                    "ratio": round(float(rate[k] / lim), 3),
                    "t_s": round(float(traj.t[k]), 4), "share_of_time": round(share, 4)})  # fmt: skip
    return out


def limits_message(summary: dict) -> str | None:
    """One line on the limits the exported trajectory passes (the summary's
    ``drive_limits_over``), the worst first; None when it holds them."""
    over = summary.get("drive_limits_over") or []
    if not over:
        return None
    worst = max(over, key=lambda o: float(o["ratio"]))
    kind, joint = str(worst["limit"]).rsplit("_M", 1)
    unit = _UNITS[kind]
    others = "" if len(over) == 1 else f" (and {len(over) - 1} more limit(s))"
    return (
        f"the exported trajectory passes joint {joint}'s {kind.replace('_', '-')} limit "
        f"{worst['limit_value']:g} {unit}: {worst['max']:g} {unit} ({worst['ratio']:g}×) at "
        f"t = {worst['t_s']:.3f} s, over it {100 * float(worst['share_of_time']):.1f} % of the "
        f"time{others}, {_replans(summary)}: lower the speed, move knots away from the tight "
        "curves, or raise the limit"
    )


def _replans(summary: dict) -> str:
    """What the replans that hold the sampled trajectory did, for the message."""
    rounds = int(summary.get("drive_hold_rounds") or 0)
    done = f"after {rounds} replan{'s' if rounds != 1 else ''} that slow the arm there"
    if summary.get("drive_hold_failed"):
        if rounds == 0:
            return "and the replan that would slow the arm there found no plan"
        return f"{done}, the next finding no plan"
    return f"{done} (to {_FLOOR:.0%} of its speed without the limits at most)"


_ROUNDS = 6  # replans at most, where the sampled trajectory shows more than the nodes
_AIM = 0.98  # what a tightened interval aims at, as a share of the limit
_FLOOR = 0.3  # the least share of a limit, and of the unlimited plan's speed, a replan keeps


def overshoot(plan, traj) -> tuple[np.ndarray, np.ndarray] | None:
    """For a replan where the sampled trajectory's finite differences pass a rate limit: each
    interval's share of each limit (N, m) and the bound on Ṡ² per node (N+1,), both lowered
    there and on the neighbouring intervals; None when the limits hold everywhere. The rows
    hold at the nodes; a path whose derivatives change within a grid step (short knot spans
    of the spot timing's map) shows more between them, mostly its own jerk at speed (g Ṡ³),
    so the speed comes down by the cube root of the excess beside the share."""
    rep = plan.drive
    if rep is None or traj is None or len(traj.t) < 2:
        return None
    tm = 0.5 * (traj.t[1:] + traj.t[:-1])
    n = len(plan.S) - 1
    k = np.clip(np.searchsorted(plan.t, tm, side="right") - 1, 0, n - 1)
    share = rep.share.copy()
    speed = np.ones(n)
    for j, (_name, lim, rate) in enumerate(_rates(rep.limits, traj)):
        ratio = rate / lim
        bad = ratio > 1.0
        if not np.any(bad):
            continue
        f = np.ones(n)
        np.minimum.at(f, k[bad], _AIM / ratio[bad])
        f = np.minimum(f, np.minimum(np.append(f[1:], 1.0), np.insert(f[:-1], 0, 1.0)))
        share[:, j] = np.maximum(share[:, j] * f, _FLOOR)
        speed = np.minimum(speed, f)
    if np.all(speed == 1.0):
        return None
    x_hi = np.asarray(rep.x_hi, dtype=float).copy()
    x_now = np.asarray(plan.x, dtype=float)
    cut = np.minimum(np.append(speed, 1.0), np.insert(speed, 0, 1.0)) ** (2.0 / 3.0)
    # never below _FLOOR² of the unlimited plan's speed: a step the path itself makes (a
    # curvature jump) shows at any speed, and stopping for it would not remove it
    floor = _FLOOR**2 * np.asarray(rep.x_free, dtype=float)
    x_hi = np.where(cut < 1.0, np.fmin(x_hi, np.maximum(cut * x_now, floor)), x_hi)
    return share, x_hi


def _row_names(limits: DriveLimits) -> list[str]:
    out = []
    if limits.jerk_rad_s3 is not None:
        out += ["jerk_M1", "jerk_M2"]
    if limits.torque_rate_Nm_s is not None:
        out += ["torque_rate_M1", "torque_rate_M2"]
    return out


def _row_limits(limits: DriveLimits) -> np.ndarray:
    out: list[float] = []
    for lim in (limits.jerk_rad_s3, limits.torque_rate_Nm_s):
        if lim is not None:
            out += [float(lim[0]), float(lim[1])]
    return np.asarray(out)


def hold_on_trajectory(pd, plan, traj, traj_of, check: Callable[[], None] | None = None):
    """``plan`` and its trajectory ``traj`` (``traj_of(plan)``) replanned until the trajectory's
    own finite differences hold the drive limits (at most _ROUNDS times): (plan, traj)."""
    rounds, failed = 0, False
    for _ in range(_ROUNDS):
        fix = overshoot(plan, traj)
        if fix is None:
            break
        share, x_hi = fix
        again = with_limits(pd, plan, plan.drive.limits, x_hi, share=share, check=check)
        if not again.ok:
            failed = True
            break
        plan, traj = again, traj_of(again)
        rounds += 1
    if plan.drive is not None and (rounds or failed):
        drive = dataclasses.replace(plan.drive, hold_rounds=rounds, hold_failed=failed)
        plan = dataclasses.replace(plan, drive=drive)
    return plan, traj
