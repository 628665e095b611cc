"""Command-line flags made from the design schema (:data:`mmlib.design.PARAMS`): one flag per
parameter, its help, unit and check from the schema, never a default or a range of its own.

Flags that are not given leave the parameter as the design has it (the defaults for a new
design, the file's values for ``--design``), so ``argparse`` keeps no defaults here.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterable
from enum import StrEnum
from typing import Any

from mmlib.design import DRAWING_SPECS, PARAMS, PLACEMENT_SPECS, DrawingOptions, Params, Placement
from mmlib.schema import ParamError, Spec

_METAVARS = {
    "m/s": "M_PER_S", "mm": "MM", "m": "M", "ms": "MS", "µs": "US", "s": "S", "deg": "DEG", "N·m": "NM",
    "kg": "KG", "N/m": "N_PER_M", "%": "PCT", "1/s": "PER_S", "1/s²": "PER_S2",
}  # fmt: skip


def _flag_unit(spec: Spec, old: bool = False) -> tuple[str, float]:
    """The unit a flag is typed in and its scale (typed = stored × scale)."""
    if old:
        return (
            spec.old_flag_unit if spec.old_flag_unit is not None else spec.unit
        ), spec.old_flag_scale
    return (spec.flag_unit if spec.flag_unit is not None else spec.unit), spec.flag_scale


def _metavar(spec: Spec, old: bool = False) -> str:
    unit, _ = _flag_unit(spec, old)
    base = _METAVARS.get(unit, "X")
    if spec.kind is tuple:
        base = f"{base}1,{base}2" if base != "MM" else "X,Y"
    return f"{base}|{spec.none}" if spec.none else base


def _number(text: str, spec: Spec, old: bool = False) -> float:
    unit, scale = _flag_unit(spec, old)
    try:
        v = float(text)
    except ValueError:
        words = f" or '{spec.none}'" if spec.none else ""
        raise argparse.ArgumentTypeError(
            f"{spec.title} must be a number{' of ' + unit if unit else ''}{words}, got {text!r}"
        ) from None
    return v / scale if math.isfinite(v) else v


def _none_words(spec: Spec) -> set[str]:
    """What unsets a parameter on the command line: its word, 'none' and 'off' ('inf' too for a
    cap, which it lifts)."""
    words = {spec.none or "none", "none", "off"}
    return words | {"inf"} if spec.none == "none" else words


def _parser(spec: Spec, old: bool = False):
    """The argparse ``type`` of a flag: text → the stored value, checked by the schema."""

    def parse(text: str) -> Any:
        t = text.strip()
        if spec.none and t.lower() in _none_words(spec):
            return None
        if spec.kind is tuple:
            cells = [c for c in t.replace(";", ",").split(",")]
            if len(cells) != 2:
                raise argparse.ArgumentTypeError(
                    f"{spec.title} must be two numbers separated by a comma, got {text!r}"
                )
            if spec.none and any(c.strip().lower() in _none_words(spec) for c in cells):
                raise argparse.ArgumentTypeError(
                    f"{spec.title}: '{spec.none}' is for both joints at once "
                    f"({spec.flag} {spec.none}), not one of them; got {text!r}"
                )
            value: Any = tuple(_number(c, spec, old) for c in cells)
        else:
            value = _number(t, spec, old)
        try:
            return spec.check(value)
        except ParamError as e:
            raise argparse.ArgumentTypeError(_flag_units(str(e), spec, old, t)) from None

    parse.__name__ = spec.name  # argparse names the type in some of its messages
    return parse


def _flag_units(message: str, spec: Spec, old: bool, typed: str) -> str:
    """A schema message in the flag's units when they are not the ones people read."""
    unit, scale = _flag_unit(spec, old)
    if unit == spec.shown_unit or " must lie in " not in message:
        return message
    head = message.split(" must lie in ")[0]
    return f"{head} must lie in {spec.range_text(scale, unit)}, got {typed}"


