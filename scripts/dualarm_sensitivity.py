"""What the dual-arm results of seed 001 depend on: prints the tables quoted in
assets/robots/dualarm_README.md.

1. Which joint saturates first when arm b's drive inertias (armatures) scale with s^n instead of
   our s^5 (the PUMA 760's are unpublished), for both joint-rate sources, at K = 1e5 and 1.5e5.
2. The stiffness limit against the sample period T: the largest K of a grid that stays stable.

python scripts/dualarm_sensitivity.py        (about 1 minute on 2 cores)
"""

from __future__ import annotations

import dataclasses
import itertools
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from mmlib.dualarm import ControllerParams, DualArmParams, load_named_arm, simulate

JOINTS = ("a2", "a3", "b2", "b3")
S2, S3 = 0.650 / 0.4318, 0.600 / 0.4318  # PUMA 760 / 560 link-length ratios (upper arm, forearm)
K_GRID = (2e4, 3e4, 5e4, 7.5e4, 1e5, 1.25e5, 1.5e5, 2e5, 3e5)


def first_saturation(job: tuple[float, str, float]) -> str:
    n, velocity, k = job
    a, b = load_named_arm("corke"), load_named_arm("puma760")
    arm_b = dataclasses.replace(
        b, armature_kgm2=(b.armature_kgm2[0] * S2 ** (n - 5), b.armature_kgm2[1] * S3 ** (n - 5))
    )
    p = DualArmParams(stiffness_N_m=k, controller=ControllerParams(velocity=velocity))
    r = simulate(p, (a, arm_b))
    hits = [
        (r.t[np.argmax(r.saturated[:, j])], JOINTS[j]) for j in range(4) if r.saturated[:, j].any()
    ]
    order = ", ".join(f"{name} {t:.2f} s" for t, name in sorted(hits)) or "none"
    peak_b2 = r.summary["max_abs_tau_Nm"][2]
    return (
        f"s^{n:g}  {velocity:10s}  K={k:.2g}  first at limit: {order}  (|b2| ≤ {peak_b2:.0f} N·m)"
    )


def stable(job: tuple[str, float, float]) -> bool:
    velocity, T, k = job
    p = DualArmParams(stiffness_N_m=k, period_s=T, substeps=max(1, round(T / 1e-3)),
                      controller=ControllerParams(velocity=velocity))  # fmt: skip
    return bool(simulate(p).stable)


def main() -> int:
    with ProcessPoolExecutor(2) as ex:
        print("1. arm b armature ∝ s^n: joints in the order they first reach their limits")
        jobs = list(itertools.product((0, 3, 5, 7), ("measured", "difference"), (1e5, 1.5e5)))
        for line in ex.map(first_saturation, jobs):
            print("  ", line)
        print("\n2. largest stable K (N/m) of", K_GRID, "against T")
        periods = (0.002, 0.005, 0.01)
        jobs2 = list(itertools.product(("measured", "difference"), periods, K_GRID))
        ok = np.array(list(ex.map(stable, jobs2))).reshape(2, len(periods), len(K_GRID))
        for i, v in enumerate(("measured", "difference")):
            for j, T in enumerate(periods):
                good = [k for k, s in zip(K_GRID, ok[i, j], strict=True) if s]
                print(f"   {v:10s} T = {T * 1e3:g} ms: {max(good):.3g}" if good else
                      f"   {v:10s} T = {T * 1e3:g} ms: none stable")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
