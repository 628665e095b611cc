"""Every kind of bad input to the ``mmlib`` command: exit status 2, one line on stderr that names
the problem (docs/interfaces.md), no traceback; and no file written outside the paths the user gave.

The cases are a table: an id, a builder that writes the inputs into ``tmp_path`` and returns the
arguments, and the words the error line must contain (case-insensitive).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest

from mmlib.cli.main import main
from mmlib.resources import DEFAULT_ROBOT_FILE

GOOD = "x_mm,y_mm\n750,-200\n1000,-200\n1000,50\n780,-20\n"  # the reference contour
SVG_NS = "xmlns='http://www.w3.org/2000/svg'"
DXF_HEAD = "0\nSECTION\n2\nENTITIES\n"
ASSETS = DEFAULT_ROBOT_FILE.parent.parent / "contours"
BAD_SVG = f"<svg {SVG_NS}>\n<path d='M 0 0 L nan 0'/>\n</svg>\n"


def _w(d: Path, name: str, data: str | bytes) -> str:
    p = d / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return str(p)


def _big(d: Path) -> str:
    p = d / "big.csv"
    with open(p, "wb") as f:  # sparse: the size check comes before reading
        f.write(b"x_mm,y_mm\n")
        f.truncate(20_000_001)
    return str(p)


def _many_points(d: Path) -> str:
    rows = "".join(f"{800 + i * 1e-3:.3f},{(i % 2) * 1e-3}\n" for i in range(200_001))
    return _w(d, "many.csv", "x_mm,y_mm\n" + rows)


def _spiral(d: Path) -> str:
    """A spiral of 150 turns inside the reach that never crosses itself: ~750 m long."""
    n = 150 * 360
    rows = []
    for i in range(n):
        a = math.radians(i)
        r = 0.3 + 1.0 * i / n
        rows.append(f"{r * math.cos(a):.7f},{r * math.sin(a):.7f}\n")
    return _w(d, "spiral.csv", "x_m,y_m\n" + "".join(rows))


def _robot(d: Path, old: str, new: str) -> str:
    text = DEFAULT_ROBOT_FILE.read_text(encoding="utf-8")
    assert old in text
    return _w(d, "robot.toml", text.replace(old, new))


def _run(d: Path, name: str, data: str | bytes, *extra: str) -> list[str]:
    return ["run", _w(d, name, data), *extra]


def _half(name: str) -> bytes:
    """The first half of an example drawing: a file cut short in transfer (a DXF halfway
    through its entities)."""
    data = (ASSETS / name).read_bytes()
    if name.endswith(".dxf"):  # (cut between two tags: code and value lines come in pairs)
        lines = data.splitlines(keepends=True)
        start = next(i for i, v in enumerate(lines) if v.strip() == b"ENTITIES")
        end = next(i for i in range(start, len(lines)) if lines[i].strip() == b"ENDSEC")
        return b"".join(lines[: start + 1 + 2 * ((end - start) // 4)])
    return data[: len(data) // 2]


def _dxf(body: str) -> str:
    return DXF_HEAD + body + "0\nENDSEC\n0\nEOF\n"


def _svg(body: str) -> str:
    return f"<svg {SVG_NS}>\n{body}\n</svg>\n"


def _knots(d: Path, data: str | bytes) -> list[str]:
    return _run(d, "kc.csv", GOOD, "--knots", _w(d, "kk.csv", data))


def _robot_file(d: Path, data: str | bytes) -> list[str]:
    return _run(d, "rc.csv", GOOD, "--robot", _w(d, "rr.toml", data))


def _sweep(d: Path, data: str | bytes) -> list[str]:
    return ["sweep", _w(d, "st.toml", data), "--out", str(d / "o")]


def _grid_rows(n: int = 5, edit=None) -> list[list[float]]:
    """Measured points of an n × n pattern on a head 2 % larger than the model (mm)."""
    g = [-12.0 + 24.0 * i / (n - 1) for i in range(n)]
    rows = [[x, y, 1.02 * x, 1.02 * y + 0.01] for x in g for y in g]
    return edit(rows) if edit else rows


def _measured(
    d: Path, rows=None, header: str = "x_cmd_mm,y_cmd_mm,x_meas_mm,y_meas_mm"
) -> list[str]:
    body = "".join(
        ",".join(f"{v:g}" for v in r) + "\n" for r in (rows if rows is not None else _grid_rows())
    )
    return ["calibrate", _w(d, "meas.csv", header + "\n" + body), "--out", str(d / "corr.csv")]


def _corrupt_correction(d: Path, edit) -> list[str]:
    """A good correction file with ``edit`` applied to its first data row's cells."""
    assert main(_measured(d)) == 0
    lines = (d / "corr.csv").read_text().splitlines()
    (d / "corr.csv").unlink()
    k = next(i for i, t in enumerate(lines) if t[:1] not in ("#", "x"))
    lines[k] = edit(lines[k].split(","))
    bad = _w(d, "bad_corr.csv", "\n".join(lines) + "\n")
    return _run(d, "cc.csv", GOOD, "--correction", bad)


def _small_correction(d: Path) -> list[str]:
    """A correction measured over ±4 mm only: the reference contour's micro leaves it."""
    rows = [[x * 4 / 12, y * 4 / 12, c * 4 / 12, e * 4 / 12] for x, y, c, e in _grid_rows()]
    assert main(_measured(d, rows)) == 0
    return _run(d, "sc.csv", GOOD, "--correction", str(d / "corr.csv"))


