"""Navigation statistics (docs/navigation.md §4): estimation errors, NEES, NIS, innovation
whiteness, gate rejections and resets, from a filter's history and the truth.

The history is a `NavHistory` (one run): the flight filter's nav_t records (`from_records`,
the fields of docs/navigation.md §3.6) or the Python reference's `ctfsil.navfilter.NavResult`
(`from_result`). Every statistic is in the filter's scaled coordinates or in physical units
as its name says; the chi-square bands come from scipy.stats.chi2 (no table).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from . import sensors
from .navfilter import (
    GROUP_M,
    GROUPS,
    NXI,
    STATUS_ACCEPTED,
    STATUS_REJECTED,
    STATUS_UNMATCHED,
    Z_SLICES,
    NavInput,
    NavResult,
    component_units,
)
from .scenario import NX, STATE_NAMES, Scenario

__all__ = ["NavHistory", "from_result", "from_records", "has_nav", "from_log", "transient_end",
           "first_records", "held_commands", "input_from_log", "input_from_history",
           "upper_to_full", "full_to_upper", "chi2_band", "nees", "nees_summary", "nis_summary",
           "autocorr", "whiteness_arrays", "whiteness",
           "error_summary", "gate_summary", "PHYS_UNITS", "INNOV_NAMES", "nav_summary",
           "section", "markdown"]

Array = NDArray[np.float64]

# physical unit of each state component (docs/model.md §1) after multiplying by component_units
PHYS_UNITS = ("m", "m", "m", "rad", "rad", "m", "m/s", "m/s", "m/s", "rad/s", "rad/s", "m/s")


@dataclass
class NavHistory:
    """One run's filter history: tau (K,), xhat (K, 18), p_upper (K, 171) the scaled
    covariance's upper triangle row-major (as nav_t carries it: a 54-day run's full P would
    take 1.2 GB), D (18,), status (K, 3), nis (K, 3; NaN without an update), innov and
    innov_sigma (K, 9; model units, NaN without an update), reject_run (K, 3) consecutive
    rejections, resets (K,)."""

    tau: Array
    xhat: Array
    p_upper: Array
    D: Array
    status: NDArray[np.int64]
    nis: Array
    innov: Array
    innov_sigma: Array
    reject_run: NDArray[np.int64]
    resets: NDArray[np.int64]

    @property
    def P(self) -> Array:
        """The full scaled covariance (K, 18, 18) (for short histories)."""
        return upper_to_full(self.p_upper)

    def P_block(self, start: int, stop: int, n: int = NXI) -> Array:
        """The scaled covariance's leading n x n block of the records start..stop-1."""
        return upper_to_full(self.p_upper[start:stop])[:, :n, :n]

    @property
    def sigma(self) -> Array:
        """1-sigma of each xi component, model units (K, 18)."""
        return np.sqrt(self.p_upper[:, _DIAG]) * self.D


_IU = np.triu_indices(NXI)
_DIAG = np.flatnonzero(_IU[0] == _IU[1])  # the diagonal's positions in the upper triangle
CHUNK = 20000  # records per block when a statistic needs P


def full_to_upper(P: Array) -> Array:
    """(..., 18, 18) -> (..., 171) upper triangles, row-major."""
    return np.asarray(P, float)[..., _IU[0], _IU[1]]


def upper_to_full(p_upper: Array, n: int = NXI) -> Array:
    """(K, n (n + 1) / 2) upper triangles, row-major (docs/navigation.md §3.6) -> (K, n, n)."""
    p_upper = np.asarray(p_upper, float)
    iu = np.triu_indices(n)
    P = np.zeros(p_upper.shape[:-1] + (n, n))
    P[..., iu[0], iu[1]] = p_upper
    P[..., iu[1], iu[0]] = p_upper
    return P


def from_result(r: NavResult, run: int = 0) -> NavHistory:
    """One run of the Python reference (its full P must have been kept: store_cov=True)."""
    if r.P is None:
        raise ValueError("from_result: the NavResult has no covariance (store_cov=False)")
    return NavHistory(tau=r.tau, xhat=r.xhat[run], p_upper=full_to_upper(r.P[run]),
                      D=np.asarray(r.D[:NXI]),
                      status=r.status[run].astype(np.int64), nis=r.nis[run],
                      innov=r.innov[run], innov_sigma=r.innov_sigma[run],
                      reject_run=r.reject_run[run], resets=r.resets[run])


