"""A drawing's layers and each layer's process (docs/drawings.md, "Layers").

A layer is what a drawing groups its contours by: a DXF layer's name, or an SVG stroke colour
(``#rrggbb``; a contour with no stroke is in layer ``""``). Each contour carries its layer's
name (:attr:`mmlib.stages.contour.Contour.layer`); a job carries one :class:`Layer` for each
name it uses, in the order the drawing first uses them, each with its :class:`LayerProcess`:
the speed and power it is marked at, how many passes, its place in the order, whether it is
marked at all, the kerf offset and the lead-in and lead-out.

:data:`LAYER_KEYS` is the schema of a layer's settings, the one table the process file
(:mod:`mmlib.io.process_file`), the design file and the designer's layer table are made from:
each key with its unit as people type it, its range and its help.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mmlib.errors import UserInputError

NO_LAYER = ""  # the layer of a contour the drawing puts in none (an SVG path without stroke)


class LayerError(UserInputError):
    """A layer setting that cannot be used; the message names the layer and the key."""


@dataclass(frozen=True)
class LayerKey:
    """One setting of a layer: its key in files, the field it sets and how people see it."""

    key: str  # the key in the process file, the design file and the designer's table
    field: str  # LayerProcess's attribute (SI)
    unit: str  # the unit the key is typed in
    scale: float  # typed value = stored value × scale
    lo: float
    hi: float
    kind: type  # float, int or bool
    help: str
    none_ok: bool = False  # may be left unset (None: the design's own value)


LAYER_KEYS: tuple[LayerKey, ...] = (
    LayerKey("speed_mm_s", "speed_m_s", "mm/s", 1e3, 0.0, 1e5, float,
             "the spot's speed while marking this layer (unset: the design's process speed; "
             "the torques may hold a contour lower)", none_ok=True),
    LayerKey("power", "power_rel", "", 1.0, 0.0, 1.0, float,
             "relative laser power at the layer's speed (1: full); it scales with the speed "
             "where the torques hold a contour lower"),
    LayerKey("passes", "passes", "", 1.0, 1, 100, int, "how many times each contour is marked"),
    LayerKey("priority", "priority", "", 1.0, -1000, 1000, int,
             "layers of a lower priority are marked first; within one, the job's order"),
    LayerKey("enabled", "enabled", "", 1.0, 0, 1, bool, "false: the layer is not marked"),
    LayerKey("kerf_mm", "kerf_m", "mm", 1e3, 0.0, 10.0, float,
             "the cut's width: each contour is offset by half of it into the scrap (outward "
             "on a part, inward on a hole)"),
    LayerKey("lead_in_mm", "lead_in_m", "mm", 1e3, 0.0, 50.0, float,
             "a straight run with the laser on from the scrap side into the contour's start"),
    LayerKey("lead_out_mm", "lead_out_m", "mm", 1e3, 0.0, 50.0, float,
             "a straight run with the laser on from the contour's end out into the scrap"),
)  # fmt: skip
_BY_KEY = {k.key: k for k in LAYER_KEYS}


@dataclass(frozen=True)
class LayerProcess:
    """How one layer is marked (SI). The defaults mark a layer as a drawing without layers is."""

    speed_m_s: float | None = None  # None: the design's process speed
    power_rel: float = 1.0
    passes: int = 1
    priority: int = 0  # lower first
    enabled: bool = True
    kerf_m: float = 0.0
    lead_in_m: float = 0.0
    lead_out_m: float = 0.0

    def __post_init__(self) -> None:
        for k in LAYER_KEYS:
            _check(k, getattr(self, k.field))

    def replace(self, **changes: Any) -> LayerProcess:
        return dataclasses.replace(self, **changes)

    @property
    def is_default(self) -> bool:
        return self == LayerProcess()

    def to_dict(self) -> dict[str, Any]:
        """The settings that differ from the defaults, by their file keys and typed units."""
        base = LayerProcess()
        out: dict[str, Any] = {}
        for k in LAYER_KEYS:
            v = getattr(self, k.field)
            if v != getattr(base, k.field):
                out[k.key] = v if k.kind is not float or v is None else v * k.scale
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "layer") -> LayerProcess:
        """Settings from file keys in typed units; LayerError names ``where`` and the key."""
        unknown = [key for key in d if key not in _BY_KEY]
        if unknown:
            raise LayerError(
                f"{where}: unknown key {unknown[0]!r}; the keys are "
                + ", ".join(k.key for k in LAYER_KEYS)
            )
        got: dict[str, Any] = {}
        for key, v in d.items():
            k = _BY_KEY[key]
            try:
                got[k.field] = _typed(k, v)
            except LayerError as e:
                raise LayerError(f"{where}: {e}") from None
        try:
            return cls(**got)
        except LayerError as e:
            raise LayerError(f"{where}: {e}") from None


def _typed(k: LayerKey, v: Any) -> Any:
    """A typed value (file units) as the stored one, or LayerError naming the key."""
    if v is None and k.none_ok:
        return None
    if k.kind is bool:
        if not isinstance(v, bool):
            raise LayerError(f"{k.key} must be true or false, got {v!r}")
        return v
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise LayerError(f"{k.key} must be a number, got {v!r}")
    if k.kind is int:
        if float(v) != int(v):
            raise LayerError(f"{k.key} must be a whole number, got {v!r}")
        return int(v)
    return float(v) / k.scale


def _check(k: LayerKey, v: Any) -> None:
    if v is None:
        if not k.none_ok:
            raise LayerError(f"{k.key} must be set")
        return
    x = float(v) * (k.scale if k.kind is float else 1.0)
    if not (math.isfinite(x) and k.lo <= x <= k.hi):
        unit = f" {k.unit}" if k.unit else ""
        raise LayerError(f"{k.key} must lie in [{k.lo:g}, {k.hi:g}]{unit}, got {x:g}")
    if k.key == "speed_mm_s" and x <= 0:
        raise LayerError(f"{k.key} must be over 0 mm/s, got {x:g}")


@dataclass(frozen=True)
class Layer:
    """A layer of a drawing and its process."""

    name: str  # the DXF layer, or the SVG stroke colour as #rrggbb ("" for none)
    process: LayerProcess = LayerProcess()

    @property
    def shown(self) -> str:
        return self.name if self.name else "(no layer)"


def layer_names(contours: Iterable[Any]) -> tuple[str, ...]:
    """The layers the contours use, in the order they first appear (file order)."""
    seen: dict[str, None] = {}
    for c in contours:
        seen.setdefault(getattr(c, "layer", NO_LAYER), None)
    return tuple(seen)


def job_layers(
    contours: Sequence[Any], given: Iterable[Layer] = (), default: LayerProcess | None = None
) -> tuple[Layer, ...]:
    """One layer for each name the contours use, in file order, with the process ``given`` for
    it (a layer given but unused is dropped; a name not given has ``default``, else the
    default process)."""
    by_name = {layer.name: layer for layer in given}
    fallback = default or LayerProcess()
    return tuple(by_name.get(n, Layer(n, fallback)) for n in layer_names(contours))


def process_of(layers: Iterable[Layer], name: str) -> LayerProcess:
    """The process of layer ``name`` (the defaults when it has none)."""
    return next((layer.process for layer in layers if layer.name == name), LayerProcess())


def process_speed_level(summary: Mapping[str, Any]) -> float | None:
    """The highest speed a summary's contours that take the process speed (their layer sets
    none) are marked at: under the process speed only where eq 17 holds them lower. None when
    every marked contour has its layer's own speed (which is no cap of eq 17's)."""
    v = summary.get("v_const_m_s")
    layers = summary.get("layers")
    if v is None or not layers:  # a one-contour run, or a job without its layers
        return v
    own = {int(c) for x in layers if x.get("speed_mm_s") is not None for c in x["contours"]}
    by = summary.get("v_const_by_contour_m_s") or []
    got = [float(x) for c, x in zip(summary.get("order") or [], by, strict=False)
           if int(c) not in own and x is not None]  # fmt: skip
    return max(got) if got else None


__all__ = [
    "LAYER_KEYS",
    "NO_LAYER",
    "Layer",
    "LayerError",
    "LayerKey",
    "LayerProcess",
    "job_layers",
    "layer_names",
    "process_of",
    "process_speed_level",
]