class _Deprecated(argparse.Action):
    """A flag kept for one release after another replaced it: it still sets the parameter, and
    says on stderr which flag to use instead."""

    def __init__(self, *args: Any, new: str, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        sys.stderr.write(
            f"mmlib: note: {option_string} is deprecated and will be removed in the next "
            f"release; use {self.new}\n"
        )
        setattr(namespace, self.dest, values)


def _bool_help(spec: Spec, negative: bool) -> str:
    """A switch's help with its default said as the flag's own state: "--no-split" on a design
    that splits by default reads "(default: this flag off)"; a bare "(default: true)" after it
    read as if the flag were on."""
    if not isinstance(spec.default, bool):
        return _help(spec, spec.default)
    used = spec.default is not negative  # the flag's effect is what the design does by default
    return f"{spec.help} (default: this flag {'on' if used else 'off'})".replace("%", "%%")


def _help(spec: Spec, default: Any) -> str:
    shown = spec.shown(default) if not hasattr(default, "path") else "the robot file's"
    if spec.flag_unit is not None and spec.flag_unit != spec.shown_unit and default is not None:
        shown = f"{default * spec.flag_scale:g} {spec.flag_unit}"
    return f"{spec.help} (default: {shown})".replace("%", "%%")


def add_flag(p: argparse.ArgumentParser, spec: Spec) -> None:
    """One flag for ``spec`` (dest: the parameter's name; absent when not given)."""
    assert spec.flag is not None
    kw: dict[str, Any] = dict(dest=spec.name, default=argparse.SUPPRESS)
    if spec.kind is bool:
        negative = spec.flag.startswith("--no-")
        p.add_argument(spec.flag, action="store_const", const=not negative,
                       help=_bool_help(spec, negative), **kw)  # fmt: skip
        return
    if isinstance(spec.kind, type) and issubclass(spec.kind, StrEnum):
        p.add_argument(spec.flag, choices=spec.choices, help=_help(spec, spec.default), **kw)
        return
    p.add_argument(
        spec.flag, type=_parser(spec), metavar=_metavar(spec), help=_help(spec, spec.default), **kw
    )
    if spec.old_flag is not None:
        new = f"{spec.flag} {_metavar(spec)}"
        p.add_argument(spec.old_flag, type=_parser(spec, old=True), metavar=_metavar(spec, True),
                       action=_Deprecated, new=new, help=f"deprecated: use {new}", **kw)  # fmt: skip


def add_param_flags(p: argparse.ArgumentParser, names: Iterable[str] | None = None) -> None:
    """Flags for the design parameters (all of them, or ``names``), in a group of their own."""
    g = p.add_argument_group("design parameters (the defaults of a new design)")
    wanted = None if names is None else set(names)
    for spec in PARAMS:
        if spec.flag and (wanted is None or spec.name in wanted):
            add_flag(g, spec)  # type: ignore[arg-type]


def add_placement_flags(p: argparse.ArgumentParser) -> None:
    """``--offset-mm X,Y``, ``--rotate-deg A``, ``--scale F``: the designer's placement fields."""
    g = p.add_argument_group("placement of a drawing (SVG/DXF) in the arm's base frame")
    for spec in PLACEMENT_SPECS:
        add_flag(g, spec)  # type: ignore[arg-type]


def add_drawing_flags(p: argparse.ArgumentParser) -> None:
    """``--units``, ``--min-length MM``, ``--chord-tol MM``: how a drawing is read."""
    g = p.add_argument_group("reading a drawing (SVG/DXF)")
    for spec in DRAWING_SPECS:
        if isinstance(spec.kind, type) and issubclass(spec.kind, StrEnum) and spec.none:
            g.add_argument(spec.flag, dest=spec.name, default=argparse.SUPPRESS,  # type: ignore[arg-type]
                           choices=(spec.none, *spec.choices), help=_help(spec, spec.default))  # fmt: skip
        else:
            add_flag(g, spec)  # type: ignore[arg-type]


def drawing_from_args(args: argparse.Namespace) -> DrawingOptions | None:
    """How to read the drawing, from the flags given (None when none was)."""
    given = {s.name: getattr(args, s.name) for s in DRAWING_SPECS if hasattr(args, s.name)}
    if not given:
        return None
    if given.get("units") == "file":
        given["units"] = None
    return DrawingOptions(**given)


def params_from_args(args: argparse.Namespace, base: Params) -> Params:
    """``base`` with the parameters given on the command line (DesignError when they clash)."""
    given = {s.name: getattr(args, s.name) for s in PARAMS if hasattr(args, s.name)}
    return base.replace(**given) if given else base


def placement_from_args(args: argparse.Namespace) -> Placement | None:
    """The placement given on the command line, or None when no placement flag was given."""
    given = {s.name: getattr(args, s.name) for s in PLACEMENT_SPECS if hasattr(args, s.name)}
    return Placement(**given) if given else None


__all__ = [
    "add_drawing_flags",
    "add_flag",
    "add_param_flags",
    "add_placement_flags",
    "drawing_from_args",
    "params_from_args",
    "placement_from_args",
]