def from_records(rec: Mapping[str, Any], scale: Array | None = None) -> NavHistory:
    """From the flight filter's records as arrays: nav_t (docs/navigation.md §3.6: tau,
    xhat[18], p[171], scale[18], status[3], nis[3], innov[9], innov_sigma[9], reject_run[3],
    resets) or ctfsil.batch.read_nav_history (P instead of p; no scale, counters or resets:
    `scale` gives D, the counters are then zero). Where a group was not updated (status not
    accepted or rejected) its NIS and innovations are set to NaN."""
    status = np.asarray(rec["status"]).astype(np.int64).reshape(-1, 3)
    K = status.shape[0]
    nis = np.asarray(rec["nis"], float).reshape(K, 3).copy()
    innov = np.asarray(rec["innov"], float).reshape(K, 9).copy()
    isd = np.asarray(rec["innov_sigma"], float).reshape(K, 9).copy()
    for g in range(3):
        off = (status[:, g] != STATUS_ACCEPTED) & (status[:, g] != STATUS_REJECTED)
        nis[off, g] = np.nan
        innov[off, Z_SLICES[g]] = np.nan
        isd[off, Z_SLICES[g]] = np.nan
    if "p" in rec:
        pu = np.asarray(rec["p"], float).reshape(K, -1)
    elif "p_upper" in rec:
        pu = np.asarray(rec["p_upper"], float).reshape(K, -1)
    else:
        pu = full_to_upper(np.asarray(rec["P"], float).reshape(K, NXI, NXI))
    if scale is not None:
        D = np.asarray(scale, float)[:NXI]
    else:
        D = np.asarray(rec["scale"], float).reshape(K, NXI)[0]
    rej = (np.asarray(rec["reject_run"]).astype(np.int64).reshape(K, 3) if "reject_run" in rec
           else np.zeros((K, 3), dtype=np.int64))
    resets = (np.asarray(rec["resets"]).astype(np.int64).reshape(K) if "resets" in rec
              else np.zeros(K, dtype=np.int64))
    return NavHistory(tau=np.asarray(rec["tau"], float).reshape(K),
                      xhat=np.asarray(rec["xhat"], float).reshape(K, NXI), p_upper=pu, D=D,
                      status=status, nis=nis, innov=innov, innov_sigma=isd, reject_run=rej,
                      resets=resets)


def has_nav(log: Any) -> bool:
    """The log (ctfsil.logio.LogData) has the flight filter's records (channel CTF_NAV)."""
    nav = getattr(log, "nav", None) or {}
    return bool(len(nav.get("tau", ())))


def from_log(log: Any) -> tuple[NavHistory, Array]:
    """The nav_t records of a SIL log (the first of each state_seq, in order) and the true
    state of each: the truth_t record of the same seq (the state at that step's start)."""
    rec = {k: v for k, v in first_records(log.nav, "state_seq").items() if k != "log_us"}
    seq = np.asarray(rec["state_seq"]).astype(np.int64)
    tseq = np.asarray(log.truth["seq"]).astype(np.int64)
    tu, tfirst = np.unique(tseq, return_index=True)
    pos = np.minimum(np.searchsorted(tu, seq), tu.size - 1)
    if tu.size == 0 or np.any(tu[pos] != seq):
        missing = seq if tu.size == 0 else seq[tu[pos] != seq]
        raise ValueError(f"nav records without a truth record: state_seq {missing[:5]}")
    X = np.asarray(log.truth["x"], float).reshape(-1, NX)[tfirst[pos]]
    return from_records(rec), X


def first_records(d: Mapping[str, Any], seq_key: str) -> dict[str, Array]:
    """The first record of each sequence number (re-sends dropped), in order of arrival."""
    seq = np.asarray(d[seq_key]).astype(np.int64)
    _u, first = np.unique(seq, return_index=True)
    keep = np.sort(first)
    if keep.size == seq.size:  # no repeated seq: the arrays as they are (no copy)
        return {k: np.asarray(v) for k, v in d.items()}
    return {k: np.asarray(v)[keep] for k, v in d.items()}


def held_commands(cmd: Array) -> Array:
    """The filter's input convention (ctfsil.navfilter.NavInput): row k holds the command
    sent at step k - 1, the one held over (tau_{k-1}, tau_k]; row 0 is not used."""
    cmd = np.asarray(cmd, float)
    out = np.zeros_like(cmd)
    out[1:] = cmd[:-1]
    return out


