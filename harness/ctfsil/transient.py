"""Transient metrics of a run: the reconfiguration's first hours, where the length overshoots,
the angles peak and the thrust and charge are largest (docs/claims.md §9).

`metrics(h)` is a pure function of a run's histories (ctfsil.report.histories keys: t_days,
pos_err_km, alpha, beta, Ld_m, thrust_N, q1_C). The settling bands are the claims' strict
tolerances (ctfsil.claims.CRITERIA, defined there once); a settling time is the first sample
time from which the error stays inside the band to the end of the run (claims._settle_day),
here in hours from the first sample. Units are in the names.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .claims import CRITERIA, _settle_day

# The window of the first-day peaks: the paper's Figs. 9 and 12 show the thrust and the charge
# largest at the start, and the thrust claim's own window (5 days, docs/claims.md §5) begins
# after "the initial control efforts"; the first day is where those efforts are.
FIRST_DAY_DAYS = 1.0
HOURS_PER_DAY = 24.0

# the keys of `metrics`, in table order (the campaign's metric names and the study's columns)
KEYS = ("Ld_max_m", "Ld_min_m", "Ld_overshoot_m", "Ld_overshoot_pct", "Ld_max_t_h",
        "alpha_peak_rad", "alpha_peak_t_h", "beta_peak_rad", "beta_peak_t_h",
        "alpha_swing_rad", "beta_swing_rad", "settle_pos_h", "settle_angles_h", "settle_length_h",
        "thrust_peak_day1_mN", "charge_peak_day1_uC")


def _nan() -> dict[str, float]:
    return {k: float("nan") for k in KEYS}


def _peak(t_h: np.ndarray, a: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """max |a| over the masked samples and its time (nan, nan: no sample)."""
    if not mask.any():
        return float("nan"), float("nan")
    idx = np.flatnonzero(mask)
    k = idx[int(np.nanargmax(np.abs(a[idx])))] if np.isfinite(a[idx]).any() else idx[0]
    return float(abs(a[k])), float(t_h[k])


def _swing(a: np.ndarray) -> float:
    """The largest |a| after a first changes sign from a[0] (the swing past zero); 0 if it
    never does (nan: no finite start)."""
    if a.size == 0 or not math.isfinite(float(a[0])):
        return float("nan")
    s0 = np.sign(a[0])
    cross = np.flatnonzero(np.sign(a) == -s0) if s0 != 0 else np.zeros(0, dtype=int)
    if cross.size == 0:
        return 0.0
    return float(np.nanmax(np.abs(a[cross[0]:])))


def metrics(h: Mapping[str, np.ndarray], *, target_Ld_m: float = 35.0) -> dict[str, float]:
    """The transient metrics of histories `h` (module doc):

    - Ld_max_m, Ld_min_m: the extremes of Ld during the reconfiguration, from the start to
      the length's settling time (the whole run if it never settles); Ld_max_t_h: when the
      maximum occurs;
    - Ld_overshoot_m: how far Ld passes the target in the direction of the change (an
      expansion passes it upward), 0 if it never does; Ld_overshoot_pct: the same in per cent
      of the commanded change |target - Ld(0)|;
    - alpha_peak_rad, beta_peak_rad: the largest |alpha|, |beta| after the start (the
      samples after the first) and their times *_peak_t_h; alpha_swing_rad, beta_swing_rad:
      the largest |angle| after the angle first changes sign (the overshoot past zero of an
      angle that starts off zero; 0 if it never changes sign);
    - settle_pos_h, settle_angles_h, settle_length_h: the settling times to the claims'
      strict bands (position: max_km, angles: max_rad on max(|alpha|, |beta|), length:
      tol_m), nan when the error does not stay inside its band to the end;
    - thrust_peak_day1_mN (largest axis), charge_peak_day1_uC (|q1|): peaks over the first
      day, FIRST_DAY_DAYS from the first sample."""
    t = np.asarray(h.get("t_days", []), dtype=float).reshape(-1)
    if t.size == 0:
        return _nan()
    t_h = (t - t[0]) * HOURS_PER_DAY
    C = CRITERIA
    Ld = np.asarray(h["Ld_m"], dtype=float).reshape(-1)
    pe = np.asarray(h["pos_err_km"], dtype=float).reshape(-1)
    al = np.asarray(h["alpha"], dtype=float).reshape(-1)
    be = np.asarray(h["beta"], dtype=float).reshape(-1)
    ang = np.maximum(np.abs(al), np.abs(be))
    out = _nan()
    st_L = _settle_day(t_h, np.abs(Ld - target_Ld_m), C["length"]["tol_m"])
    out["settle_length_h"] = st_L
    out["settle_pos_h"] = _settle_day(t_h, pe, C["position"]["max_km"])
    out["settle_angles_h"] = _settle_day(t_h, ang, C["attitude"]["max_rad"])
    # the reconfiguration: up to and including the settling sample
    rec = t_h <= st_L if math.isfinite(st_L) else np.ones(t.size, dtype=bool)
    Lr = Ld[rec]
    if np.isfinite(Lr).any():
        k = int(np.nanargmax(Lr))
        out["Ld_max_m"] = float(Lr[k])
        out["Ld_max_t_h"] = float(t_h[rec][k])
        out["Ld_min_m"] = float(np.nanmin(Lr))
        change = target_Ld_m - float(Ld[0])
        far = out["Ld_max_m"] - target_Ld_m if change >= 0.0 else target_Ld_m - out["Ld_min_m"]
        out["Ld_overshoot_m"] = max(0.0, far)
        out["Ld_overshoot_pct"] = (100.0 * out["Ld_overshoot_m"] / abs(change)
                                   if change != 0.0 else float("nan"))
    after = np.arange(t.size) > 0
    out["alpha_peak_rad"], out["alpha_peak_t_h"] = _peak(t_h, al, after)
    out["beta_peak_rad"], out["beta_peak_t_h"] = _peak(t_h, be, after)
    out["alpha_swing_rad"] = _swing(al)
    out["beta_swing_rad"] = _swing(be)
    day1 = t_h <= FIRST_DAY_DAYS * HOURS_PER_DAY
    T = np.abs(np.asarray(h["thrust_N"], dtype=float).reshape(t.size, -1)).max(axis=1)
    q = np.abs(np.asarray(h["q1_C"], dtype=float).reshape(-1))
    out["thrust_peak_day1_mN"] = float(np.nanmax(T[day1])) * 1e3
    out["charge_peak_day1_uC"] = float(np.nanmax(q[day1])) * 1e6
    return out
