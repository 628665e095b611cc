"""Robot parameters of the macro-micro laser robot, loaded from ``assets/robots/*.toml``.

All values in SI units unless the field name says otherwise (the galvo model is in degrees and volts,
as the paper writes it).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ASSETS_DIR = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_ROBOT_FILE = ASSETS_DIR / "robots" / "macro_micro.toml"


def _pair(v: object) -> tuple[float, float]:
    a = [float(x) for x in v]  # type: ignore[union-attr]
    if len(a) != 2:
        raise ValueError(f"expected two values, got {len(a)}")
    return (a[0], a[1])


@dataclass(frozen=True)
class MacroParams:
    """The 2-link macro arm in the horizontal plane (absolute joint angles, seed 000 §5)."""

    l1_m: float = 0.7248
    l2_m: float = 0.6658
    D11_kgm2: float = 2.462
    D12_kgm2: float = 0.147
    D22_kgm2: float = 0.362
    tau_limit_Nm: tuple[float, float] = (200.0, 60.0)
    alpha: float = 0.8
    kp: tuple[float, float] = (8863.2, 1303.2)
    kv: tuple[float, float] = (295.44, 43.44)
    period_s: float = 0.001
    encoder_bits: int = 20
    elbow: int = 1

    def __post_init__(self) -> None:
        if not (self.l1_m > 0 and self.l2_m > 0):
            raise ValueError("link lengths must be positive")
        if not (self.D11_kgm2 > 0 and self.D22_kgm2 > 0):
            raise ValueError("D11 and D22 must be positive")
        if self.D12_kgm2**2 >= self.D11_kgm2 * self.D22_kgm2:
            raise ValueError("inertia matrix is not positive definite: D12^2 >= D11*D22")
        if min(self.tau_limit_Nm) <= 0:
            raise ValueError("torque limits must be positive")
        if not 0 < self.alpha <= 1:
            raise ValueError("alpha must lie in (0, 1]")
        if self.period_s <= 0:
            raise ValueError("macro period must be positive")
        if self.elbow not in (-1, 1):
            raise ValueError("elbow must be +1 or -1")

    @property
    def reach_m(self) -> tuple[float, float]:
        """Inner and outer radius of the workspace of the macro tip."""
        return abs(self.l1_m - self.l2_m), self.l1_m + self.l2_m

    @property
    def tau_limit(self) -> np.ndarray:
        return np.asarray(self.tau_limit_Nm, dtype=float)


@dataclass(frozen=True)
class MicroParams:
    """The 2-mirror galvanometer scanner; servo model a θ̈ + b θ̇ + k θ = g·u (θ in degrees, u in V)."""

    d1_m: float = 0.035
    d2_m: float = 0.035
    inertia: float = 0.000646
    damping: float = 1.61865
    stiffness: float = 1000.0
    gain_deg_per_V: float = 1.457
    voltage_limit_V: float = 10.0
    mirror_limit_deg: float = 10.0
    period_s: float = 0.0001

    def __post_init__(self) -> None:
        if min(self.d1_m, self.d2_m) <= 0:
            raise ValueError("mirror distances must be positive")
        if min(self.inertia, self.damping, self.stiffness) <= 0:
            raise ValueError("galvo model coefficients must be positive")
        if not 0 < self.mirror_limit_deg < 22.5:
            raise ValueError("mirror limit must lie in (0, 22.5) degrees")
        if self.period_s <= 0:
            raise ValueError("micro period must be positive")

    @property
    def input_coeff(self) -> float:
        """Right-hand side coefficient g·k of the model as the paper writes it (1457)."""
        return self.gain_deg_per_V * self.stiffness

    @property
    def field_half_m(self) -> tuple[float, float]:
        """Half-width of the scan field in Xm and Ym (d tan 2θmax)."""
        t = math.tan(2.0 * math.radians(self.mirror_limit_deg))
        return self.d1_m * t, self.d2_m * t

    @property
    def natural_freq_rad_s(self) -> float:
        return math.sqrt(self.stiffness / self.inertia)

    @property
    def damping_ratio(self) -> float:
        return self.damping / (2.0 * math.sqrt(self.stiffness * self.inertia))


@dataclass(frozen=True)
class RobotParams:
    macro: MacroParams = field(default_factory=MacroParams)
    micro: MicroParams = field(default_factory=MicroParams)

    @property
    def oversample(self) -> int:
        """Micro periods per macro period (an integer by construction)."""
        return round(self.macro.period_s / self.micro.period_s)

    def __post_init__(self) -> None:
        n = self.macro.period_s / self.micro.period_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError("the macro period must be a whole multiple of the micro period")

    def replace(self, **changes: object) -> RobotParams:
        """Copy with fields of ``macro`` / ``micro`` changed: ``replace(alpha=0.7, d1_m=0.04)``."""
        mk = {f.name for f in dataclasses.fields(MacroParams)}
        uk = {f.name for f in dataclasses.fields(MicroParams)}
        unknown = set(changes) - mk - uk
        if unknown:
            raise ValueError(f"unknown robot parameter(s): {', '.join(sorted(unknown))}")
        mac = dataclasses.replace(self.macro, **{k: v for k, v in changes.items() if k in mk})
        mic = dataclasses.replace(self.micro, **{k: v for k, v in changes.items() if k in uk})
        return RobotParams(mac, mic)


def _coerce(cls: type, table: dict) -> object:
    kwargs = {}
    names = {f.name: f for f in dataclasses.fields(cls)}
    for k, v in table.items():
        if k not in names:
            raise ValueError(f"unknown key {k!r} in [{cls.__name__}]")
        default = names[k].default
        if isinstance(default, int | float) and (
            isinstance(v, bool) or not isinstance(v, int | float)
        ):
            raise ValueError(f"{k} in [{cls.__name__}] must be a number, got {v!r}")
        kwargs[k] = _pair(v) if isinstance(v, list) else v
    return cls(**kwargs)


def load_robot(path: str | Path = DEFAULT_ROBOT_FILE) -> RobotParams:
    """Load a macro-micro robot description (TOML with ``[macro]`` and ``[micro]`` tables).

    A malformed file or a bad value raises ValueError naming the file and the problem.
    """
    name = Path(path).name
    with open(path, "rb") as f:
        try:
            data = tomllib.load(f)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ValueError(f"robot file {name} is not valid TOML: {e}") from None
    try:
        macro = _coerce(MacroParams, data.get("macro", {}))
        micro = _coerce(MicroParams, data.get("micro", {}))
        return RobotParams(macro, micro)  # type: ignore[arg-type]
    except (TypeError, ValueError, AttributeError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ValueError(f"robot file {name}: {msg}") from None
