"""The schema of parameters: one :class:`Spec` per parameter (name with the SI unit, type, range,
default, label and help in plain words, the units people read and type, the command-line flag).

The design's parameters (:data:`mmlib.design.PARAMS`) and the dual arm's
(:data:`mmlib.dualarm.schema.DUALARM_PARAMS`) are tables of these; the command line's flags, the
designer's fields and the files are made from them, so a default or a range is written once.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, ClassVar

import numpy as np

from mmlib.errors import UserInputError


class ParamError(UserInputError):
    """A parameter value that cannot be used; the message names the parameter and its range."""


@dataclass(frozen=True)
class Spec:
    """One parameter: what it is, its unit and range (SI), and how people see and type it.

    ``old_flag`` is a flag kept for one release after ``flag`` replaced it (in ``old_flag_unit``,
    value = stored × ``old_flag_scale``); using it prints a deprecation note.
    """

    error: ClassVar[type[ParamError]] = ParamError  # what :meth:`check` raises

    name: str  # the field of Params (SI unit in the name) and the key in files and studies
    label: str  # plain words, with the unit shown: "Process speed (m/s)"
    help: str
    kind: type  # float, bool, tuple (a pair of floats) or a StrEnum class
    default: Any  # a literal or FromRobot
    unit: str = ""  # unit of the stored (SI) value
    lo: float | None = None  # range of the stored value (each element for pairs)
    hi: float | None = None
    lo_open: bool = False  # lo itself excluded
    none: str | None = None  # the word for None when the parameter may be unset ("none", "auto")
    typical: Any = None  # where a person setting an unset parameter by hand starts
    shown_unit: str = ""  # the unit people read and type (designer, messages, files of v1)
    shown_scale: float = 1.0  # shown value = stored value × shown_scale
    step: float | None = None  # the designer's step, in shown units
    flag: str | None = None  # the command line's flag; None: no flag
    flag_unit: str | None = None  # the flag's unit when it is not the stored one ("mm")
    flag_scale: float = 1.0  # flag value = stored value × flag_scale
    group: str = "process"
    applies: Callable[[Any], bool] | None = None  # None: always
    words: tuple[str, ...] = ()  # a choice parameter: each choice in plain words, in enum order
    parts: tuple[str, str] = ("joint 1", "joint 2")  # a pair's two values, as messages name them
    old_flag: str | None = None
    old_flag_unit: str | None = None
    old_flag_scale: float = 1.0

    def choice_text(self, value: str) -> str:
        """A choice as the designer lists it: the value files and flags use, then plain words
        ("interp: targets interpolated in each arm period (the paper)")."""
        words = dict(zip(self.choices, self.words, strict=False)).get(value)
        return f"{value}: {words}" if words else value

    def choice_value(self, text: str) -> str:
        """The value of a choice as :meth:`choice_text` lists it (or the value itself)."""
        return text.split(": ", 1)[0]

    @property
    def choices(self) -> tuple[str, ...]:
        return tuple(m.value for m in self.kind) if issubclass(self.kind, StrEnum) else ()

    @property
    def title(self) -> str:
        """The label without its unit, for messages: "process speed"."""
        text = self.label.split(" (")[0]
        return text[0].lower() + text[1:] if text[1:2].islower() else text

    def range_text(self, scale: float | None = None, unit: str | None = None) -> str:
        """'(0, 100] m/s' in the shown units (or the given ones)."""
        k = self.shown_scale if scale is None else scale
        u = self.shown_unit if unit is None else unit
        lo = "−∞" if self.lo is None else f"{self.lo * k:g}"
        hi = "∞" if self.hi is None else f"{self.hi * k:g}"
        return f"{'(' if self.lo_open else '['}{lo}, {hi}]" + (f" {u}" if u else "")

    def shown(self, v: Any) -> str:
        """A stored value as people read it: "0.53 m/s", "1 mm", "(200, 60) N·m", "none"."""
        if v is None:
            return self.none or "none"
        if isinstance(v, bool | StrEnum):
            return str(v).lower() if isinstance(v, bool) else v.value
        u = f" {self.shown_unit}" if self.shown_unit else ""
        if isinstance(v, tuple):
            return "(" + ", ".join(f"{x * self.shown_scale:g}" for x in v) + ")" + u
        return f"{float(v) * self.shown_scale:g}{u}"

    def check(self, v: Any) -> Any:
        """The value in its stored type, or the error naming the parameter and its range."""
        if v is None:
            if self.none is None:
                raise self.error(f"{self.title} must be set (it cannot be {self.none or 'none'})")
            return None
        if self.kind is bool:
            if not isinstance(v, bool | np.bool_):
                raise self.error(f"{self.title} must be true or false, got {_short(v)}")
            return bool(v)
        if issubclass(self.kind, StrEnum):
            try:
                return self.kind(v)
            except ValueError:
                raise self.error(
                    f"{self.title} must be one of {', '.join(self.choices)}, got {_short(v)}"
                ) from None
        if self.kind is tuple:
            if isinstance(v, str) or not hasattr(v, "__len__") or len(v) != 2:
                raise self.error(f"{self.title} must be two numbers, got {_short(v)}")
            # the message names the value, as the designer's field does ("… · joint 2")
            return tuple(self._number(x, f" · {p}") for p, x in zip(self.parts, v, strict=True))
        return self._number(v)

    def _number(self, v: Any, which: str = "") -> float:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise self.error(f"{self.title}{which} must be a number, got {_short(v)}")
        x = float(v)
        low_bad = self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo)
        if not math.isfinite(x) or low_bad or (self.hi is not None and x > self.hi):
            got = _got(x * self.shown_scale, self.range_text()) if math.isfinite(x) else str(x)
            raise self.error(f"{self.title}{which} must lie in {self.range_text()}, got {got}")
        return x


def _got(v: float, range_text: str) -> str:
    """A refused value as short as it reads apart from the range's bounds (1.000000001e9 is
    not "1e+09" beside a bound of 1e+09)."""
    short = f"{v:g}"
    bounds = range_text.strip("([").split("]")[0].split(", ")
    return f"{v:.15g}" if short in bounds else short


def _short(v: Any, limit: int = 40) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 1] + "…"


__all__ = [
    "ParamError",
    "Spec",
]
