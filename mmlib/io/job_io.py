"""Reading a job's contours: every path of an SVG or DXF in the drawing's order, or a CSV with a
``contour`` column (``x_mm,y_mm,contour`` or ``x_m,y_m,contour``: rows of one contour together,
a closed contour repeating its first row at its end; contours in the order they first appear)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from mmlib.design import DrawingOptions, Placement
from mmlib.io.contour_io import read_contours
from mmlib.io.text import decode_text
from mmlib.model.params import RobotParams
from mmlib.stages.contour import Contour, ContourError

UNITS = {"x_mm": 1e-3, "x_m": 1.0}
MAX_ROWS = 2_000_000


def _csv_job(text: str, name: str) -> list[Contour]:
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise ContourError(f"{name}: the CSV is empty")
    head = [h.strip().lower() for h in rows[0]]
    xs = [h for h in head if h in UNITS]
    if "contour" not in head or len(xs) != 1 or f"y_{xs[0][2:]}" not in head:
        raise ContourError(
            f"{name}: a job CSV needs the header x_mm,y_mm,contour or x_m,y_m,contour "
            f"(got {','.join(head)[:60]})"
        )
    ix, iy, ic = head.index(xs[0]), head.index(f"y_{xs[0][2:]}"), head.index("contour")
    unit = UNITS[xs[0]]
    groups: dict[str, list[tuple[float, float]]] = {}
    if len(rows) > MAX_ROWS:
        raise ContourError(f"{name}: more than {MAX_ROWS:,} rows")
    for line, r in enumerate(rows[1:], start=2):
        try:
            x, y = float(r[ix]), float(r[iy])
            cid = r[ic].strip()
        except (ValueError, IndexError):
            raise ContourError(f"{name}: line {line} is not x, y, contour numbers") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ContourError(f"{name}: line {line} has a coordinate that is not finite")
        groups.setdefault(cid, []).append((x * unit, y * unit))
    out = []
    for k, (cid, pts) in enumerate(groups.items()):
        p = np.asarray(pts)
        closed = len(p) >= 4 and bool(np.all(np.abs(p[-1] - p[0]) <= 1e-12))
        try:
            out.append(Contour(p, closed=closed, name=f"{name}#{cid}"))
        except ContourError as e:
            raise ContourError(f"{name}: contour {k} (id {cid!r}): {e}") from None
    return out


def is_job_csv(data: bytes) -> bool:
    """True when a CSV's header has a ``contour`` column (a job, not one contour)."""
    head = data.lstrip()[:4096].decode("utf-8", errors="replace").splitlines()[:1]
    return bool(head) and "contour" in [h.strip().lower() for h in head[0].split(",")]


def job_from_bytes(
    data: bytes,
    filename: str,
    *,
    placement: Placement | None = None,
    robot: RobotParams | None = None,
    drawing: DrawingOptions | None = None,
) -> tuple[list[Contour], Placement | None, tuple[str, ...]]:
    """The contours of a job held in ``data`` (the bytes of the file ``filename``) as
    :func:`read_job` reads a file, with the placement used (None for a CSV: the base frame)
    and the loader's notes."""
    name = Path(filename).name
    if Path(filename).suffix.lower() == ".csv":
        # the same words as one contour's CSV (UTF-16, binary, the first byte that is not UTF-8)
        text = decode_text(data, f"{name}: CSV file", ContourError, binary="not CSV text")
        if placement is not None:
            raise ContourError(
                f"{name}: a CSV job is in the arm's base frame: the placement flags apply to "
                "SVG and DXF drawings"
            )
        return _csv_job(text, name), None, ()
    ext = Path(filename).suffix.lower().lstrip(".")
    contours, report = read_contours(
        data, name=name, filetype=ext, placement=placement, robot=robot, drawing=drawing
    )
    return contours, report.placement, report.notes


def read_job_notes(
    path: str | Path,
    *,
    placement: Placement | None = None,
    robot: RobotParams | None = None,
    as_drawn: bool = False,
    drawing: DrawingOptions | None = None,
) -> tuple[list[Contour], tuple[str, ...]]:
    """The contours of a job in the drawing's order and the loader's notes (its size and unit,
    what it skipped; ContourError naming the problem)."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        try:
            data = p.read_bytes()
        except OSError as e:
            raise ContourError(f"{p.name}: cannot read it ({e.__class__.__name__})") from None
        got = job_from_bytes(data, p.name, placement=placement)
        return got[0], got[2]
    contours, report = read_contours(
        p, placement=placement, robot=robot, as_drawn=as_drawn, drawing=drawing
    )
    return contours, report.notes


def read_job(
    path: str | Path,
    *,
    placement: Placement | None = None,
    robot: RobotParams | None = None,
    as_drawn: bool = False,
    drawing: DrawingOptions | None = None,
) -> list[Contour]:
    """The contours of a job in the drawing's order (ContourError naming the problem)."""
    return read_job_notes(
        path, placement=placement, robot=robot, as_drawn=as_drawn, drawing=drawing
    )[0]


__all__ = ["is_job_csv", "job_from_bytes", "read_job", "read_job_notes"]
