"""Writes this folder's DXF fixtures with ezdxf (the SVGs are written by hand).

Run from the repository: ``.venv/bin/python tests/data/drawings/make_fixtures.py``. Each file
pins one case of docs/drawings.md; tests/test_drawings.py says what each must give.
"""

from __future__ import annotations

import math
from pathlib import Path

import ezdxf

HERE = Path(__file__).resolve().parent


def entities() -> None:
    """Every kind of curve and a few things that are not marked, on three layers (mm)."""
    doc = ezdxf.new("R2010", units=4)
    for name, colour in (("CUT", 1), ("ENGRAVE", 5), ("NOTES", 3)):
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()
    cut = {"layer": "CUT"}
    msp.add_circle((0, 0), 20, dxfattribs=cut)  # 0: a circle
    msp.add_ellipse((80, 0), major_axis=(30, 10), ratio=0.4, dxfattribs=cut)  # 1: rotated
    msp.add_ellipse(
        (160, 0),
        major_axis=(0, 25),
        ratio=0.5,
        start_param=0.0,
        end_param=math.pi,
        dxfattribs={"layer": "ENGRAVE"},
    )  # 2: half an ellipse
    msp.add_arc((0, 80), 15, 30, 250, dxfattribs={"layer": "ENGRAVE"})  # 3: an arc
    # 4: a rounded slot: two straight sides, two half circles as bulges
    msp.add_lwpolyline([(60, 70, 0, 0, 0), (100, 70, 0, 0, 1), (100, 90, 0, 0, 0), (60, 90, 0, 0, 1)],
                       format="xyseb", close=True, dxfattribs=cut)  # fmt: skip
    msp.add_spline(
        [(140, 60), (150, 90), (170, 60), (190, 90)], dxfattribs={"layer": "ENGRAVE"}
    )  # 5: a spline through fit points
    msp.add_text("PART 7", dxfattribs={"layer": "NOTES", "height": 5}).set_placement((0, -40))
    msp.add_text("REV B", dxfattribs={"layer": "NOTES", "height": 5}).set_placement((0, -50))
    msp.add_point((50, -40), dxfattribs={"layer": "NOTES"})
    hatch = msp.add_hatch(color=2, dxfattribs={"layer": "NOTES"})
    hatch.paths.add_polyline_path([(120, -50), (130, -50), (130, -40)], is_closed=True)
    doc.saveas(HERE / "entities.dxf")


def strays() -> None:
    """A 100 × 60 mm plate with a 10 mm hole and two drafting leftovers: a 0.5 mm line and a
    0.2 mm arc (inches in the header: $INSUNITS 1, so the geometry is in inches)."""
    doc = ezdxf.new("R2010", units=1)
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (100 / 25.4, 0), (100 / 25.4, 60 / 25.4), (0, 60 / 25.4)],
                       close=True)  # fmt: skip
    msp.add_circle((50 / 25.4, 30 / 25.4), 5 / 25.4)
    msp.add_line((120 / 25.4, 0), (120.5 / 25.4, 0))
    msp.add_arc((120 / 25.4, 30 / 25.4), 0.1 / 25.4, 0, 114.6)
    doc.saveas(HERE / "strays.dxf")


def block() -> None:
    """A block of a 20 mm square, inserted twice: once as drawn, once rotated by 30° and scaled
    by 2 × 0.5 (the square becomes a parallelogram 40 × 10 before the rotation)."""
    doc = ezdxf.new("R2010", units=4)
    blk = doc.blocks.new("SQ")
    blk.add_lwpolyline([(0, 0), (20, 0), (20, 20), (0, 20)], close=True)
    msp = doc.modelspace()
    msp.add_blockref("SQ", (0, 0))
    msp.add_blockref("SQ", (60, 0), dxfattribs={"rotation": 30, "xscale": 2, "yscale": 0.5})
    doc.saveas(HERE / "block.dxf")


def hidden() -> None:
    """What CAD neither shows nor plots, beside what it does: a line on a layer that is off, a
    circle on a frozen layer, an invisible circle on CUT, and two blocks. HOLE (a circle on
    layer "0" and a square on its own layer MARK) is placed on CUT, whose circle is drawn on
    CUT, and on the off layer CONSTR, whose circle hides with it while its square shows; a
    block placed on the frozen layer hides whole."""
    doc = ezdxf.new("R2010", units=4)
    doc.layers.add("CUT")
    doc.layers.add("MARK")
    doc.layers.add("CONSTR").off()
    doc.layers.add("FROZEN").freeze()
    blk = doc.blocks.new("HOLE")
    blk.add_circle((0, 0), 5, dxfattribs={"layer": "0"})
    blk.add_lwpolyline([(-2, -2), (2, -2), (2, 2), (-2, 2)], close=True,
                       dxfattribs={"layer": "MARK"})  # fmt: skip
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (100, 0), (100, 60), (0, 60)], close=True,
                       dxfattribs={"layer": "CUT"})  # fmt: skip
    msp.add_line((0, -20), (100, -20), dxfattribs={"layer": "CONSTR"})
    msp.add_circle((50, 30), 10, dxfattribs={"layer": "FROZEN"})
    msp.add_circle((80, 30), 6, dxfattribs={"layer": "CUT", "invisible": 1})
    msp.add_blockref("HOLE", (20, 30), dxfattribs={"layer": "CUT"})
    msp.add_blockref("HOLE", (50, 45), dxfattribs={"layer": "CONSTR"})
    msp.add_blockref("HOLE", (80, 45), dxfattribs={"layer": "FROZEN"})
    doc.saveas(HERE / "hidden.dxf")


if __name__ == "__main__":
    entities()
    strays()
    block()
    hidden()
