"""Figures of the report's navigation section (docs/navigation.md §4), matplotlib (Agg):

* nav_errors.png: estimate - truth of each of the 12 state components in physical units with
  the filter's +-3 sigma, on a logarithmic time axis (hours since the first filter step) so
  that the acquisition of the first hours and the OD products of the following days can both
  be read;
* nav_consistency.png: NEES with its chi-square(12) 95 % band and the window's start, and
  the NIS of each group with its chi-square(m) 95 % point.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .navfilter import GROUP_M, GROUPS, component_units
from .navstats import PHYS_UNITS, NavHistory, chi2_band, from_log, nees, section
from .scenario import NX, STATE_NAMES, Scenario

__all__ = ["nav_figures", "log_indices", "navigation_section"]

Array = NDArray[np.float64]
MAX_POINTS = 4000  # points per curve: a 54-day run has 472 065 steps


def _plt():
    import matplotlib  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    return plt


def log_indices(n: int, points: int = MAX_POINTS) -> NDArray[np.int64]:
    """Indices 1..n-1 spaced evenly in log (dense at the start, where a log axis needs them),
    every index when there are fewer than `points`."""
    if n <= 1:
        return np.zeros(0, dtype=np.int64)
    if n - 1 <= points:
        return np.arange(1, n, dtype=np.int64)
    return np.unique(np.geomspace(1, n - 1, points).astype(np.int64))


def nav_figures(h: NavHistory, truth: Array, out_dir: str | os.PathLike, *, l_m: float,
                omega: float, window_start_tau: float | None = None,
                title: str = "") -> list[Path]:
    """nav_errors.png and nav_consistency.png in out_dir; returns their paths."""
    plt = _plt()
    out = Path(out_dir)
    K = h.tau.size
    idx = log_indices(K)
    t_h = (h.tau - h.tau[0]) / omega / 3600.0
    cX, _ca = component_units(l_m, omega)
    err = (h.xhat[:, :NX] - np.asarray(truth, float)[:, :NX]) * cX
    sig = h.sigma[:, :NX] * cX
    t_w = None if window_start_tau is None else (window_start_tau - h.tau[0]) / omega / 3600.0
    files: list[Path] = []

    def save(fig, name: str) -> None:
        if title:
            fig.suptitle(title, fontsize=9)
        p = out / name
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)

    fig, axes = plt.subplots(4, 3, figsize=(13, 11), sharex=True)
    for i, ax in enumerate(axes.T.reshape(-1)):  # columns: position-like, then rates
        ax.fill_between(t_h[idx], -3.0 * sig[idx, i], 3.0 * sig[idx, i], color="0.85",
                        label="+-3 sigma")
        ax.plot(t_h[idx], err[idx, i], lw=0.7, color="C0", label="estimate - truth")
        if t_w is not None and t_w > 0:
            ax.axvline(t_w, color="C3", lw=0.7, ls="--", label="window start")
        ax.set_xscale("log")
        ax.set_ylabel(f"{STATE_NAMES[i]} [{PHYS_UNITS[i]}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="both", lw=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("hours since the first filter step (log)", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    save(fig, "nav_errors.png")

    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ne = nees(h, truth)
    lo, hi = chi2_band(NX, 1, 0.95)
    ax = axes[0]
    ax.semilogy(t_h[idx], ne[idx], lw=0.6, color="C0", label="NEES (12 states)")
    ax.axhspan(lo, hi, color="C2", alpha=0.2, label=f"chi-square(12) 95 % [{lo:.3g}, {hi:.3g}]")
    if t_w is not None and t_w > 0:
        ax.axvline(t_w, color="C3", lw=0.7, ls="--", label="window start")
    ax.legend(fontsize=7, loc="upper right")
    for g, name in enumerate(GROUPS):
        ax = axes[1 + g]
        v = h.nis[:, g]
        ok = ~np.isnan(v)
        k = np.flatnonzero(ok)
        if k.size > MAX_POINTS:
            k = k[np.unique(np.geomspace(1, k.size - 1, MAX_POINTS).astype(np.int64))]
        k = k[t_h[k] > 0]
        ax.semilogy(t_h[k], np.maximum(v[k], 1e-6), ".", ms=2, color="C1",
                    label=f"NIS {name} (m = {GROUP_M[g]})")
        ax.axhline(chi2_band(GROUP_M[g], 1, 0.90)[1], color="C2", lw=0.8,
                   label="chi-square(m) 95 % point")
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes:
        ax.set_xscale("log")
        ax.grid(True, which="both", lw=0.3)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("hours since the first filter step (log)", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    save(fig, "nav_consistency.png")
    return files


def navigation_section(log: object, s: Scenario, out_dir: str | os.PathLike,
                       title: str = "") -> dict:
    """The report's navigation section of a SIL run with sensors: the statistics of
    ctfsil.navstats.section over the window after the transient and the two figures
    (their file names under "figures")."""
    h, X = from_log(log)
    sens = s.sensors
    od_interval_tau = (sens.od.interval_s if sens is not None else 86400.0) * s.omega
    sec = section(h, X, s.l_m, s.omega, od_interval_tau)
    figs = nav_figures(h, X, out_dir, l_m=s.l_m, omega=s.omega,
                       window_start_tau=sec["window"]["start_tau"], title=title)
    sec["figures"] = [f.name for f in figs]
    return sec
