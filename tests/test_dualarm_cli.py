"""``mmlib dualarm`` through its add_arguments/run pair, with our own parser."""

import argparse
import csv
import json

import pytest

from mmlib.dualarm import cli
from mmlib.dualarm.simulate import CSV_COLUMNS, SUMMARY_KEYS


def _parser():
    p = argparse.ArgumentParser(prog="mmlib dualarm")
    cli.add_arguments(p)
    return p


def test_cli_round_trip(tmp_path):
    out, summ = tmp_path / "dual.csv", tmp_path / "dual.json"
    args = _parser().parse_args(
        [
            "--mass",
            "8",
            "--stiffness",
            "8e4",
            "--control",
            "master-slave",
            "--out",
            str(out),
            "--summary",
            str(summ),
        ]
    )
    assert cli.run(args) == 0
    s = json.loads(summ.read_text())
    assert tuple(s) == SUMMARY_KEYS
    assert s["control"] == "master-slave" and s["mass_kg"] == 8.0 and s["stiffness_N_m"] == 8e4
    with out.open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 402
    rel = max(float(r[CSV_COLUMNS.index("rel_err_mm")]) for r in rows[1:])
    assert rel == pytest.approx(s["max_rel_err_mm"], rel=1e-6)


def test_cli_prints_summary_without_files(capsys):
    assert cli.run(_parser().parse_args(["--vmax", "0.06"])) == 0
    assert tuple(json.loads(capsys.readouterr().out)) == SUMMARY_KEYS


@pytest.mark.parametrize(
    "argv, word",
    [(["--mass", "-2"], "--mass"), (["--stiffness", "0"], "--stiffness"),
     (["--control", "both"], "--control"),
     (["--period", "inf"], "--period"), (["--model-error", "1.2"], "--model-error"),
     (["--arm-a-set", "lee"], "--arm-a-set"), (["--vmax", "0.001"], "vmax"), (["--ks", "nan"], "--ks")],
)  # fmt: skip
def test_cli_bad_input_is_one_line_value_error(argv, word):
    with pytest.raises(ValueError) as exc:
        cli.run(_parser().parse_args(argv))
    assert word in str(exc.value) and "\n" not in str(exc.value)
