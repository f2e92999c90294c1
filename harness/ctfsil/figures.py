"""The paper's Figs. 4-12 from a run's histories (matplotlib, Agg), and the time axis every
time-history figure of the harness uses (`log_time`).

Time axis: the reconfiguration happens in the first hours and the run lasts 54.6 days, so on a
linear axis in days the transient is a vertical line. Every time history is drawn against the
time since the first sample in hours on a symmetric-log axis: linear from 0 to one sample
step (so t = 0 is on the axis), logarithmic beyond, with ticks labelled in seconds, minutes,
hours and days (docs/claims.md §9)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

# ---------------------------------------------------------------------------------------------
# the time axis

HOURS_PER_DAY = 24.0
# (hours, label) of the time axis' ticks
TIME_TICKS_H: tuple[tuple[float, str], ...] = (
    (1.0 / 360.0, "10 s"), (1.0 / 60.0, "1 min"), (1.0 / 6.0, "10 min"), (1.0, "1 h"),
    (6.0, "6 h"), (24.0, "1 d"), (240.0, "10 d"), (24.0 * 30.0, "30 d"), (24.0 * 100.0, "100 d"))
TIME_LABEL = "t since start [log scale]"


def hours(t_days: Any) -> np.ndarray:
    """Time since the first sample [h] of a series of times [days]."""
    t = np.asarray(t_days, dtype=float).reshape(-1)
    return (t - t[0]) * HOURS_PER_DAY if t.size else t


def log_time(ax: Any, t_h: Any, label: bool = True) -> None:
    """A symmetric-log time axis for x values `t_h` (hours since the first sample, `hours`):
    linear up to the first positive step, logarithmic beyond, ticks of TIME_TICKS_H within the
    data's span."""
    t = np.asarray(t_h, dtype=float).reshape(-1)
    pos = t[np.isfinite(t) & (t > 0)]
    lin = float(np.min(pos)) if pos.size else 1.0 / 360.0
    ax.set_xscale("symlog", linthresh=lin, linscale=0.5)
    top = float(np.max(pos)) if pos.size else 1.0
    ticks = [(0.0, "0")] + [(v, s) for v, s in TIME_TICKS_H if lin <= v <= 1.5 * top]
    ax.set_xticks([v for v, _ in ticks])
    ax.set_xticklabels([s for _, s in ticks])
    ax.set_xlim(0.0, max(top, lin))
    if label:
        ax.set_xlabel(TIME_LABEL)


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
    t0_days = float(np.asarray(h["t_days"], dtype=float).reshape(-1)[0]) if len(h["t_days"]) \
        else 0.0
    t = hours(h["t_days"])  # hours since the first sample, on the log-time axis (log_time)
    files: list[Path] = []

    def save(fig, name):
        fig.suptitle(f"{title}" if title else "", fontsize=9)
        p = out / name
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)

    def refplot(ax, key, fn, label="reference"):
        if ref is not None and key in ref and len(ref["t_days"]):
            tr = (np.asarray(ref["t_days"], dtype=float) - t0_days) * HOURS_PER_DAY
            ax.plot(tr, fn(ref[key]), "k--", lw=0.8, label=label)

    # Fig 4: SRP forces
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    for i, c in enumerate("XYZ"):
        ax[0].plot(t, h["srp1_N"][:, i] * 1e6, label=f"F1 {c}")
        ax[1].plot(t, h["srp2_N"][:, i] * 1e6, label=f"F2 {c}")
        ax[2].plot(t, h["srp_diff_N"][:, i] * 1e6, label=f"Fd {c}")
    ax[0].set_ylabel("SRP sat. 1 [uN]")
    ax[1].set_ylabel("SRP sat. 2 [uN]")
    ax[2].set_ylabel("differential (m2 F1 - m1 F2)/m [uN]")
    for a in ax:
        log_time(a, t, label=a is ax[2])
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

    def history_fig(name, series, ylabel, ref_key, ref_label="reference", hlines=()):
        """One panel: SIL histories on the log-time axis, with the reference's ref_key dashed
        and horizontal lines (value, style, label)."""
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        for label, y in series:
            ax.plot(t, y, label=label)
        refplot(ax, ref_key, lambda v: v, ref_label)
        for v, ls, lab in hlines:
            ax.axhline(v, color="k", lw=0.6, ls=ls, label=lab)
        log_time(ax, t)
        ax.set(ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        save(fig, name)

    # Figs 6-8: position error, libration angles, separation
    history_fig("fig06_position_error.png", [("SIL", h["pos_err_km"])], "|r_C - r_L2| [km]",
                "pos_err_km")
    history_fig("fig07_libration.png", [("alpha", h["alpha"]), ("beta", h["beta"])], "[rad]",
                "alpha", "reference alpha")
    tgt = h.get("target_Ld_m")
    history_fig("fig08_length.png", [("SIL", h["Ld_m"])], "Ld [m]", "Ld_m",
                hlines=((float(tgt), ":", "target"),) if tgt is not None else ())

    # Fig 9: thrust
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    for i, c in enumerate("XYZ"):
        ax.plot(t, h["thrust_N"][:, i] * 1e3, label=f"T_{c}")
    ax.axhline(1.5, color="r", lw=0.6, ls=":")
    ax.axhline(-1.5, color="r", lw=0.6, ls=":", label="+-1.5 mN (paper)")
    log_time(ax, t)
    ax.set(ylabel="thrust [mN]")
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
    for a in ax:
        log_time(a, t, label=a is ax[1])
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    save(fig, "fig10_libration_control.png")

    # Fig 11: Coulomb force
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.plot(t, h["coulomb_N"] * 1e6, label="applied (plant, true Debye length)")
    log_time(ax, t)
    ax.set(ylabel="Coulomb force T_L [uN]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig11_coulomb.png")

    # Fig 12: charge
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.plot(t, h["q1_C"] * 1e6, label="q1")
    log_time(ax, t)
    ax.set(ylabel="q1 [uC]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig12_charge.png")

    if diag and diag.get("series"):
        s = diag["series"]
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        ts = (np.asarray(s["t_days"], dtype=float) - t0_days) * HOURS_PER_DAY
        ax.semilogy(ts, s["T1/T0"], ".-", label="||T1||/||T0||")
        ax.semilogy(ts, s["T2/T0"], ".-", label="||T2||/||T0||")
        log_time(ax, ts)
        ax.set(ylabel="ratio (spectral norm)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        save(fig, "fig13_series.png")
    return files