Builder = Callable[[Path], list[str]]
# (id, builder, words the stderr line must contain)
CASES: list[tuple[str, Builder, tuple[str, ...]]] = [
    # --- the contour file itself ---------------------------------------------------------------
    ("empty file", lambda d: _run(d, "e.csv", b""), ("empty",)),
    ("blank lines only", lambda d: _run(d, "b.csv", "\n \n\t\n"), ("empty",)),
    ("comments only", lambda d: _run(d, "c.csv", "# nothing\n"), ("header",)),
    ("binary data", lambda d: _run(d, "bin.csv", bytes(range(256))), ("binary",)),
    (
        "not UTF-8",
        lambda d: _run(d, "l.csv", "x_mm,y_mm\n800,0\n9\xe9,0\n".encode("latin-1")),
        ("utf-8",),
    ),
    ("wrong header", lambda d: _run(d, "h.csv", "x,y\n800,0\n900,0\n"), ("header", "x_mm,y_mm")),
    ("no header", lambda d: _run(d, "n.csv", "800,0\n900,0\n"), ("header must come first",)),
    ("header only", lambda d: _run(d, "ho.csv", "x_mm,y_mm\n"), ("no points",)),
    ("three columns", lambda d: _run(d, "3.csv", "x_mm,y_mm\n800,0,1\n"), ("expected 2 values",)),
    ("not a number", lambda d: _run(d, "t.csv", "x_mm,y_mm\n800,abc\n"), ("not a number",)),
    (
        "NaN",
        lambda d: _run(d, "nan.csv", "x_mm,y_mm\n800,0\nnan,10\n900,0\n"),
        ("line 3", "nan", "finite"),
    ),
    ("inf", lambda d: _run(d, "inf.csv", "x_mm,y_mm\n800,0\n900,-inf\n"), ("line 3", "finite")),
    (
        "huge coordinate",
        lambda d: _run(d, "u.csv", "x_mm,y_mm\n1e9,0\n800,0\n"),
        ("from the base", "units"),
    ),
    ("one point", lambda d: _run(d, "1.csv", "x_mm,y_mm\n800,0\n"), ("fewer than 2 distinct",)),
    (
        "one point repeated",
        lambda d: _run(d, "r.csv", "x_mm,y_mm\n800,0\n800,0\n800,0\n"),
        ("fewer than 2 distinct",),
    ),
    (
        "closed with two points",
        lambda d: _run(d, "c2.csv", "x_mm,y_mm\n800,0\n900,0\n800,0\n800,0\n"),
        ("fewer than 3 distinct",),
    ),
    (
        "repeated point retraces",
        lambda d: _run(d, "bt.csv", "x_mm,y_mm\n800,0\n900,0\n800,0\n"),
        ("crosses itself",),
    ),
    (
        "self-intersection",
        lambda d: _run(d, "x.csv", "x_mm,y_mm\n800,0\n1000,200\n1000,0\n800,200\n"),
        ("crosses itself", "900.0, 100.0"),
    ),
    (
        "outside the reach",
        lambda d: _run(d, "far.csv", "x_mm,y_mm\n1500,0\n1600,0\n"),
        ("outside the arm's reach", "1390.6"),
    ),
    (
        "dead zone",
        lambda d: _run(d, "dz.csv", "x_mm,y_mm\n-200,10\n200,10\n"),
        ("dead zone", "base"),
    ),
    (
        "singular pose",
        lambda d: _run(d, "sg.csv", "x_mm,y_mm\n1000,0\n1390.5999,0\n"),
        ("singular", "reach"),
    ),
    (
        "micro field exceeded",
        lambda d: _run(d, "f.csv", GOOD, "--knots", _w(d, "k.csv", "s_m\n0\n")),
        ("field", "add knots"),
    ),
    (
        "torque-infeasible (alpha)",
        lambda d: _run(d, "ti.csv", GOOD, "--alpha", "1e-14"),
        ("infeasible", "torque"),
    ),
    (
        "torque-infeasible (robot)",
        lambda d: _run(d, "tr.csv", GOOD, "--robot", _robot(d, "[200.0, 60.0]", "[1e-12, 1e-12]")),
        ("infeasible", "torque"),
    ),
    (
        "plan far too slow",
        lambda d: _run(d, "sl.csv", GOOD, "--alpha", "1e-6"),
        ("infeasible", "over the limit of 120 s"),
    ),
    (
        "plan far too slow (optimal)",
        lambda d: _run(d, "so.csv", GOOD, "--alpha", "1e-14", "--planner", "optimal"),
        ("infeasible",),
    ),
    ("contour too long", lambda d: ["run", _spiral(d)], ("over the limit of 50 m",)),
    ("oversized file", lambda d: ["run", _big(d)], ("over the limit of 20,000,000 bytes",)),
    ("too many points", lambda d: ["run", _many_points(d)], ("more than 200,000 points",)),
    ("missing file", lambda d: ["run", str(d / "missing.csv")], ("not found",)),
    ("a folder", lambda d: ["run", str(d)], ("is a folder", "not a contour file")),
    ("unknown file type", lambda d: _run(d, "c.txt", GOOD), ("unknown contour file type", ".csv")),
    # --- drawings ------------------------------------------------------------------------------
    (
        "SVG not XML",
        lambda d: _run(d, "a.svg", f"<svg {SVG_NS}><path d='M 0 0 L"),
        ("malformed svg",),
    ),
    (
        "SVG bad path data",
        lambda d: _run(d, "b.svg", f"<svg {SVG_NS}><path d='M 0 0 Q Z 5'/></svg>"),
        ("malformed svg",),
    ),
    ("SVG root not svg", lambda d: _run(d, "c.svg", "<html><body/></html>"), ("not <svg>",)),
    (
        "SVG with entities",
        lambda d: _run(
            d,
            "e.svg",
            "<?xml version='1.0'?><!DOCTYPE svg ["
            "<!ENTITY x SYSTEM 'file:///etc/passwd'>]><svg>&x;</svg>",
        ),
        ("entities",),
    ),
    (
        "SVG without paths",
        lambda d: _run(d, "n.svg", f"<svg {SVG_NS}><text>hi</text></svg>"),
        ("no lines, arcs or curves",),
    ),
    ("SVG empty", lambda d: _run(d, "z.svg", b""), ("empty",)),
    (
        "DXF bad number",
        lambda d: _run(d, "a.dxf", DXF_HEAD + "0\nLINE\n10\nabc\n0\nENDSEC\n"),
        ("malformed dxf",),
    ),
    ("DXF without ENTITIES", lambda d: _run(d, "b.dxf", "hello world\n"), ("no entities section",)),
    (
        "binary DXF",
        lambda d: _run(d, "c.dxf", b"AutoCAD Binary DXF\r\n\x1a\x00" + bytes(64)),
        ("binary dxf",),
    ),
    # --- knots files ---------------------------------------------------------------------------
    (
        "knots off the contour",
        lambda d: _run(d, "k1.csv", GOOD, "--knots", _w(d, "k1k.csv", "s_m\n0\n5\n")),
        ("off the contour",),
    ),
    (
        "knot point far from contour",
        lambda d: _run(d, "k2.csv", GOOD, "--knots", _w(d, "k2k.csv", "x_mm,y_mm\n0,0\n")),
        ("snap tolerance",),
    ),
    (
        "repeated knots (zero chord)",
        lambda d: _run(d, "k3.csv", GOOD, "--knots", _w(d, "k3k.csv", "s_m\n0\n0.1\n0.1\n")),
        ("same place",),
    ),
    (
        "knots out of order",
        lambda d: _run(d, "k4.csv", GOOD, "--knots", _w(d, "k4k.csv", "s_m\n0\n0.3\n0.1\n")),
        ("comes before",),
    ),
    (
        "knots wrong header",
        lambda d: _run(d, "k5.csv", GOOD, "--knots", _w(d, "k5k.csv", "s\n0\n")),
        ("knots header",),
    ),
    (
        "knots NaN",
        lambda d: _run(d, "k6.csv", GOOD, "--knots", _w(d, "k6k.csv", "s_m\nnan\n")),
        ("finite",),
    ),
    (
        "knots binary",
        lambda d: _run(d, "k7.csv", GOOD, "--knots", _w(d, "k7k.csv", bytes(99))),
        ("binary",),
    ),
    (
        "knots empty",
        lambda d: _run(d, "k8.csv", GOOD, "--knots", _w(d, "k8k.csv", b"")),
        ("empty",),
    ),
    (
        "knots missing",
        lambda d: _run(d, "k9.csv", GOOD, "--knots", str(d / "nope.csv")),
        ("not found",),
    ),
    # --- run options and robot file ------------------------------------------------------------
    ("speed not a number", lambda d: _run(d, "o1.csv", GOOD, "--speed", "fast"), ("speed",)),
    ("speed negative", lambda d: _run(d, "o2.csv", GOOD, "--speed", "-1"), ("speed",)),
    ("alpha above 1", lambda d: _run(d, "o3.csv", GOOD, "--alpha", "2"), ("alpha",)),
    ("grid step 0", lambda d: _run(d, "o4.csv", GOOD, "--grid-step-mm", "0"), ("grid step",)),
    (
        "cut-off negative",
        lambda d: _run(d, "o5.csv", GOOD, "--split", "lowpass", "--cutoff", "-1"),
        ("cut-off",),
    ),
    (
        "robot file missing",
        lambda d: _run(d, "o6.csv", GOOD, "--robot", str(d / "r.toml")),
        ("no such file", "r.toml"),
    ),
    (
        "robot file not TOML",
        lambda d: _run(d, "o7.csv", GOOD, "--robot", _w(d, "r.toml", "[m")),
        ("robot file", "toml"),
    ),
    (
        "robot value not a number",
        lambda d: _run(d, "o8.csv", GOOD, "--robot", _robot(d, "l1_m = 0.7248", "l1_m = 'long'")),
        ("robot file", "l1_m", "must be a number"),
    ),
    (
        "robot unknown key",
        lambda d: _run(d, "o9.csv", GOOD, "--robot", _w(d, "r.toml", "[macro]\nfoo = 1\n")),
        ("unknown key", "foo"),
    ),
    (
        "output folder missing",
        lambda d: _run(d, "oa.csv", GOOD, "--summary", str(d / "no/s.json")),
        ("folder of output", "does not exist"),
    ),
    (
        "output is a folder",
        lambda d: _run(d, "ob.csv", GOOD, "--summary", str(d)),
        ("is a folder",),
    ),
    (
        "dualarm output folder missing",
        lambda d: ["dualarm", "--out", str(d / "no/x.csv")],
        ("does not exist",),
    ),
    (
        "montecarlo output is a folder",
        lambda d: ["montecarlo", _w(d, "m.csv", GOOD), "--summary", str(d)],
        ("is a folder",),
    ),
    ("unknown command", lambda d: ["bogus"], ("invalid choice",)),
    ("no command", lambda d: [], ("required",)),
    # --- mmlib dualarm -------------------------------------------------------------------------
    ("dualarm mass negative", lambda d: ["dualarm", "--mass", "-1"], ("--mass", "(0, 1000] kg")),
    ("dualarm mass NaN", lambda d: ["dualarm", "--mass", "nan"], ("--mass", "got nan")),
    ("dualarm mass huge", lambda d: ["dualarm", "--mass", "1e9"], ("--mass", "(0, 1000] kg")),
    ("dualarm mass text", lambda d: ["dualarm", "--mass", "heavy"], ("--mass", "a number")),
    ("dualarm stiffness 0", lambda d: ["dualarm", "--stiffness", "0"], ("--stiffness",)),
    ("dualarm control", lambda d: ["dualarm", "--control", "magic"], ("--control",)),
    ("dualarm period 0", lambda d: ["dualarm", "--period", "0"], ("period",)),
    ("dualarm vmax negative", lambda d: ["dualarm", "--vmax", "-1"], ("vmax",)),
    ("dualarm model error 1", lambda d: ["dualarm", "--model-error", "1"], ("--model-error",)),
    ("dualarm arm set", lambda d: ["dualarm", "--arm-a-set", "x"], ("--arm-a-set",)),
    # --- mmlib montecarlo ----------------------------------------------------------------------
    (
        "montecarlo runs 0",
        lambda d: ["montecarlo", _w(d, "m.csv", GOOD), "--runs", "0"],
        ("--runs",),
    ),
    (
        "montecarlo runs text",
        lambda d: ["montecarlo", _w(d, "m.csv", GOOD), "--runs", "x"],
        ("--runs",),
    ),
    (
        "montecarlo macro 2",
        lambda d: ["montecarlo", _w(d, "m.csv", GOOD), "--macro", "2"],
        ("--macro",),
    ),
    (
        "montecarlo galvo NaN",
        lambda d: ["montecarlo", _w(d, "m.csv", GOOD), "--galvo", "nan"],
        ("--galvo",),
    ),
    ("montecarlo empty contour", lambda d: ["montecarlo", _w(d, "m.csv", "")], ("empty",)),
    (
        "montecarlo unreachable",
        lambda d: ["montecarlo", _w(d, "m.csv", "x_mm,y_mm\n1500,0\n1600,0\n"), "--runs", "2"],
        ("unreachable",),
    ),
    # --- mmlib batch ---------------------------------------------------------------------------
    (
        "batch source missing",
        lambda d: ["batch", str(d / "no"), "--out", str(d / "o")],
        ("no such file or folder",),
    ),
    ("batch no --out", lambda d: ["batch", _w(d, "b.csv", GOOD)], ("--out",)),
    (
        "batch unknown type",
        lambda d: ["batch", _w(d, "b.txt", GOOD), "--out", str(d / "o")],
        ("unknown file type",),
    ),
    (
        "batch workers 0",
        lambda d: ["batch", _w(d, "b.csv", GOOD), "--out", str(d / "o"), "--workers", "0"],
        ("--workers",),
    ),
    (
        "batch empty file",
        lambda d: ["batch", _w(d, "b.csv", ""), "--out", str(d / "o")],
        ("b.csv", "empty"),
    ),
    (
        "batch binary DXF",
        lambda d: ["batch", _w(d, "b.dxf", bytes(range(256))), "--out", str(d / "o")],
        ("b.dxf", "binary"),
    ),
    ("batch empty folder", lambda d: ["batch", str(d), "--out", str(d / "o")], ("holds no .csv",)),
    (
        "batch knot spacing",
        lambda d: ["batch", _w(d, "b.csv", GOOD), "--out", str(d / "o"), "--knot-spacing", "-1"],
        ("--knot-spacing",),
    ),
    (
        "batch task seconds",
        lambda d: ["batch", _w(d, "b.csv", GOOD), "--out", str(d / "o"), "--task-seconds", "nan"],
        ("--task-seconds",),
    ),
    (
        "batch --out is a file",
        lambda d: ["batch", _w(d, "b.csv", GOOD), "--out", _w(d, "f.txt", "x"), "--serial"],
        ("--out", "not a folder"),
    ),
    (
        "batch bad robot",
        lambda d: [
            "batch",
            _w(d, "b.csv", GOOD),
            "--out",
            str(d / "o"),
            "--robot",
            _w(d, "r.toml", "[macro]\nalpha = 5\n"),
        ],
        ("robot file", "alpha"),
    ),
    # --- mmlib sweep ---------------------------------------------------------------------------
    (
        "sweep study missing",
        lambda d: ["sweep", str(d / "s.toml"), "--out", str(d / "o")],
        ("no such study file",),
    ),
    (
        "sweep not TOML",
        lambda d: ["sweep", _w(d, "s.toml", "[grid\n"), "--out", str(d / "o")],
        ("study file s.toml", "not valid toml"),
    ),
    (
        "sweep binary",
        lambda d: ["sweep", _w(d, "s.toml", bytes(range(256))), "--out", str(d / "o")],
        ("study file s.toml", "binary"),
    ),
    (
        "sweep unknown key",
        lambda d: ["sweep", _w(d, "s.toml", "foo = 1\n"), "--out", str(d / "o")],
        ("unknown key", "foo"),
    ),
    (
        "sweep contour missing",
        lambda d: ["sweep", _w(d, "s.toml", "contour = 'no.csv'\n"), "--out", str(d / "o")],
        ("not found", "no.csv"),
    ),
    (
        "sweep contour bad",
        lambda d: [
            "sweep",
            _w(d, "s.toml", f"contour = '{_w(d, 'e.csv', '')}'\n"),
            "--out",
            str(d / "o"),
        ],
        ("empty",),
    ),
    (
        "sweep speed negative",
        lambda d: ["sweep", _w(d, "s.toml", "[grid]\nspeed_m_s = [-1]\n"), "--out", str(d / "o")],
        ("speed_m_s",),
    ),
    (
        "sweep empty axis",
        lambda d: ["sweep", _w(d, "s.toml", "[grid]\nplanner = []\n"), "--out", str(d / "o")],
        ("planner", "non-empty"),
    ),
    (
        "sweep too many draws",
        lambda d: [
            "sweep",
            _w(d, "s.toml", "[montecarlo]\nn = 100000000\n"),
            "--out",
            str(d / "o"),
        ],
        ("n in [montecarlo]",),
    ),
    (
        "sweep --out is a file",
        lambda d: ["sweep", _w(d, "s.toml", "name = 'x'\n"), "--out", _w(d, "f.txt", "x")],
        ("--out", "not a folder"),
    ),
    # --- malformed files named in the user's terms (no library text; issue: robustness gaps) ----
    # contour CSV
    (
        "CSV UTF-16",
        lambda d: _run(d, "u16.csv", "x_mm,y_mm\n800,0\n900,0\n".encode("utf-16")),
        ("u16.csv", "utf-16", "save it as utf-8"),
    ),
    (
        "CSV latin-1 names its line",
        lambda d: _run(d, "l1.csv", "x_mm,y_mm\n800,0\n9\xe9,0\n".encode("latin-1")),
        ("l1.csv", "not utf-8", "line 3", "0xe9"),
    ),
    (
        "CSV number of 5000 digits is cut short in the message",
        lambda d: _run(d, "dg.csv", "x_mm,y_mm\n800,0\n" + "9" * 5000 + ",0\n"),
        ("dg.csv", "line 3", "finite", "…"),
    ),
    (
        "CSV typographic minus",
        lambda d: _run(d, "mi.csv", "x_mm,y_mm\n800,0\n900,\u22121\n"),
        ("mi.csv", "line 3", "not a number", "use '-'"),
    ),
    (
        "CSV decimal comma",
        lambda d: _run(d, "dc.csv", "x_mm;y_mm\n800,5;0\n900;0\n"),
        ("dc.csv", "line 2", "decimal comma"),
    ),
    # SVG
    (
        "SVG cut short",
        lambda d: _run(d, "half.svg", _half("bracket.svg")),
        ("half.svg", "not valid xml at line", "column"),
    ),
    (
        "SVG garbage without NUL bytes",
        lambda d: _run(d, "g.svg", bytes(range(1, 256)) * 3),
        ("g.svg", "not valid xml", "does not start with an xml element"),
    ),
    (
        "SVG UTF-16",
        lambda d: _run(d, "u16.svg", _svg("<path d='M 0 0 L 9 0 L 9 9'/>").encode("utf-16")),
        ("u16.svg", "utf-16"),
    ),
    (
        "SVG latin-1",
        lambda d: _run(d, "l1.svg", _svg("<title>caf\xe9</title>").encode("latin-1")),
        ("l1.svg", "line 2", "not utf-8"),
    ),
    (
        "SVG nested too deep",
        lambda d: _run(d, "deep.svg", _svg("<g>" * 300 + "</g>" * 300)),
        ("deep.svg", "nested more than 256 deep"),
    ),
    (
        "SVG NaN in a path",
        lambda d: _run(d, "nan.svg", _svg("<path d='M 0 0 L nan 0 L 10 10'/>")),
        ("nan.svg", "<path> at line 2", "'nan 0 l 10 1'", "finite"),
    ),
    (
        "SVG huge number in a path",
        lambda d: _run(d, "big.svg", _svg("<path d='M 0 0 L 1e308 0 L 10 10'/>")),
        ("big.svg", "<path> at line 2", "1e308", "far larger than any drawing"),
    ),
    (
        "SVG path cut inside a command",
        lambda d: _run(d, "cut.svg", _svg("<path d='M 0 0 L 10 0 C 1 2 3'/>")),
        ("cut.svg", "<path> at line 2", "'c'", "3 numbers"),
    ),
    (
        "SVG path without a move",
        lambda d: _run(d, "z.svg", _svg("<path d='Z'/>")),
        ("z.svg", "must start with a move"),
    ),
    (
        "SVG circle without r",
        lambda d: _run(d, "c.svg", _svg("<circle cx='5' cy='5'/>")),
        ("c.svg", "<circle> at line 2", "no r"),
    ),
    (
        "SVG rect with units",
        lambda d: _run(d, "r.svg", _svg("<rect x='0' y='0' width='5furlong' height='5'/>")),
        ("r.svg", "<rect>", "width is '5furlong'", "CSS unit"),
    ),
    (
        "SVG polyline with an odd count",
        lambda d: _run(d, "p.svg", _svg("<polyline points='0,0 5,5 9'/>")),
        ("p.svg", "<polyline>", "5 numbers", "pairs"),
    ),
    (
        "SVG bad transform",
        lambda d: _run(d, "t.svg", _svg("<path transform='matrix(1,2)' d='M 0 0 L 9 0 L 9 9'/>")),
        ("t.svg", "matrix(…) has 2 numbers, expected 6"),
    ),
    (
        "SVG XML with no paths",
        lambda d: _run(d, "e.svg", _svg("<g><desc>only a description</desc></g>")),
        ("e.svg", "no lines, arcs or curves"),
    ),
    # DXF
    (
        "DXF cut short",
        lambda d: _run(d, "half.dxf", _half("plate.dxf")),
        ("half.dxf", "entities section is not closed", "cut short"),
    ),
    (
        "DXF odd number of lines",
        lambda d: _run(d, "odd.dxf", DXF_HEAD + "0\nLINE\n10\n"),
        ("odd.dxf", "odd number of lines (7)", "pairs"),
    ),
    (
        "DXF group code not a number",
        lambda d: _run(d, "gc.dxf", DXF_HEAD + "abc\nLINE\n10\n0\n0\nENDSEC\n"),
        ("gc.dxf", "line 5", "group code 'abc'"),
    ),
    (
        "DXF NaN coordinate",
        lambda d: _run(d, "nan.dxf", _dxf("0\nLINE\n10\nnan\n20\n0\n11\n9\n21\n0\n")),
        ("nan.dxf", "line 8", "line x (group 10)", "finite"),
    ),
    (
        "DXF huge coordinate",
        lambda d: _run(d, "big.dxf", _dxf("0\nLINE\n10\n1e308\n20\n0\n11\n9\n21\n0\n")),
        ("big.dxf", "line 8", "far larger than any drawing"),
    ),
    (
        "DXF circle without a radius",
        lambda d: _run(d, "c.dxf", _dxf("0\nCIRCLE\n10\n0\n20\n0\n")),
        ("c.dxf", "circle at line 6", "no radius (group 40)"),
    ),
    (
        "DXF arc angle not a number",
        lambda d: _run(d, "a.dxf", _dxf("0\nARC\n10\n0\n20\n0\n40\n5\n50\nabc\n51\n9\n")),
        ("a.dxf", "line 14", "start angle", "'abc', not a number"),
    ),
    (
        "DXF polyline x without y",
        lambda d: _run(d, "lw.dxf", _dxf("0\nLWPOLYLINE\n90\n2\n10\n0\n20\n0\n10\n5\n")),
        ("lw.dxf", "lwpolyline at line 6", "2 x values but 1 y values"),
    ),
    (
        "DXF spline with fit points only",
        lambda d: _run(d, "sp.dxf", _dxf("0\nSPLINE\n71\n3\n11\n0\n21\n0\n11\n1\n21\n1\n")),
        ("sp.dxf", "spline at line 6", "control points"),
    ),
    (
        "DXF bulge of a degenerate arc",
        lambda d: _run(
            d,
            "bu.dxf",
            _dxf("0\nLWPOLYLINE\n90\n2\n70\n0\n10\n0\n20\n0\n42\n1e300\n10\n5\n20\n0\n"),
        ),
        ("bu.dxf", "bulge (group 42)", "far larger"),
    ),
    (
        "DXF $INSUNITS not a number",
        lambda d: _run(
            d,
            "un.dxf",
            "0\nSECTION\n2\nHEADER\n9\n$INSUNITS\n70\nmm\n0\nENDSEC\n"
            + _dxf("0\nLINE\n10\n0\n20\n0\n11\n9\n21\n0\n"),
        ),
        ("un.dxf", "$insunits is 'mm'", "unit code"),
    ),
    (
        "DXF with no entities",
        lambda d: _run(d, "ne.dxf", _dxf("")),
        ("ne.dxf", "no lines, arcs or curves"),
    ),
    (
        "DXF insert of a missing block (no library log on stderr)",
        lambda d: _run(d, "in.dxf", _dxf("0\nINSERT\n2\nNOPE\n10\n0\n20\n0\n")),
        ("in.dxf", "no lines, arcs or curves"),
    ),
    (
        "DXF UTF-16",
        lambda d: _run(d, "u16.dxf", _dxf("0\nLINE\n10\n0\n20\n0\n").encode("utf-16")),
        ("u16.dxf", "utf-16"),
    ),
    # knots files
    ("knots UTF-16", lambda d: _knots(d, "s_m\n0\n".encode("utf-16")), ("kk.csv", "utf-16")),
    (
        "knots latin-1",
        lambda d: _knots(d, "s_m\n0\n0.1\xe9\n".encode("latin-1")),
        ("kk.csv", "not utf-8", "line 3"),
    ),
    (
        "knots huge point (no numpy warnings)",
        lambda d: _knots(d, "x_m,y_m\n1e308,1e308\n"),
        ("kk.csv", "line 2", "over 1000 m", "units"),
    ),
    (
        "knots value of 5000 digits",
        lambda d: _knots(d, "s_m\n" + "9" * 5000 + "\n"),
        ("kk.csv", "line 2", "finite", "…"),
    ),
    (
        "knots file is a folder",
        lambda d: _run(d, "kf.csv", GOOD, "--knots", str(d)),
        ("is a folder",),
    ),
    # robot TOML
    ("robot UTF-16", lambda d: _robot_file(d, "[macro]\n".encode("utf-16")), ("rr.toml", "utf-16")),
    (
        "robot latin-1",
        lambda d: _robot_file(d, "# caf\xe9\n[macro]\n".encode("latin-1")),
        ("robot file rr.toml", "not utf-8", "line 1"),
    ),
    ("robot binary", lambda d: _robot_file(d, bytes(range(256))), ("robot file rr.toml", "binary")),
    (
        "robot cut short",
        lambda d: _robot_file(d, "[macro]\nkp = [8863.2, 1303.2\n"),
        ("robot file rr.toml", "not valid toml", "list", "not closed", "cut short"),
    ),
    (
        "robot bare word",
        lambda d: _robot_file(d, "[macro]\nl1_m = long\n"),
        ("robot file rr.toml", "line 2, column 8", "not a number, quoted text"),
    ),
    (
        "robot key given twice",
        lambda d: _robot_file(d, "[macro]\nl1_m = 0.7\nl1_m = 0.7\n"),
        ("line 3", "given twice"),
    ),
    (
        "robot table is a number",
        lambda d: _robot_file(d, "macro = 5\n"),
        ("robot file rr.toml", "[macro] must be a table", "got 5"),
    ),
    (
        "robot pair of words",
        lambda d: _robot_file(d, "[macro]\ntau_limit_Nm = ['a', 'b']\n"),
        ("tau_limit_nm in [macro]", "2 numbers like [200, 60]", "['a', 'b']"),
    ),
    (
        "robot pair is one number",
        lambda d: _robot_file(d, "[macro]\nkp = 5\n"),
        ("kp in [macro]", "2 numbers", "got 5"),
    ),
    (
        "robot NaN in a pair",
        lambda d: _robot_file(d, "[macro]\ntau_limit_Nm = [nan, 60]\n"),
        ("tau_limit_nm in [macro]", "finite", "[nan, 60]"),
    ),
    (
        "robot period inf",
        lambda d: _robot_file(d, "[macro]\nperiod_s = inf\n"),
        ("period_s in [macro]", "finite", "inf"),
    ),
    (
        "robot period huge",
        lambda d: _robot_file(d, "[macro]\nperiod_s = 1e300\n"),
        ("period_s in [macro]", "far too large"),
    ),
    (
        "robot period in ms",
        lambda d: _robot_file(d, "[macro]\nperiod_s = 10\n[micro]\nperiod_s = 1\n"),
        ("macro period must lie in (0, 1] s",),
    ),
    (
        "robot micro period tiny",
        lambda d: _robot_file(d, "[micro]\nperiod_s = 1e-300\n"),
        ("micro period must be at least 1/1000",),
    ),
    (
        "robot whole number expected",
        lambda d: _robot_file(d, "[macro]\nencoder_bits = 2.5\n"),
        ("encoder_bits in [macro]", "whole number", "2.5"),
    ),
    (
        "robot huge whole number",
        lambda d: _robot_file(d, "[macro]\nencoder_bits = " + "9" * 500 + "\n"),
        ("encoder_bits in [macro]", "far too large"),
    ),
    (
        "robot galvo gain 0",
        lambda d: _robot_file(d, "[micro]\ngain_deg_per_V = 0\n"),
        ("galvo gain", "positive"),
    ),
    (
        "robot link length huge",
        lambda d: _robot_file(d, "[macro]\nl1_m = 1e20\n"),
        ("link lengths over 1000 m", "units"),
    ),
    (
        "robot date instead of a number",
        lambda d: _robot_file(d, "[macro]\nl1_m = 1979-05-27\n"),
        ("l1_m in [macro]", "must be a number", "1979-05-27"),
    ),
    (
        "robot unknown table",
        lambda d: _robot_file(d, "[macr]\nl1_m = 0.7\n"),
        ("unknown table or key 'macr'", "[macro], [micro], [scanner], [controller], [joints]"),
    ),
    # study TOML
    ("study UTF-16", lambda d: _sweep(d, "name = 'x'\n".encode("utf-16")), ("st.toml", "utf-16")),
    (
        "study latin-1",
        lambda d: _sweep(d, "name = 'caf\xe9'\n".encode("latin-1")),
        ("study file st.toml", "not utf-8", "line 1"),
    ),
    (
        "study cut short",
        lambda d: _sweep(d, "[grid]\nspeed_m_s = [0.2, "),
        ("study file st.toml", "not valid toml", "cut short"),
    ),
    (
        "study contour is a number",
        lambda d: _sweep(d, "contour = 5\n"),
        ("contour must be the path of a contour file", "got 5"),
    ),
    (
        "study robot is a list",
        lambda d: _sweep(d, "robot = ['a.toml']\n"),
        ("robot must be the path of a robot file", "['a.toml']"),
    ),
    (
        "study contour file malformed",
        lambda d: _sweep(d, "contour = 'bad.svg'\n" if _w(d, "bad.svg", BAD_SVG) else ""),
        ("bad.svg", "<path> at line 2", "finite"),
    ),
    (
        "batch file named in the message",
        lambda d: ["batch", _w(d, "nan.dxf", _dxf("0\nLINE\n10\nnan\n")), "--out", str(d / "o")],
        ("nan.dxf: malformed dxf", "line 8"),
    ),
    (
        "file name of 5000 characters",
        lambda d: ["sweep", _w(d, "ln.toml", f"contour = '{'x' * 5000}.csv'\n"), "--out", "o"],
        ("…xxxx", "file name too long"),
    ),
    # --- calibration: measured points (mmlib calibrate) ---------------------------------------
    ("measured empty file", lambda d: ["calibrate", _w(d, "e.csv", b"")], ("empty",)),
    (
        "measured missing columns",
        lambda d: _measured(d, header="x_cmd_mm,y_cmd_mm,x_mm,y_mm"),
        ("meas.csv", "missing columns x_meas_mm, y_meas_mm"),
    ),
    (
        "measured too few points",
        lambda d: _measured(d, _grid_rows(5)[:12]),
        ("meas.csv", "too few points: 12", "at least 16"),
    ),
    (
        "measured duplicated points",
        lambda d: _measured(d, _grid_rows(5, lambda r: [*r, r[3]])),
        ("meas.csv", "given twice", "line 5 and line 27"),
    ),
    (
        "measured duplicated measurement",
        lambda d: _measured(d, _grid_rows(5, lambda r: [*r[:-1], [*r[-1][:2], *r[0][2:]]])),
        ("measured the same position", "line 2"),
    ),
    (
        "measured collinear points",
        lambda d: _measured(d, [[x, 0.5 * x, x, 0.5 * x] for x in range(-10, 10)]),
        ("lie on one line",),
    ),
    (
        "measured command outside the field",
        lambda d: _measured(d, _grid_rows(5, lambda r: [[2 * a, b, 2 * c, e] for a, b, c, e in r])),
        ("(-24.000, -12.000) mm", "line 2", "outside the field"),
    ),
    (
        "measured values outside the field (units)",
        lambda d: _measured(
            d, _grid_rows(5, lambda r: [[a, b, c * 1e3, e * 1e3] for a, b, c, e in r])
        ),
        ("far outside the field", "units"),
    ),
    (
        "measured not a full grid",
        lambda d: _measured(d, [*_grid_rows(5)[1:], [1.0, 1.0, 1.0, 1.0]]),
        ("off the pattern's grid", "line 26"),
    ),
    (
        "measured NaN",
        lambda d: _measured(d, _grid_rows(5, lambda r: [[float("nan"), 0, 0, 0], *r[1:]])),
        ("line 2", "finite"),
    ),
    (
        "measured not a number",
        lambda d: [
            "calibrate",
            _w(d, "m.csv", "x_cmd_mm,y_cmd_mm,x_meas_mm,y_meas_mm\n1,2,3,4,5\n1,2,3,x\n"),
        ],
        ("line 3", "'x' is not a number"),
    ),
    (
        "measured swapped columns",
        lambda d: _measured(d, _grid_rows(5, lambda r: [[a, b, e, c] for a, b, c, e in r])),
        ("mirrored", "columns"),
    ),
    (
        "measured UTF-16",
        lambda d: ["calibrate", _w(d, "u.csv", "x_cmd_mm,y_cmd_mm\n".encode("utf-16"))],
        ("utf-16",),
    ),
    ("measured binary", lambda d: ["calibrate", _w(d, "b.csv", bytes(range(256)))], ("binary",)),
    ("measured missing file", lambda d: ["calibrate", str(d / "nope.csv")], ("not found",)),
    (
        "calibrate noise not positive",
        lambda d: [*_measured(d), "--noise-um", "0"],
        ("--noise-um",),
    ),
    # --- calibration: correction files (mmlib run --correction) -------------------------------
    (
        "correction missing columns",
        lambda d: _run(d, "c1.csv", GOOD, "--correction", _w(d, "c.csv", "x_mm,y_mm\n1,2\n")),
        ("correction file c.csv", "missing columns x_cmd_mm, y_cmd_mm, inside, residual_um"),
    ),
    (
        "correction missing node",
        lambda d: _corrupt_correction(d, lambda cells: "# " + ",".join(cells)),
        ("bad_corr.csv", "do not make a full grid"),
    ),
    (
        "correction inside not 0 or 1",
        lambda d: _corrupt_correction(d, lambda c: ",".join([*c[:4], "7", *c[5:]])),
        ("bad_corr.csv", "inside must be 0 or 1"),
    ),
    (
        "contour outside the calibrated area",
        _small_correction,
        ("field", "leaves the calibrated area of corr.csv", "not extrapolated"),
    ),
    (
        "montecarlo calibration pattern too small",
        lambda d: [
            "montecarlo",
            _w(d, "mc.csv", GOOD),
            "--runs",
            "1",
            "--calibrate",
            "--calib-grid",
            "3",
        ],
        ("--calibrate", "4 to 101 points"),
    ),
    (
        "montecarlo calibration noise not finite",
        lambda d: ["montecarlo", _w(d, "mn.csv", GOOD), "--calibrate", "--calib-noise-um", "nan"],
        ("--calib-noise-um",),
    ),
    (
        "montecarlo seed negative",
        lambda d: ["montecarlo", _w(d, "m.csv", GOOD), "--runs", "1", "--seed", "-1"],
        ("--seed",),
    ),
]


