"""The paper's Figs. 4-12 from a run's histories (matplotlib, Agg)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

# ---------------------------------------------------------------------------------------------
# figures


def _plt():
    import matplotlib  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    return plt


def figures(h: Mapping[str, np.ndarray], out_dir: str | os.PathLike, title: str = "",
            ref: Mapping[str, np.ndarray] | None = None,
            diag: Mapping[str, Any] | None = None) -> list[Path]:
    """The paper's Figs. 4-12 as PNG files (and fig13_series.png for a diverged run)."""
    plt = _plt()
    out = Path(out_dir)
    t = h["t_days"]
    files: list[Path] = []

    def save(fig, name):
        fig.suptitle(f"{title}" if title else "", fontsize=9)
        p = out / name
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)

    def refplot(ax, key, fn, label="reference"):
        if ref is not None and key in ref and len(ref["t_days"]):
            ax.plot(ref["t_days"], fn(ref[key]), "k--", lw=0.8, label=label)

    # Fig 4: SRP forces
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    for i, c in enumerate("XYZ"):
        ax[0].plot(t, h["srp1_N"][:, i] * 1e6, label=f"F1 {c}")
        ax[1].plot(t, h["srp2_N"][:, i] * 1e6, label=f"F2 {c}")
        ax[2].plot(t, h["srp_diff_N"][:, i] * 1e6, label=f"Fd {c}")
    ax[0].set_ylabel("SRP sat. 1 [uN]")
    ax[1].set_ylabel("SRP sat. 2 [uN]")
    ax[2].set_ylabel("differential (m2 F1 - m1 F2)/m [uN]")
    ax[2].set_xlabel("t [days]")
    for a in ax:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    save(fig, "fig04_srp.png")

    # Fig 5: trajectory of C
    P = h["pos_km"]
    fig = plt.figure(figsize=(10, 8), constrained_layout=True)
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.plot(P[:, 0], P[:, 1], P[:, 2], lw=0.8)
    ax3.scatter([0], [0], [0], c="k", marker="+")
    ax3.set_xlabel("X-X_L2 [km]")
    ax3.set_ylabel("Y [km]")
    ax3.set_zlabel("Z [km]")
    for k, (i, j, lab) in enumerate([(0, 1, "XY"), (0, 2, "XZ"), (1, 2, "YZ")]):
        a = fig.add_subplot(2, 2, k + 2)
        a.plot(P[:, i], P[:, j], lw=0.8)
        a.plot(P[:1, i], P[:1, j], "go", ms=4, label="start")
        a.plot([0], [0], "k+", ms=10, label="L2")
        a.set_xlabel(f"{'XYZ'[i]}{'-X_L2' if i == 0 else ''} [km]")
        a.set_ylabel(f"{'XYZ'[j]} [km]")
        a.set_title(lab, fontsize=8)
        a.grid(alpha=0.3)
        if k == 0:
            a.legend(fontsize=7)
    save(fig, "fig05_trajectory.png")

    def history_fig(name, series, ylabel, ref_key, ref_label="reference"):
        """One panel: SIL histories against days, with the reference's ref_key dashed."""
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        for label, y in series:
            ax.plot(t, y, label=label)
        refplot(ax, ref_key, lambda v: v, ref_label)
        ax.set(xlabel="t [days]", ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        save(fig, name)

    # Figs 6-8: position error, libration angles, separation
    history_fig("fig06_position_error.png", [("SIL", h["pos_err_km"])], "|r_C - r_L2| [km]",
                "pos_err_km")
    history_fig("fig07_libration.png", [("alpha", h["alpha"]), ("beta", h["beta"])], "[rad]",
                "alpha", "reference alpha")
    history_fig("fig08_length.png", [("SIL", h["Ld_m"])], "Ld [m]", "Ld_m")

    # Fig 9: thrust
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    for i, c in enumerate("XYZ"):
        ax.plot(t, h["thrust_N"][:, i] * 1e3, label=f"T_{c}")
    ax.axhline(1.5, color="r", lw=0.6, ls=":")
    ax.axhline(-1.5, color="r", lw=0.6, ls=":", label="+-1.5 mN (paper)")
    ax.set(xlabel="t [days]", ylabel="thrust [mN]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig09_thrust.png")

    # Fig 10: libration control
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    ax[0].plot(t, h["torque_Nm"][:, 0], label="T_alpha")
    ax[0].plot(t, h["torque_Nm"][:, 1], label="T_beta")
    ax[0].set_ylabel("torque [N m]")
    ax[1].plot(t, h["transverse_N"][:, 0] * 1e6, label="T_alpha/(Ld/2)")
    ax[1].plot(t, h["transverse_N"][:, 1] * 1e6, label="T_beta/(Ld/2)")
    ax[1].set_ylabel("transverse force [uN]")
    ax[1].set_xlabel("t [days]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    save(fig, "fig10_libration_control.png")

    # Fig 11: Coulomb force
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.plot(t, h["coulomb_N"] * 1e6, label="applied (plant, true Debye length)")
    ax.set(xlabel="t [days]", ylabel="Coulomb force T_L [uN]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig11_coulomb.png")

    # Fig 12: charge
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.plot(t, h["q1_C"] * 1e6, label="q1")
    ax.set(xlabel="t [days]", ylabel="q1 [uC]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig12_charge.png")

    if diag and diag.get("series"):
        s = diag["series"]
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        ax.semilogy(s["t_days"], s["T1/T0"], ".-", label="||T1||/||T0||")
        ax.semilogy(s["t_days"], s["T2/T0"], ".-", label="||T2||/||T0||")
        ax.set(xlabel="t [days]", ylabel="ratio (spectral norm)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        save(fig, "fig13_series.png")
    return files