def input_from_log(log: Any, steps: int | None = None) -> NavInput:
    """The Python filter's input from a SIL log: the measurements of the state messages
    (first transmission of each seq) and the commands that answered them (command_t, by
    state_seq), for the steps 0..K-1 that have both."""
    st = first_records(log.state, "seq")
    cm = first_records(log.command, "state_seq")
    K = min(st["seq"].size, cm["state_seq"].size) if steps is None else int(steps)
    if not (np.array_equal(st["seq"][:K], np.arange(K))
            and np.array_equal(cm["state_seq"][:K], np.arange(K))):
        raise ValueError("input_from_log: the log's states or commands are not steps 0..K-1")
    return NavInput(tau=st["tau"][:K], valid=st["valid"][:K], od_tau=st["od_tau"][:K],
                    od=st["od"][:K], range_tau=st["range_tau"][:K],
                    range_eps=st["range_eps"][:K], angles_tau=st["angles_tau"][:K],
                    angles=st["angles"][:K], thrust_N=held_commands(cm["thrust_N"][:K]),
                    torque_Nm=held_commands(cm["torque_Nm"][:K]),
                    q_C=held_commands(cm["q_C"][:K]))


def input_from_history(h: Mapping[str, Any], s: Scenario) -> NavInput:
    """The Python filter's input from a ctf-batch history recorded every step
    (ctfsil.batch.read_history): the measurements the plant delivers for its truth
    (ctfsil.sensors.expected_messages) and the commands of the history."""
    if int(h.get("every", 1)) != 1:
        raise ValueError("input_from_history: the history must hold every step (--every 1)")
    m = sensors.expected_messages(s, h["X"])
    return NavInput(tau=h["tau"], valid=m["valid"], od_tau=m["od_tau"], od=m["od"],
                    range_tau=m["range_tau"], range_eps=m["range_eps"],
                    angles_tau=m["angles_tau"], angles=m["angles"],
                    thrust_N=held_commands(h["thrust_N"]),
                    torque_Nm=held_commands(h["torque_Nm"]), q_C=held_commands(h["q_C"]))


def transient_end(h: NavHistory, od_interval_tau: float) -> tuple[float, str]:
    """The start of the statistics' window (docs/navigation.md §4 "after the transient"): one
    OD interval after the first accepted OD update (the position is then set by two
    products), else the first accepted OD update if the run ends before, else the first 10 %
    of the run without any. Returns tau and the rule that applied, for the report."""
    acc = np.flatnonzero(h.status[:, 0] == STATUS_ACCEPTED)
    if acc.size:
        t1 = float(h.tau[acc[0]])
        if t1 + od_interval_tau <= float(h.tau[-1]):
            return t1 + od_interval_tau, "one OD interval after the first accepted OD update"
        return t1, "the first accepted OD update (the run ends within one OD interval of it)"
    t0, t_end = float(h.tau[0]), float(h.tau[-1])
    return t0 + 0.1 * (t_end - t0), "10 % of the run (no accepted OD update)"


def chi2_band(dof: float, n: int = 1, level: float = 0.95) -> tuple[float, float]:
    """The two-sided `level` interval of the average of n independent chi-square(dof)
    variables (chi-square(dof n) / n)."""
    a = 0.5 * (1.0 - level)
    return float(chi2.ppf(a, dof * n) / n), float(chi2.ppf(1.0 - a, dof * n) / n)


def nees(h: NavHistory, truth: Array) -> Array:
    """NEES_k = e^T P_12^-1 e of the 12 physical states, e = (xhat - truth) / D (scaled)."""
    e = (h.xhat[:, :NX] - np.asarray(truth, float)[:, :NX]) / h.D[:NX]
    out = np.empty(e.shape[0])
    for a in range(0, e.shape[0], CHUNK):  # P in blocks: bounded memory on long runs
        b = min(a + CHUNK, e.shape[0])
        x = np.linalg.solve(h.P_block(a, b, NX), e[a:b, :, None])[..., 0]
        out[a:b] = np.einsum("ki,ki->k", e[a:b], x)
    return out


def nees_summary(values: Array, window: Array, level: float = 0.95) -> dict[str, Any]:
    """The NEES over a window (a boolean mask over the steps): its band, the fraction inside,
    the mean and the median."""
    v = np.asarray(values, float)[np.asarray(window, bool)]
    lo, hi = chi2_band(NX, 1, level)
    inside = (v >= lo) & (v <= hi)
    return {"band": [lo, hi], "level": level, "steps": int(v.size),
            "fraction_inside": float(np.mean(inside)) if v.size else float("nan"),
            "mean": float(np.mean(v)) if v.size else float("nan"),
            "median": float(np.median(v)) if v.size else float("nan"),
            "max": float(np.max(v)) if v.size else float("nan")}


