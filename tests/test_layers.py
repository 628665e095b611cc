"""Layers and their process: the schema, the process file, the design file's job layers."""

import json

import numpy as np
import pytest

from mmlib.design import Design, Params
from mmlib.io import design_file
from mmlib.io.process_file import ProcessFileError, parse_process, process_text
from mmlib.stages.contour import Contour
from mmlib.stages.layers import LAYER_KEYS, Layer, LayerError, LayerProcess, job_layers

SQUARE = np.array([[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01]])

TEXT = """
[default]
speed_mm_s = 300

[layer."CUT"]
kerf_mm = 0.2
lead_in_mm = 2
priority = 1

[layer."#ff0000"]
speed_mm_s = 500
power = 0.4
passes = 2

[layer."HIDDEN"]
enabled = false
"""


def test_process_file_sets_each_layer_in_si():
    pf = parse_process(TEXT)
    by = {x.name: x.process for x in pf.layers}
    assert by["CUT"].kerf_m == pytest.approx(2e-4)
    assert by["CUT"].lead_in_m == pytest.approx(2e-3)
    assert by["CUT"].priority == 1
    assert by["#ff0000"] == LayerProcess(speed_m_s=0.5, power_rel=0.4, passes=2)
    assert not by["HIDDEN"].enabled
    assert pf.default.speed_m_s == pytest.approx(0.3)


def test_layers_of_a_job_in_file_order_with_the_default_for_others():
    names = ["B", "CUT", "B", "", "#ff0000", "HIDDEN"]
    cs = [Contour(SQUARE + k * 0.02, True, layer=n) for k, n in enumerate(names)]
    got = parse_process(TEXT).for_contours(cs)
    assert [x.name for x in got] == ["B", "CUT", "", "#ff0000", "HIDDEN"]
    assert got[0].process.speed_m_s == pytest.approx(0.3)  # [default]
    assert got[1].process.kerf_m == pytest.approx(2e-4)
    assert job_layers(cs)[0].process == LayerProcess()


@pytest.mark.parametrize(
    "text, words",
    [
        ('[layer."A"]\nspeed = 3', "unknown key 'speed'"),
        ('[layer."A"]\npasses = 1.5', "passes must be a whole number"),
        ('[layer."A"]\npower = 2', "power must lie in [0, 1]"),
        ('[layer."A"]\nspeed_mm_s = 0', "speed_mm_s must be over 0"),
        ('[layer."A"]\nenabled = 1', "enabled must be true or false"),
        ("[layers]\n", "unknown table 'layers'"),
        ("[layer\n", "not valid TOML"),
    ],
)
def test_bad_process_files_name_the_layer_and_key(text, words):
    with pytest.raises(ProcessFileError) as e:
        parse_process(text, "p.toml")
    assert words in str(e.value) and str(e.value).startswith("p.toml")


def test_process_text_reads_back():
    layers = parse_process(TEXT).layers
    assert parse_process(process_text(layers)).layers == layers


def test_layer_process_validates_itself():
    with pytest.raises(LayerError, match="kerf_mm"):
        LayerProcess(kerf_m=0.02)
    assert {k.field for k in LAYER_KEYS} == set(LayerProcess.__dataclass_fields__)


def test_design_file_keeps_layers_and_contour_layers():
    cs = (Contour(SQUARE, True, layer="CUT", source="LWPOLYLINE #2F"),
          Contour(SQUARE + 0.02, True, layer="#ff0000"))  # fmt: skip
    job = Design(contours=cs).with_layer("CUT", LayerProcess(kerf_m=2e-4, passes=3))
    d = design_file.to_dict(job)
    assert d["job"]["layers"] == {"CUT": {"kerf_mm": pytest.approx(0.2), "passes": 3}}
    back = design_file.from_json(json.dumps(d)).job
    assert back is not None and back.layers == job.layers
    assert [c.layer for c in back.contours] == ["CUT", "#ff0000"]
    assert back.contours[0].source == "LWPOLYLINE #2F"
    assert back.process(0).passes == 3 and back.process(1) == LayerProcess()
    assert back.layer_table == (Layer("CUT", job.layers[0].process), Layer("#ff0000"))


def test_design_file_keeps_the_chord_deviation_for_the_drawing_accuracy():
    c = Contour(SQUARE, True, chord_dev_m=3e-6)
    d = design_file.to_dict(Design(c, Params.defaults()))
    back = design_file.from_json(json.dumps(d))
    assert back.contour.chord_dev_m == 3e-6
    d["contour"]["chord_dev_m"] = "x"
    with pytest.raises(design_file.DesignFileError, match="chord_dev_m must be a distance"):
        design_file.from_json(json.dumps(d))


def test_a_layer_table_inherits_the_default_key_by_key():
    got = {x.name: x.process for x in parse_process(TEXT).layers}
    assert got["CUT"].speed_m_s == pytest.approx(0.3)  # [default]'s, under its own kerf
    assert got["CUT"].kerf_m == pytest.approx(2e-4)
    assert got["#ff0000"].speed_m_s == pytest.approx(0.5)  # its own over the default's
    assert got["HIDDEN"].speed_m_s == pytest.approx(0.3) and not got["HIDDEN"].enabled


def test_a_layer_table_that_names_no_layer_of_the_drawing_is_refused():
    cs = [Contour(SQUARE + k * 0.02, True, layer=n) for k, n in enumerate(["IZREZ", "HOLES"])]
    pf = parse_process('[layer."IZRZ"]\nenabled = false\n[layer."HOLES"]\npasses = 2\n', "t.toml")
    with pytest.raises(ProcessFileError) as e:
        pf.for_contours(cs)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith('t.toml: [layer."IZRZ"] names no layer')
    assert "'IZREZ', 'HOLES'" in msg
    # a name that differs only in case is the layer (CAD's layer names ignore case)
    pf = parse_process('[layer."izrez"]\nenabled = false\n', "t.toml")
    got = {x.name: x.process for x in pf.for_contours(cs)}
    assert not got["IZREZ"].enabled and got["HOLES"].enabled
    with pytest.raises(ProcessFileError) as e:
        parse_process(TEXT).for_contours(cs)
    tables = '[layer."CUT"], [layer."#ff0000"], [layer."HIDDEN"] name no layers'
    assert tables in str(e.value)
