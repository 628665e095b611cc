"""Number fields that hold what people type: a text input per number.

viser's number input (Mantine's NumberInput) parses the text on every keystroke and drops what it
cannot parse yet: "1.5e5" typed key by key shows and sends 1.55, "2.5e-1" becomes −2.51, "1e9"
becomes 19 and letters blank the field (measured in headless Chromium). A :class:`NumberField` is
a text input instead: the browser keeps exactly what was typed (scientific notation, a leading
minus, a paste) and the server reads it with :func:`parse_number` once the field is complete
(:mod:`mmdesigner.settle`: after a pause, never a prefix on the way). Its handle-like surface
(``value``, ``disabled``, ``visible``, ``on_update``) is what the panels used of a number input:
``value`` reads the parsed number (ValueError naming the text when it is not one) and writing it
shows the number in the field.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

from mmlib.errors import UserInputError

NUMBER_HINT = "a number: 0.25, 2.5e-1, -3, 1.5e5; applied once you stop typing"
# digits in groups of three after a comma and nothing else: a thousands separator as much as a
# decimal comma, and reading one as the other changes a limit a thousandfold
_GROUPED = re.compile(r"^[+-]?\d{1,3}(,\d{3})+$")


def parse_number(text: str, what: str = "the value") -> float:
    """The finite number ``text`` holds (spaces, a leading "+", "," as the decimal point or
    "−" as the minus sign allowed; "2,000", which could be two thousand, refused), or
    ValueError naming ``what`` and the text."""
    t = text.strip().replace("−", "-").replace("_", "")
    if not t:
        raise UserInputError(f"{what}: the field is empty (type a number)")
    if _GROUPED.match(t):  # "2,000": two thousand written with a separator, or 2.0?
        whole = t.replace(",", "")
        if t.count(",") > 1:
            raise UserInputError(f"{what}: type {t!r} without separators: {whole}")
        dec = format_number(float(t.replace(",", ".")))
        raise UserInputError(
            f"{what}: {t!r} could be {whole} or {dec} (a comma is read as the decimal point): "
            f"type {whole} or {dec}"
        )
    if t.lower() in ("none", "off", "inf"):  # the command line's words for a lifted limit
        raise UserInputError(
            f"{what}: {t!r} is not a number here: a value that can be lifted has a “No …” box "
            "under its field, which lifts it"
        )
    t = t.replace(",", ".")
    try:
        v = float(t)
    except ValueError:
        raise UserInputError(
            f"{what}: {text.strip()!r} is not a number (type e.g. 0.25, 2.5e-1 or 1.5e5)"
        ) from None
    if not math.isfinite(v):
        raise UserInputError(f"{what}: {text.strip()!r} is not a finite number")
    return v


def format_number(v: float) -> str:
    """A number as the field shows it: short ("0.53", "150000", "1e-06"), exact to 12 digits."""
    v = float(v)
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.12g}"


class NumberField:
    """One number, typed as text (see the module docstring)."""

    def __init__(
        self, gui: Any, label: str, value: float, *, hint: str | None = None, disabled=False
    ) -> None:
        self.label = label
        self.what = label
        self._h = gui.add_text(
            label,
            format_number(value),
            hint=f"{hint} ({NUMBER_HINT})" if hint else NUMBER_HINT,
            disabled=disabled,
        )

    @property
    def text(self) -> str:
        return str(self._h.value)

    @property
    def value(self) -> float:
        return parse_number(self.text, self.what)

    @value.setter
    def value(self, v: float) -> None:
        self._h.value = format_number(v)

    @property
    def disabled(self) -> bool:
        return bool(self._h.disabled)

    @disabled.setter
    def disabled(self, off: bool) -> None:
        self._h.disabled = off

    @property
    def visible(self) -> bool:
        return bool(self._h.visible)

    @visible.setter
    def visible(self, on: bool) -> None:
        self._h.visible = on

    def on_update(self, cb: Callable[[Any], None]) -> Any:
        return self._h.on_update(cb)

    def remove(self) -> None:
        self._h.remove()


class PairField:
    """Two numbers (a per-joint pair, an x, y offset) as two text fields "label · a" and
    "label · b"; ``value`` is the pair."""

    def __init__(
        self,
        gui: Any,
        label: str,
        value: tuple[float, float],
        *,
        names: tuple[str, str] = ("joint 1", "joint 2"),
        hint: str | None = None,
    ) -> None:
        self.fields = tuple(
            NumberField(gui, f"{label} · {n}", v, hint=hint)
            for n, v in zip(names, value, strict=True)
        )

    @property
    def value(self) -> tuple[float, float]:
        a, b = self.fields
        return (a.value, b.value)

    @value.setter
    def value(self, v: tuple[float, float]) -> None:
        for f, x in zip(self.fields, v, strict=True):
            f.value = x

    @property
    def disabled(self) -> bool:
        return self.fields[0].disabled

    @disabled.setter
    def disabled(self, off: bool) -> None:
        for f in self.fields:
            f.disabled = off

    @property
    def visible(self) -> bool:
        return self.fields[0].visible

    @visible.setter
    def visible(self, on: bool) -> None:
        for f in self.fields:
            f.visible = on

    def on_update(self, cb: Callable[[Any], None]) -> None:
        for f in self.fields:
            f.on_update(cb)


def is_typed(handle: Any) -> bool:
    """True for the fields people type into (applied once quiet, see mmdesigner.settle)."""
    return isinstance(handle, NumberField | PairField)