def nis_summary(h: NavHistory, window: Array, level: float = 0.99) -> list[dict[str, Any]]:
    """Per group: the number of updates in the window, the NIS time average and its band
    (chi-square(m N)/N), the fraction of single NIS values inside the chi-square(m) band."""
    w = np.asarray(window, bool)
    out = []
    for g, name in enumerate(GROUPS):
        m = GROUP_M[g]
        v = h.nis[w, g]
        v = v[~np.isnan(v)]
        n = int(v.size)
        lo1, hi1 = chi2_band(m, 1, 0.95)
        row: dict[str, Any] = {"group": name, "m": m, "updates": n}
        if n:
            band = chi2_band(m, n, level)
            row.update(mean=float(np.mean(v)), band=list(band), level=level,
                       mean_inside=bool(band[0] <= np.mean(v) <= band[1]),
                       fraction_inside_95=float(np.mean((v >= lo1) & (v <= hi1))))
        out.append(row)
    return out


INNOV_NAMES = ("x", "y", "z", "x'", "y'", "z'", "eps", "alpha", "beta")


def autocorr(v: Array, lags: int) -> tuple[Array, int]:
    """Sample autocorrelation of a sequence at lags 1..L (NaN entries, steps without an
    update, are dropped first) and the number of samples."""
    v = np.asarray(v, float)
    v = v[~np.isnan(v)]
    n = int(v.size)
    if n <= lags:
        return np.full(lags, np.nan), n
    v = v - v.mean()
    c0 = float(np.dot(v, v))
    return np.array([np.dot(v[:-L], v[L:]) / c0 for L in range(1, lags + 1)]), n


def whiteness_arrays(innov: Array, innov_sigma: Array, window: Array,
                     lags: int = 10) -> list[dict[str, Any]]:
    """Per measured component with at least 10 L updates in the window (range and angles,
    updated every step): the normalised innovations' autocorrelation at lags 1..L, the 95 %
    bound 1.96 / sqrt(N) of a white sequence, and the fraction of lags outside it."""
    w = np.asarray(window, bool)
    out = []
    for j in range(9):
        rho, n = autocorr(innov[w, j] / innov_sigma[w, j], lags)
        if n < 10 * lags:
            continue
        bound = 1.96 / np.sqrt(n)
        out.append({"component": INNOV_NAMES[j], "samples": n, "lags": lags,
                    "rho": [float(x) for x in rho], "bound": float(bound),
                    "fraction_outside": float(np.mean(np.abs(rho) > bound))})
    return out


def whiteness(h: NavHistory, window: Array, lags: int = 10) -> list[dict[str, Any]]:
    """`whiteness_arrays` of a history."""
    return whiteness_arrays(h.innov, h.innov_sigma, window, lags)


def error_summary(h: NavHistory, truth: Array, window: Array, l_m: float,
                  omega: float) -> list[dict[str, Any]]:
    """Per state component: rms and max |estimate - truth| over the window and the filter's
    mean 1-sigma there, in physical units (docs/model.md §1), and the fraction of steps
    inside +-3 sigma."""
    w = np.asarray(window, bool)
    cX, _ca = component_units(l_m, omega)
    e = (h.xhat[:, :NX] - np.asarray(truth, float)[:, :NX])[w]
    s = h.sigma[w, :NX]
    out = []
    for i in range(NX):
        ei = e[:, i]
        out.append({"component": STATE_NAMES[i], "unit": PHYS_UNITS[i],
                    "rms": float(np.sqrt(np.mean(ei * ei)) * cX[i]) if ei.size else float("nan"),
                    "max": float(np.max(np.abs(ei)) * cX[i]) if ei.size else float("nan"),
                    "sigma_mean": float(np.mean(s[:, i]) * cX[i]) if ei.size else float("nan"),
                    "inside_3sigma": float(np.mean(np.abs(ei) <= 3.0 * s[:, i]))
                    if ei.size else float("nan")})
    return out


def gate_summary(h: NavHistory) -> list[dict[str, Any]]:
    """Per group over the whole run: updates accepted, rejected (gate), unmatched (OD without
    its clone), the longest run of consecutive rejections; and the resets."""
    out = []
    for g, name in enumerate(GROUPS):
        st = h.status[:, g]
        out.append({"group": name, "accepted": int(np.sum(st == STATUS_ACCEPTED)),
                    "rejected": int(np.sum(st == STATUS_REJECTED)),
                    "unmatched": int(np.sum(st == STATUS_UNMATCHED)),
                    "max_consecutive_rejections": int(np.max(h.reject_run[:, g]))
                    if h.reject_run.size else 0})
    return out