@pytest.mark.parametrize(("builder", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_exit_2_one_named_line(builder, words, tmp_path, capsys):
    d = tmp_path / "in"
    d.mkdir()
    argv = builder(d)
    before = set(tmp_path.rglob("*"))
    code = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("mmlib: error: ")
    assert len(lines[0]) < 400, lines[0]  # a sentence, not a dump of the input
    for w in words:
        assert w.lower() in lines[0].lower(), (w, lines[0])
    new = set(tmp_path.rglob("*")) - before
    # bad input writes nothing, except a failed run's summary at the path the user gave
    assert all("summary" in argv and str(p) in argv for p in new), new


def test_every_problem_of_the_brief_has_a_case():
    ids = " | ".join(c[0] for c in CASES).lower()
    for needle in (
        "empty file",
        "binary",
        "wrong header",
        "nan",
        "inf",
        "one point",
        "zero chord",
        "self-intersection",
        "outside the reach",
        "dead zone",
        "singular",
        "field",
        "torque-infeasible",
        "knots off",
        "unknown file type",
        "svg",
        "dxf",
        "oversized",
        "too many points",
        "dualarm",
        "batch",
        "sweep",
        "montecarlo",
        "measured missing columns",
        "measured too few points",
        "measured duplicated",
        "measured collinear",
        "outside the field",
        "correction",
        "calibrated area",
    ):
        assert needle in ids, needle


def test_consecutive_repeated_points_are_dropped_not_refused():
    """CAD exports repeat points; a repeat with nothing between carries no geometry."""
    from mmlib.io.contour_io import load_contour

    c = load_contour(b"x_mm,y_mm\n800,0\n900,0\n900,0\n900,100\n", filetype="csv")
    assert len(c.points) == 3


def test_process_exit_has_no_traceback(tmp_path):
    import subprocess
    import sys

    f = _w(tmp_path, "bin.svg", bytes(range(256)) * 4)
    p = subprocess.run(
        [sys.executable, "-m", "mmlib.cli.main", "run", f],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


# --- security: writers stay inside the paths the user chose ----------------------------------------
def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def test_batch_writes_only_inside_out_and_never_uses_names_from_files(tmp_path, capsys):
    import csv
    import re

    src = tmp_path / "sheet"
    src.mkdir()
    part = "x_mm,y_mm\n900,0\n940,0\n940,40\n900,40\n900,0\n"
    (src / "a\nb.csv").write_text(part)  # a file name holding a line break
    (src / "=cmd().csv").write_text(part)
    evil = "../../escaped"
    (src / "p.svg").write_text(
        f"<svg {SVG_NS} id='{evil}'><title>{evil}</title>"
        f"<path id='{evil}' d='M 0 0 L 40 0 L 40 30 Z'/></svg>"
    )
    (src / "q.dxf").write_text(
        DXF_HEAD + f"0\nLINE\n8\n{evil}\n10\n0\n20\n0\n11\n30\n21\n0\n0\nENDSEC\n0\nEOF\n"
    )
    out = tmp_path / "out"
    before = _files(tmp_path)
    code = main(["batch", str(src), "--out", str(out), "--serial", "--quiet"])
    capsys.readouterr()
    assert code in (0, 1)
    new = _files(tmp_path) - before
    assert new and all(out in p.parents for p in new), new
    for p in new:
        rel = p.relative_to(out).as_posix()
        assert rel in ("index.csv", "batch.json") or re.fullmatch(
            r"parts/\d{4}-[0-9a-f]{8}\.(csv|json)", rel
        ), rel
    rows = list(csv.DictReader((out / "index.csv").open()))
    assert len(rows) == 4
    assert all("\n" not in r["source"] and "escaped" not in r["source"] for r in rows)


def test_sweep_and_run_write_only_the_chosen_paths(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text("name = '../../escaped'\n[base]\nspeed_m_s = 0.4\n")
    out = tmp_path / "out"
    before = _files(tmp_path)
    assert main(["sweep", str(study), "--out", str(out), "--serial", "--quiet"]) == 0
    new = _files(tmp_path) - before
    assert {p.name for p in new} == {"results.csv", "study.json", "error_vs_speed.png"}
    assert all(p.parent == out for p in new)
    c = _w(tmp_path, "c.csv", GOOD)
    before = _files(tmp_path)
    args = ["run", c, "--out", str(tmp_path / "t.csv"), "--summary", str(tmp_path / "s.json")]
    assert main([*args, "--quiet"]) == 0
    assert {p.name for p in _files(tmp_path) - before} == {"t.csv", "s.json"}
    capsys.readouterr()


def test_an_unexpected_error_is_an_internal_error_not_bad_input(tmp_path, capsys, monkeypatch):
    """A case no check caught (a bug) ends with exit 1 and one line saying it is internal, with
    no library text, and the file its traceback was written to; --debug prints the traceback."""
    import mmlib.cli.run as run_cli

    def boom(*_a, **_k):
        raise IndexError("index 0 is out of bounds for axis 0 with size 0")

    monkeypatch.setattr(run_cli, "read_contour", boom)
    argv = ["run", _w(tmp_path, "c.csv", GOOD)]
    monkeypatch.delenv("MMLIB_DEBUG", raising=False)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (IndexError)" in err
    assert "out of bounds" not in err and "Traceback" not in err
    trace = Path(err.split("traceback in ")[1].split(";")[0])
    assert "IndexError: index 0 is out of bounds" in trace.read_text()
    trace.unlink()
    assert main([*argv, "--debug"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "out of bounds" in err


# --- the designer: its uploads give the command's messages -----------------------------------------
DESIGNER_UPLOADS = [
    ("nan.svg", BAD_SVG.encode()),
    ("half.svg", _half("bracket.svg")),
    ("c.dxf", _dxf("0\nCIRCLE\n10\n0\n20\n0\n").encode()),
    ("u16.csv", "x_mm,y_mm\n800,0\n900,0\n".encode("utf-16")),
    ("l1.csv", "x_mm,y_mm\n800,0\n9\xe9,0\n".encode("latin-1")),
]


@pytest.mark.parametrize(("name", "data"), DESIGNER_UPLOADS, ids=[u[0] for u in DESIGNER_UPLOADS])
def test_designer_upload_names_the_problem_like_the_command(name, data, tmp_path, capsys):
    from mmdesigner.panels.contour import load_source

    from mmlib.model.params import RobotParams
    from mmlib.stages.contour import ContourError

    with pytest.raises(ContourError) as e:
        load_source(data, name, None, RobotParams())  # what "Upload contour" calls
    assert main(["run", _w(tmp_path, name, data)]) == 2
    cli = capsys.readouterr().err.strip().removeprefix("mmlib: error: ")
    assert str(e.value) == cli and cli.startswith(f"{name}: ")


def test_a_numpy_broadcast_error_is_internal_not_bad_input(tmp_path, capsys, monkeypatch):
    """numpy's broadcast error is a ValueError, and a bug: exit 1 and "internal error", never
    exit 2 as if the input were wrong."""
    import mmlib.cli.run as run_cli

    def broken(*_a, **_k):
        raise ValueError("operands could not be broadcast together with shapes (3,) (4,)")

    monkeypatch.setattr(run_cli, "run", broken)
    monkeypatch.delenv("MMLIB_DEBUG", raising=False)
    assert main(["run", _w(tmp_path, "c.csv", GOOD), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (ValueError)" in err and "not your input" in err
    Path(err.split("traceback in ")[1].split(";")[0]).unlink()


def test_a_value_just_past_a_bound_reads_apart_from_it(tmp_path, capsys):
    """1.000000001e9 over a bound of 1e9 is not "got 1e+09": the refused value is written
    with the digits that tell it from the bound."""
    code = main(["run", "--jerk-limit", "1.000000001e9,1", "--out", str(tmp_path / "t.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "must lie in (0, 1e+09] rad/s³, got 1000000001" in err[0]
