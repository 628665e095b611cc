"""The order of a job: which contour is marked when, where each is entered and in which direction.

Order ``auto``: nearest neighbour from the first contour's start, then 2-opt on the travel between
contours (the exit of one to the entry of the next), every contour lying inside another marked
before it (a part cut out before its hole is lost: inner shapes first, as cut planners do).
Order ``drawn``: the drawing's own order. Either way each closed contour is entered at the point
nearest to where the spot comes from, in the direction that turns least there; an open contour
at its nearer end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from mmlib.stages.contour import Contour

TWO_OPT_ROUNDS = 3  # nearest entry points re-picked between rounds of 2-opt


class Order(StrEnum):
    AUTO = "auto"  # short travel, inner contours first
    DRAWN = "drawn"  # as in the drawing


@dataclass(frozen=True)
class JobSpec:
    """A job as a design holds it (the designer, the design file's ``job``): the drawing's
    contours, the order asked for, the contour whose knots are edited (the design's contour),
    and the knots set by hand (contour index → arc lengths along it; the others keep the job's
    automatic knots)."""

    contours: tuple[Contour, ...] = field(compare=False)
    order: str = Order.AUTO.value
    selected: int = 0
    knots: tuple[tuple[int, tuple[float, ...]], ...] = ()

    def __post_init__(self) -> None:
        n = len(self.contours)
        if self.order not in tuple(Order):
            raise ValueError(f"order must be one of {', '.join(Order)}, got {self.order!r}")
        if n and not 0 <= self.selected < n:
            raise ValueError(f"selected contour {self.selected} is not one of 0 … {n - 1}")
        bad = [i for i, _ in self.knots if not 0 <= i < n]
        if bad:
            raise ValueError(f"knots for contour {bad[0]}, which is not one of 0 … {n - 1}")

    def knots_by_contour(self) -> dict[int, tuple[float, ...]]:
        return dict(self.knots)

    def with_knots(self, i: int, ks: Any) -> JobSpec:
        """With contour i's hand-set knots (None: back to automatic)."""
        d = self.knots_by_contour()
        if ks is None:
            d.pop(i, None)
        else:
            d[i] = tuple(float(v) for v in ks)
        return JobSpec(self.contours, self.order, self.selected, tuple(sorted(d.items())))


@dataclass(frozen=True)
class Visit:
    """One contour of the job as it is marked."""

    index: int  # the contour's index in the drawing
    entry_s: float  # arc length of the entry point along the drawn contour (m)
    reverse: bool  # marked against the drawing's direction

    def path(self, contour: Contour) -> np.ndarray:
        """The marked polyline from entry to exit (a closed contour returns to its entry)."""
        return marked_points(contour, self.entry_s, self.reverse)


def marked_points(contour: Contour, entry_s: float, reverse: bool) -> np.ndarray:
    """Vertices of ``contour`` as marked from ``entry_s`` (a closed loop ends where it starts)."""
    pts = contour.path_points
    if not contour.closed:
        return pts[::-1].copy() if reverse else pts.copy()
    vs = contour.vertex_s
    k = int(np.clip(np.searchsorted(vs, entry_s, side="right"), 1, len(vs) - 1))
    e = contour.point_at(entry_s)
    ring = contour.points
    n = len(ring)
    after = [ring[(k + j) % n] for j in range(n)]  # the vertices from the entry's segment on
    loop = np.vstack([e, *after, e])
    loop = loop[np.concatenate([[True], np.any(np.abs(np.diff(loop, axis=0)) > 1e-12, axis=1)])]
    return loop[::-1].copy() if reverse else loop


def _inside(p: np.ndarray, poly: np.ndarray) -> bool:
    """Point p inside the closed polygon (even-odd rule)."""
    x, y = p
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(cross & (x < xs)) % 2)


def containers(contours: list[Contour]) -> list[set[int]]:
    """For each contour, the closed contours it lies inside (its first point and bounding box)."""
    lo = np.array([c.points.min(axis=0) for c in contours])
    hi = np.array([c.points.max(axis=0) for c in contours])
    out: list[set[int]] = [set() for _ in contours]
    for j, outer in enumerate(contours):
        if not outer.closed:
            continue
        boxed = np.flatnonzero(np.all(lo >= lo[j], axis=1) & np.all(hi <= hi[j], axis=1))
        for i in boxed:
            c = contours[i]
            if i != j and _inside(c.points[0], outer.points) and not _same(c, outer):
                out[i].add(j)
    return out


def _same(a: Contour, b: Contour) -> bool:
    return a.points.shape == b.points.shape and bool(np.allclose(a.points, b.points))


def _entry(contour: Contour, frm: np.ndarray, heading: np.ndarray | None) -> tuple[float, bool]:
    """Entry arc length and direction: the nearest point; closed contours turn least there."""
    if not contour.closed:
        a, b = contour.points[0], contour.points[-1]
        return (0.0, False) if np.linalg.norm(a - frm) <= np.linalg.norm(b - frm) else (
            contour.length, True)  # fmt: skip
    s0, _ = contour.project_point(frm)
    if heading is None:
        return s0, False
    t = contour.tangent(np.array([s0]))[0]
    return s0, bool(np.dot(t, heading) < 0)


def _ends(contour: Contour, entry_s: float, reverse: bool) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit points of a visit."""
    if contour.closed:
        p = contour.point_at(entry_s)
        return p, p
    a, b = contour.points[0], contour.points[-1]
    return (b, a) if reverse else (a, b)


TURN_COST_M = 0.02  # a full turn-back at an entry or exit costs as much as this much travel


def _closed_entry(
    c: Contour, here: np.ndarray, leaving: np.ndarray | None, nxt: np.ndarray | None
) -> tuple[float, bool]:
    """Entry (= exit) of a closed contour and its direction: short travel in and out, and as
    little turning as it can (the arm meets the loop along its tangent and leaves toward the
    next contour). Candidates: the nearest point and every edge's midpoint (never a corner:
    the laser switches on on a straight stretch)."""
    a, b = c.path_points[:-1], c.path_points[1:]
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    tan = seg / np.maximum(seg_len, 1e-15)[:, None]
    s_near = c.project_point(here)[0]
    k_near = int(np.clip(np.searchsorted(c.vertex_s, s_near, side="right") - 1, 0, len(a) - 1))
    cand_s = np.concatenate([[s_near], c.vertex_s[:-1] + 0.5 * seg_len])
    p = np.vstack([c.point_at(s_near), 0.5 * (a + b)])
    tan = np.vstack([tan[k_near : k_near + 1], tan])
    d_in = p - here
    n_in = np.linalg.norm(d_in, axis=1)
    u_in = d_in / np.maximum(n_in, 1e-12)[:, None]
    if leaving is not None:
        u_in = u_in + leaving
        u_in /= np.maximum(np.linalg.norm(u_in, axis=1), 1e-12)[:, None]
    cost = n_in.copy()
    out = np.zeros_like(u_in)
    if nxt is not None:
        d_out = nxt - p
        n_out = np.linalg.norm(d_out, axis=1)
        cost += n_out
        out = d_out / np.maximum(n_out, 1e-12)[:, None]
    best = (math.inf, 0.0, False)
    for sign, rev in ((1.0, False), (-1.0, True)):
        tt = sign * tan
        turn = (1 - np.einsum("ij,ij->i", tt, u_in)) + (1 - np.einsum("ij,ij->i", tt, out))
        total = cost + 0.5 * TURN_COST_M * turn
        k = int(np.argmin(total))
        if total[k] < best[0]:
            best = (float(total[k]), float(cand_s[k]), rev)
    return best[1], best[2]


def visits_for(
    contours: list[Contour], seq: list[int], start: np.ndarray | None = None, quick: bool = False
) -> list[Visit]:
    """Entry points and directions along the sequence ``seq`` (see :func:`_closed_entry`;
    ``quick``: the nearest point, in the drawn direction, as the 2-opt rounds use)."""
    out: list[Visit] = []
    here = contours[seq[0]].points[0] if start is None else np.asarray(start, dtype=float)
    leaving: np.ndarray | None = None  # the exit tangent of the contour before
    for n, i in enumerate(seq):
        c = contours[i]
        if start is None and not out and c.closed:
            s, rev = 0.0, False  # the job starts at the first contour's own start
        elif c.closed and not quick:
            nxt = None
            if n + 1 < len(seq):
                q = contours[seq[n + 1]].points
                nxt = q[int(np.argmin(np.einsum("ij,ij->i", q - here, q - here)))]
            s, rev = _closed_entry(c, here, leaving, nxt)
        else:
            s, rev = _entry(c, here, None)
        out.append(Visit(i, s, rev))
        if quick:  # only where the spot leaves matters for the next entry
            here = _ends(c, s, rev)[1]
            continue
        pts = marked_points(c, s, rev)
        here = pts[-1]
        d = pts[-1] - pts[-2]
        leaving = d / max(float(np.linalg.norm(d)), 1e-12)
    return out


def travel_length(contours: list[Contour], visits: list[Visit]) -> float:
    """Straight-line travel from each exit to the next entry (m)."""
    total, prev = 0.0, None
    for v in visits:
        a, b = _ends(contours[v.index], v.entry_s, v.reverse)
        if prev is not None:
            total += float(np.linalg.norm(a - prev))
        prev = b
    return total


def _nearest_neighbour(contours: list[Contour], inside: list[set[int]]) -> list[int]:
    """From the first contour's start, always the nearest contour (by its nearest vertex) among
    those whose inner contours are done."""
    n = len(contours)
    waiting = [0] * n  # how many inner contours each one still waits for
    for outs in inside:
        for o in outs:
            waiting[o] += 1
    pts = np.vstack([c.points for c in contours])
    owner = np.concatenate([np.full(len(c.points), i) for i, c in enumerate(contours)])
    blocked = np.array([w > 0 for w in waiting])
    done = np.zeros(n, dtype=bool)
    here = contours[0].points[0]
    seq: list[int] = []
    for _ in range(n):
        d = np.einsum("ij,ij->i", pts - here, pts - here)
        d[done[owner] | blocked[owner]] = np.inf
        i = int(owner[int(np.argmin(d))])
        s, rev = _entry(contours[i], here, None)
        here = _ends(contours[i], s, rev)[1]
        seq.append(i)
        done[i] = True
        for o in inside[i]:
            waiting[o] -= 1
            blocked[o] = waiting[o] > 0
    return seq


def _two_opt(contours: list[Contour], seq: list[int], inside: list[set[int]]) -> list[int]:
    """2-opt on the entry/exit points of the current visits (a reversed run of open contours
    swaps their ends); moves that would mark a container before its inner contour are refused.
    Entry points are re-picked between rounds."""
    n = len(seq)
    if n < 3:
        return seq
    for _ in range(TWO_OPT_ROUNDS):
        visits = visits_for(contours, seq, quick=True)
        ends = [_ends(contours[v.index], v.entry_s, v.reverse) for v in visits]
        A = np.array([a for a, _ in ends])  # entries
        B = np.array([b for _, b in ends])  # exits
        improved = False
        edge = _dist(A[1:], B[:-1])  # the travel k → k + 1
        for i in range(n - 2):
            # reverse seq[i+1 .. j]: the edges (i → i+1), (j → j+1) become (i → j), (i+1 → j+1)
            # (the last j has no edge after it)
            j = np.arange(i + 1, n)
            old = edge[i] + np.append(edge[i + 1 :], 0.0)
            new = _dist(B[j], B[i]) + np.append(_dist(A[j[:-1] + 1], A[i + 1]), 0.0)
            gain = old - new
            for k in np.argsort(-gain)[:4]:
                if gain[k] <= 1e-9:
                    break
                jj = int(j[k])
                cand = seq[: i + 1] + seq[i + 1 : jj + 1][::-1] + seq[jj + 1 :]
                if inside_ok(cand, inside):
                    seq = cand
                    r = slice(i + 1, jj + 1)
                    A[r], B[r] = B[r][::-1].copy(), A[r][::-1].copy()
                    edge = _dist(A[1:], B[:-1])
                    improved = True
                    break
        if not improved:
            break
    return seq


def _dist(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """|p − q| row by row (q may be one point), per column: ``norm(axis=1)`` of (n, 2) arrays
    costs several times the arithmetic in numpy."""
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


def inside_ok(seq: list[int], inside: list[set[int]]) -> bool:
    """Every contour marked before the contours it lies inside."""
    pos = {c: k for k, c in enumerate(seq)}
    return all(pos[o] > pos[i] for i, outs in enumerate(inside) for o in outs)


def order_job(contours: list[Contour], order: Order | str = Order.AUTO) -> list[Visit]:
    """The visits of a job: :class:`Order` ``auto`` or ``drawn``."""
    order = Order(order)
    if not contours:
        return []
    if order is Order.DRAWN:
        return visits_for(contours, list(range(len(contours))))
    inside = containers(contours)
    seq = _nearest_neighbour(contours, inside)
    seq = _two_opt(contours, seq, inside)
    return visits_for(contours, seq)


__all__ = [
    "JobSpec",
    "Order",
    "Visit",
    "containers",
    "inside_ok",
    "marked_points",
    "order_job",
    "travel_length",
]