def nav_summary(h: NavHistory, truth: Array, window: Array, l_m: float, omega: float,
                lags: int = 10) -> dict[str, Any]:
    """Every statistic of the report's navigation section, JSON-ready."""
    ne = nees(h, truth)
    return {"nees": nees_summary(ne, window), "nis": nis_summary(h, window),
            "whiteness": whiteness(h, window, lags),
            "errors": error_summary(h, truth, window, l_m, omega),
            "gates": gate_summary(h), "resets": int(h.resets[-1]) if h.resets.size else 0}


def section(h: NavHistory, truth: Array, l_m: float, omega: float,
            od_interval_tau: float) -> dict[str, Any]:
    """The navigation section's numbers: the window (after the transient, `transient_end`)
    and nav_summary over it."""
    t0, rule = transient_end(h, od_interval_tau)
    window = h.tau >= t0
    out = nav_summary(h, truth, window, l_m, omega)
    out["window"] = {"start_tau": t0, "start_days": t0 / omega / 86400.0,
                     "end_days": float(h.tau[-1]) / omega / 86400.0, "rule": rule,
                     "steps": int(np.sum(window)), "records": int(h.tau.size)}
    return out


def _g(v: Any, nd: int = 4) -> str:
    return "-" if v is None else (f"{v:.{nd}g}" if isinstance(v, float) else str(v))


def markdown(sec: Mapping[str, Any]) -> list[str]:
    """The navigation section of report.md (docs/navigation.md §4)."""
    w = sec["window"]
    ne = sec["nees"]
    L = ["## Navigation (docs/navigation.md §4)", "",
         f"- window: from {w['start_days']:.4g} to {w['end_days']:.4g} days, "
         f"{w['steps']} of {w['records']} filter steps; its start: {w['rule']}",
         f"- NEES of the 12 states: {ne['fraction_inside'] * 100:.1f} % of the window's steps "
         f"inside the chi-square(12) {ne['level'] * 100:.0f} % band "
         f"[{ne['band'][0]:.4g}, {ne['band'][1]:.4g}] (about 95 % for a consistent filter); "
         f"mean {_g(ne['mean'])}, median {_g(ne['median'])}, max {_g(ne['max'])}",
         f"- resets: {sec['resets']}", "",
         "| component | rms error | max error | mean 1-sigma | inside 3 sigma | unit |",
         "|---|---|---|---|---|---|"]
    for e in sec["errors"]:
        L.append(f"| {e['component']} | {_g(e['rms'])} | {_g(e['max'])} | "
                 f"{_g(e['sigma_mean'])} | {e['inside_3sigma'] * 100:.1f} % | {e['unit']} |")
    L += ["", "| group | updates in window | NIS mean | band (99 %) | mean inside | "
          "single NIS inside 95 % |", "|---|---|---|---|---|---|"]
    for r in sec["nis"]:
        if r["updates"]:
            L.append(f"| {r['group']} (m = {r['m']}) | {r['updates']} | {_g(r['mean'])} | "
                     f"[{r['band'][0]:.4g}, {r['band'][1]:.4g}] | "
                     f"{'yes' if r['mean_inside'] else 'no'} | "
                     f"{r['fraction_inside_95'] * 100:.1f} % |")
        else:
            L.append(f"| {r['group']} (m = {r['m']}) | 0 | - | - | - | - |")
    L += ["", "| innovation | samples | largest autocorrelation, lags 1..L | 95 % bound | "
          "lags outside |", "|---|---|---|---|---|"]
    for r in sec["whiteness"]:
        L.append(f"| {r['component']} | {r['samples']} | {max(r['rho'], key=abs):.3g} | "
                 f"{r['bound']:.3g} | {r['fraction_outside'] * 100:.0f} % |")
    L += ["", "| group | accepted | rejected (gate) | unmatched | longest rejection run |",
          "|---|---|---|---|---|"]
    for g in sec["gates"]:
        L.append(f"| {g['group']} | {g['accepted']} | {g['rejected']} | {g['unmatched']} | "
                 f"{g['max_consecutive_rejections']} |")
    figs = sec.get("figures") or []
    if figs:
        L += ["", "Figures: " + ", ".join(f"`{f}`" for f in figs)]
    L.append("")
    return L
