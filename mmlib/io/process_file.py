"""The process file (``--process FILE.toml``): each layer's speed, power, passes, order, kerf and
lead-in/out (docs/drawings.md, "The process file"; the keys are
:data:`mmlib.stages.layers.LAYER_KEYS`).

    [default]            # every layer, key by key, unless its own table sets the key
    speed_mm_s = 300

    [layer."CUT"]        # a DXF layer by its name
    kerf_mm = 0.2
    lead_in_mm = 2
    priority = 1         # after the engraving

    [layer."#ff0000"]    # an SVG stroke colour, #rrggbb
    speed_mm_s = 500
    power = 0.4
    passes = 2

    [layer."HIDDEN"]
    enabled = false

``[default]`` cascades key by key: ``CUT`` above is marked at 300 mm/s with its own kerf and
lead-in, and a layer the file does not name has the default's settings. A layer table must name
a layer of the drawing, by name or by the one name that differs from it only in case
(:meth:`ProcessFile.matched` refuses a name the drawing has not): a misspelt name would
otherwise go unused.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mmlib.errors import UserInputError
from mmlib.stages.layers import Layer, LayerError, LayerProcess, job_layers, layer_names


class ProcessFileError(UserInputError):
    """A process file that cannot be used; the message names the file, the layer and the key."""


@dataclass(frozen=True)
class ProcessFile:
    """What a process file sets: the process of the layers it names and of every other one."""

    layers: tuple[Layer, ...] = ()  # each with [default]'s settings under its own
    default: LayerProcess = field(default_factory=LayerProcess)
    label: str = "process file"  # the file's name, for messages

    def for_contours(self, contours) -> tuple[Layer, ...]:
        """The job's layers (each one the contours use, in file order) with these processes;
        ProcessFileError when a layer table names a layer the contours do not use."""
        return job_layers(contours, self.matched(layer_names(contours)), self.default)

    def matched(self, names: Sequence[str]) -> tuple[Layer, ...]:
        """The layer tables on the drawing's layers ``names``: by name, else by the one name
        that differs only in case (CAD's layer names and SVG's #rrggbb colours ignore case);
        ProcessFileError, in one line, naming the tables that match none and listing the
        drawing's layers (a misspelt name would otherwise go unused)."""
        by_fold: dict[str, list[str]] = {}
        for n in names:
            by_fold.setdefault(n.casefold(), []).append(n)
        out, unknown = [], []
        for x in self.layers:
            near = by_fold.get(x.name.casefold(), [])
            if x.name in names:
                out.append(x)
            elif len(near) == 1:
                out.append(dataclasses.replace(x, name=near[0]))
            else:
                unknown.append(x.name)
        if unknown:
            raise ProcessFileError(_unknown_layers(self.label, unknown, names))
        return tuple(out)


def parse_process(text: str, label: str = "process file") -> ProcessFile:
    """A process file from its TOML text; ProcessFileError names ``label`` and what is wrong."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ProcessFileError(f"{label}: not valid TOML: {e}") from None
    unknown = [k for k in data if k not in ("default", "layer")]
    if unknown:
        raise ProcessFileError(
            f'{label}: unknown table {unknown[0]!r}: use [default] and [layer."NAME"]'
        )
    base = _table(data, "default", label)
    try:
        default = LayerProcess.from_dict(base, f"{label}: [default]")
        layers = tuple(
            Layer(str(name), LayerProcess.from_dict({**base, **_table(tbl, None, label, name)},
                                                    f'{label}: [layer."{name}"]'))
            for name, tbl in _table(data, "layer", label).items()
        )  # fmt: skip
    except LayerError as e:
        raise ProcessFileError(str(e)) from None
    return ProcessFile(layers, default, label)


def _unknown_layers(label: str, unknown: Sequence[str], names: Sequence[str]) -> str:
    tables = ", ".join(f'[layer."{n}"]' for n in unknown)
    which = "names no layer" if len(unknown) == 1 else "name no layers"
    have = ", ".join(repr(n) for n in names) if names else "none"
    return f"{label}: {tables} {which} of the drawing (its layers: {have})"


def _table(data: Any, key: str | None, label: str, name: str = "") -> dict:
    v = data.get(key, {}) if key is not None else data
    if not isinstance(v, dict):
        where = f'[layer."{name}"]' if key is None else key
        raise ProcessFileError(f"{label}: {where} must be a table of settings")
    return v


def read_process(path: str | Path) -> ProcessFile:
    """A process file read from ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProcessFileError(f"process file not found: {p}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ProcessFileError(
            f"{p.name}: cannot be read as UTF-8 text ({type(e).__name__})"
        ) from None
    return parse_process(text, p.name)


def process_text(layers: tuple[Layer, ...]) -> str:
    """TOML text that :func:`parse_process` reads back to these layers' processes."""
    out = []
    for layer in layers:
        out.append(f"[layer.{_quoted(layer.name)}]")
        for key, v in layer.process.to_dict().items():
            out.append(f"{key} = {_value(v)}")
        out.append("")
    return "\n".join(out)


def _quoted(name: str) -> str:
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


__all__ = ["ProcessFile", "ProcessFileError", "parse_process", "process_text", "read_process"]
