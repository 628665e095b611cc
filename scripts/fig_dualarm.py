"""README figures of the dual-arm system (seed 001) into docs/figures/.

python scripts/fig_dualarm.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mmlib.dualarm import DualArmParams, run_grid, simulate

OUT = Path(__file__).resolve().parent.parent / "docs" / "figures"
JOINTS = ("a2", "a3", "b2", "b3")


def fig_timeseries(r, path: Path, title: str) -> None:
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(r.t, r.rel_err_mm, label="relative |X_r − X_rd|")
    ax[0].plot(r.t, r.abs_err_mm, label="absolute |X_o − X_od|")
    ax[0].set_ylabel("error (mm)")
    ax[0].legend()
    ax[1].plot(r.t, r.f_int_N[:, 0], label="y")
    ax[1].plot(r.t, r.f_int_N[:, 1], label="z")
    ax[1].set_ylabel("internal force ½(f_a − f_b) (N)")
    ax[1].legend()
    for i, j in enumerate(JOINTS):
        ax[2].plot(
            r.t,
            r.tau_Nm[:, i] / r.tau_limit_Nm[i],
            label=f"{j} (limit {r.tau_limit_Nm[i]:.0f} N·m)",
        )
    ax[2].axhline(1, color="k", lw=0.5)
    ax[2].axhline(-1, color="k", lw=0.5)
    ax[2].set_ylabel("torque / limit")
    ax[2].set_xlabel("t (s)")
    ax[2].legend(fontsize=8, ncol=2)
    for a in ax[:2]:
        a.axvspan(0.61, 1.34, color="0.9", zorder=0)  # the turn
    s = r.summary
    fig.suptitle(
        f"{title}\nstable={s['stable']}, max rel {s['max_rel_err_mm']:.2f} mm, "
        f"max abs {s['max_abs_err_mm']:.2f} mm, saturated {100 * s['saturated_fraction']:.1f} %"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_b2(r1, r2, path: Path) -> None:
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for r, lab in ((r1, "K = 1e5 N/m"), (r2, "K = 1.5e5 N/m")):
        ax[0].plot(r.t, r.tau_Nm[:, 2], label=lab)
        ax[1].plot(r.t, np.max(np.abs(r.tau_Nm) / r.tau_limit_Nm, axis=1), label=lab)
    ax[0].axhline(r1.tau_limit_Nm[2], color="r", ls="--", label="limit ±2000 N·m")
    ax[0].axhline(-r1.tau_limit_Nm[2], color="r", ls="--")
    ax[0].set_title("arm b joint-2 torque")
    ax[0].set_ylabel("N·m")
    ax[1].axhline(1, color="r", ls="--")
    ax[1].set_title("largest |torque| / limit over the 4 joints")
    for a in ax:
        a.set_xlabel("t (s)")
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_grid(g, path: Path) -> None:
    fig, ax = plt.subplots(1, 4, figsize=(17, 3.8))
    k = g.stiffnesses_N_m / 1e3
    for i, m in enumerate(g.masses_kg):
        c = plt.cm.viridis(i / max(1, len(g.masses_kg) - 1))
        ax[0].plot(k, g.max_rel_err_mm[0, i], "-o", color=c, label=f"coupled {m:g} kg")
        ax[0].plot(k, g.max_rel_err_mm[1, i], "--s", color=c, label=f"master-slave {m:g} kg")
        ax[1].plot(k, g.ratio("max_abs_err_mm")[i], "-o", color=c, label=f"{m:g} kg")
        ax[2].plot(k, g.ratio("max_rel_err_mm")[i], "-o", color=c, label=f"{m:g} kg")
        ax[3].plot(k, g.ratio("tracking_rms_rel_err_mm")[i], "-o", color=c, label=f"{m:g} kg")
    ax[0].set_title("max relative error (mm)")
    ax[1].set_title("absolute error: master-slave / coupled")
    ax[2].set_title("max relative error: master-slave / coupled")
    ax[3].set_title("RMS relative error, t ≥ 0.5 s: master-slave / coupled", fontsize=9)
    for a in ax:
        a.set_xlabel("stiffness K (kN/m)")
    for a in ax[1:]:
        a.axhline(1, color="k", lw=0.5)
    ax[0].legend(fontsize=6, ncol=2)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    r1 = simulate(DualArmParams(stiffness_N_m=1.0e5))
    r2 = simulate(DualArmParams(stiffness_N_m=1.5e5))
    fig_timeseries(r1, OUT / "dualarm_k1e5.png", "coupled, m = 11 kg, K = 1e5 N/m, T = 5 ms")
    fig_timeseries(r2, OUT / "dualarm_k1p5e5.png", "coupled, m = 11 kg, K = 1.5e5 N/m, T = 5 ms")
    fig_b2(r1, r2, OUT / "dualarm_b2_torque.png")
    g = run_grid()
    fig_grid(g, OUT / "dualarm_fig4.png")
    np.set_printoptions(precision=2, suppress=True)
    print("masses", g.masses_kg, "stiffnesses", g.stiffnesses_N_m)
    print("abs ratio ms/coupled\n", g.ratio("max_abs_err_mm"))
    print("rel ratio ms/coupled\n", g.ratio("max_rel_err_mm"))
    print("rms rel ratio ms/coupled\n", g.ratio("rms_rel_err_mm"))
    print("tracking rms rel ratio ms/coupled\n", g.ratio("tracking_rms_rel_err_mm"))
    print("tracking rms rel coupled\n", g.tracking_rms_rel_err_mm[0])
    print("tracking rms rel master-slave\n", g.tracking_rms_rel_err_mm[1])
    print("stable coupled\n", g.stable[0], "\nstable ms\n", g.stable[1])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
