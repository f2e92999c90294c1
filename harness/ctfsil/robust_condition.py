"""The paper's robustness condition (Eq. 40) evaluated along a run (docs/control.md §14).

The condition, as reconstructed in docs/control.md §14 (reading A):

    2 rho^2 ||v||^2 + 2 ||Rt B+(X)||^2 g_max(X)^2  <  xi1^2 ||e||^2,   xi1^2 <= lambda_min(Qt)

with e = X - Xr, v the auxiliary control of the design (M[6..17] of the controller,
docs/control.md §1, §4), Rt the paper's R-tilde (R_u = 2 Rt^T Rt, §2), Qt the paper's
Q-tilde and g_max the assumed bound of the disturbance, ||d|| <= g_max. Solved for the bound
it is the largest disturbance norm the weights tolerate at a state,

    g_allow(X)^2 = (xi1^2 ||e||^2 - 2 rho^2 ||v||^2) / (2 ||Rt B+(X)||^2)   (0 if negative),

which is compared, as time series along a run, with the disturbance the plant applies (the
SRP, d = [0; model.srp_generalised], docs/model.md §5) and with the paper's quadratic bound
g_max^2 = (C z)^T sigma (C z) (Eqs. 49-51), z = e (reading used by Eq. 54) or z = X (as
printed in Eq. 50). xi1^2 is taken as lambda_min(Qt), the most the condition allows, with
Qt = Q - rho^2 C^T sigma C (Eq. 54, "folded") or Qt = Q (the printed Q read as Qt,
"printed"). Everything is in the non-dimensional units of docs/model.md §1-§3.

`evaluate(t_days, X, scenario)` works on any run's histories (ctfsil.report.histories of a
SIL log or a ctf-batch history); `python -m ctfsil eq40 SCENARIO` runs the batch closed loop
and writes eq40.json, eq40.md and the figure.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import batch, control, logio, model, report
from .figures import HOURS_PER_DAY, log_time
from .scenario import NX, load_scenario

# The paper's uncertainty bound (Sec. 4): sigma = 10 I6 in g_max^2 = (C X)^T sigma (C X).
SIGMA_PAPER = 10.0
G_READINGS = ("error", "state")  # g_max on e = X - Xr (Eq. 54) or on X (Eq. 50 as printed)
QT_READINGS = ("folded", "printed")  # Qt = Q - rho^2 C^T sigma C (Eq. 54), or Qt = Q
SAMPLES = 1500  # states evaluated along a run: all, or this many log-spaced in time


@dataclass(frozen=True)
class Weights:
    """The weights of the condition for one reading of Qt (docs/control.md §14)."""

    rho: float
    Rt: np.ndarray  # (6,) diagonal of R-tilde: R_u = 2 Rt^T Rt
    sigma: np.ndarray  # (6,) diagonal of sigma
    Q: np.ndarray  # (12,) diagonal of the cost's Q
    Qt: np.ndarray  # (12,) diagonal of Q-tilde
    xi2: float  # lambda_min(Qt), taken as xi1^2
    qtilde: str


def weights(scenario: Any, *, sigma: float = SIGMA_PAPER, qtilde: str = "folded") -> Weights:
    """The condition's weights from the scenario's control.Q, R_u, rho and the paper's sigma."""
    if qtilde not in QT_READINGS:
        raise ValueError(f"qtilde {qtilde!r}: expected one of {QT_READINGS}")
    s = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    Q = np.asarray(s.control.Q, dtype=float).reshape(NX)
    Ru = np.asarray(s.control.R_u, dtype=float).reshape(6)
    rho = float(s.control.rho)
    sig = np.full(6, float(sigma))
    Qt = Q.copy()
    if qtilde == "folded":
        Qt[:6] -= rho * rho * sig
    return Weights(rho=rho, Rt=np.sqrt(Ru / 2.0), sigma=sig, Q=Q, Qt=Qt,
                   xi2=float(np.min(Qt)), qtilde=qtilde)


def rt_bplus_norm(X: np.ndarray, l_m: float, Rt: np.ndarray) -> np.ndarray:
    """||Rt B+(X)||_2 (K,) for states X (K, 12): B+ = [0, D6^-1] with D6^-1 =
    diag(1, 1, 1, Ld^2 cos^2 beta, Ld^2, 1) (docs/control.md §1), so Rt B+ has one entry per
    row and its spectral norm is the largest |Rt_i D6^-1_ii|."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    L2 = (X[:, 5] * l_m) ** 2
    dinv = np.ones((X.shape[0], 6))
    dinv[:, 3] = L2 * np.cos(X[:, 4]) ** 2
    dinv[:, 4] = L2
    return np.max(np.abs(dinv * np.asarray(Rt, dtype=float)[None, :]), axis=1)


def rt_bplus_d_sq(X: np.ndarray, l_m: float, Rt: np.ndarray, d: np.ndarray) -> np.ndarray:
    """||Rt B+(X) d||^2 (K,): row i of B+ d is D6^-1_ii d[6 + i] (docs/control.md §1)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    L2 = (X[:, 5] * l_m) ** 2
    dinv = np.ones((X.shape[0], 6))
    dinv[:, 3] = L2 * np.cos(X[:, 4]) ** 2
    dinv[:, 4] = L2
    y = np.asarray(Rt, dtype=float)[None, :] * dinv * np.atleast_2d(d)[:, 6:]
    return np.sum(y * y, axis=1)


def g_max_sq(X: np.ndarray, Xr: np.ndarray, sigma: np.ndarray, on: str = "error") -> np.ndarray:
    """g_max^2 = (C z)^T sigma (C z) (K,), C = [I6 0], z = X - Xr ("error") or X ("state")."""
    if on not in G_READINGS:
        raise ValueError(f"on {on!r}: expected one of {G_READINGS}")
    X = np.atleast_2d(np.asarray(X, dtype=float))
    z = X - np.asarray(Xr, dtype=float)[None, :] if on == "error" else X
    return np.sum(np.asarray(sigma, dtype=float)[None, :] * z[:, :6] ** 2, axis=1)


def disturbance(p: model.PlantParams, tau: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The disturbance of X' = f + B U + d that the plant applies (K, 12): zero in rows 0..5,
    the generalised SRP forces of docs/model.md §5 in rows 6..11 (zero with SRP off)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    d = np.zeros_like(X)
    if p.srp_enabled:
        d[:, 6:] = model.srp_generalised(p, np.asarray(tau, dtype=float), X)
    return d


def g_allow_sq(en2: np.ndarray, rv2: np.ndarray, nb: np.ndarray, xi2: float) -> np.ndarray:
    """The largest g^2 the condition tolerates: (xi2 ||e||^2 - 2 rho^2 ||v||^2) / (2 nb^2),
    0 where the numerator is not positive (rv2 = rho^2 ||v||^2, nb = ||Rt B+||)."""
    num = xi2 * np.asarray(en2, dtype=float) - 2.0 * np.asarray(rv2, dtype=float)
    return np.where(num > 0.0, num, 0.0) / (2.0 * np.asarray(nb, dtype=float) ** 2)


def sample_indices(t_days: np.ndarray, n: int = SAMPLES) -> np.ndarray:
    """All indices if there are at most n, else about n log-spaced in time since the first
    sample (the first and the last always), unique and sorted."""
    t = np.asarray(t_days, dtype=float).reshape(-1)
    K = t.size
    if K <= n:
        return np.arange(K)
    dt = t - t[0]
    pos = dt[dt > 0]
    grid = np.geomspace(float(pos.min()), float(dt[-1]), n - 1)
    idx = np.searchsorted(dt, grid, side="left")
    return np.unique(np.concatenate([[0], np.clip(idx, 0, K - 1), [K - 1]]))


def _time_fraction(t: np.ndarray, ok: np.ndarray) -> float:
    """Share of the time span [t0, t_end] where ok holds, each sample standing for the
    interval to the next one (the last for none)."""
    if t.size < 2:
        return float(ok[0]) if t.size else float("nan")
    w = np.diff(t)
    return float(np.sum(w * ok[:-1]) / np.sum(w))


def _summary(t_h: np.ndarray, ok: np.ndarray, ratio: np.ndarray) -> dict[str, Any]:
    """Where a condition holds along the samples: time fraction, samples, first failure,
    the least ratio (tolerated / needed, > 1 where it holds) and when."""
    bad = np.flatnonzero(~ok)
    fin = np.isfinite(ratio)
    k = int(np.argmin(np.where(fin, ratio, np.inf))) if fin.any() else None
    j = int(np.argmax(np.where(fin, ratio, -np.inf))) if fin.any() else None
    return {"fraction_of_time": _time_fraction(t_h, ok), "samples_holding": int(ok.sum()),
            "samples": int(ok.size),
            "first_violation_h": float(t_h[bad[0]]) if bad.size else None,
            "last_violation_h": float(t_h[bad[-1]]) if bad.size else None,
            "ratio_min": float(ratio[k]) if k is not None else None,
            "ratio_min_at_h": float(t_h[k]) if k is not None else None,
            "ratio_max": float(ratio[j]) if j is not None else None,
            "ratio_max_at_h": float(t_h[j]) if j is not None else None}


def evaluate(t_days: np.ndarray, X: np.ndarray, scenario: Any, *, samples: int = SAMPLES,
             sigma: float = SIGMA_PAPER,
             controller: control.ReferenceController | None = None) -> dict[str, Any]:
    """Eq. 40 along the states X (K, 12) at times t_days (K,) of a run of `scenario`.

    Returns the series at the sampled states (t_h, ||e||^2, rho^2 ||v||^2, ||Rt B+||,
    ||d||^2, g_max^2 per g reading, g_allow^2 per Qt reading) and, per reading, where the
    condition holds: "srp" (the SRP disturbance itself within g_allow: the condition with
    the tightest valid bound g = ||d||), "paper_<g>" (the paper's g_max within g_allow), and
    "bound_<g>" (the assumption ||d|| <= g_max)."""
    s = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    p = model.PlantParams.from_scenario(s)
    ctrl = controller or control.ReferenceController(s)
    t_days = np.asarray(t_days, dtype=float).reshape(-1)
    X = np.asarray(X, dtype=float).reshape(-1, NX)
    idx = sample_indices(t_days, samples)
    ts, Xs = t_days[idx], X[idx]
    keep = np.all(np.isfinite(Xs), axis=1)
    ts, Xs = ts[keep], Xs[keep]
    t_h = (ts - t_days[0]) * HOURS_PER_DAY
    tau = ts * 86400.0 * p.omega
    Xr = ctrl.Xr
    e = Xs - Xr[None, :]
    en2 = np.sum(e * e, axis=1)
    v = np.array([ctrl.M(float(tk), xk)[control.NU:] for tk, xk in zip(tau, Xs)])
    ws = {q: weights(s, sigma=sigma, qtilde=q) for q in QT_READINGS}
    w0 = ws["folded"]
    rv2 = w0.rho ** 2 * np.sum(v * v, axis=1)
    nb = rt_bplus_norm(Xs, p.l, w0.Rt)
    d = disturbance(p, tau, Xs)
    dn2 = np.sum(d * d, axis=1)
    g2 = {g: g_max_sq(Xs, Xr, w0.sigma, g) for g in G_READINGS}
    series: dict[str, Any] = {"t_h": t_h, "e_sq": en2, "rho2_v_sq": rv2, "rt_bplus": nb,
                              "d_sq": dn2, "d_matched_share": _matched_share(d)}
    series.update({f"g_max_sq_{g}": g2[g] for g in G_READINGS})
    readings: dict[str, Any] = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        for q, w in ws.items():
            ga = g_allow_sq(en2, rv2, nb, w.xi2)
            series[f"g_allow_sq_{q}"] = ga
            r: dict[str, Any] = {"xi2": w.xi2, "Qt_positive_definite": bool(w.xi2 > 0.0),
                                 "srp": _summary(t_h, dn2 < ga, ga / dn2)}
            for g in G_READINGS:
                r[f"paper_{g}"] = _summary(t_h, g2[g] < ga, ga / g2[g])
            readings[q] = r
        bounds = {g: _summary(t_h, dn2 <= g2[g], g2[g] / dn2) for g in G_READINGS}
        # the matched disturbance (docs/control.md §14.5): rho^2 ||v||^2 + 2 ||Rt B+ d||^2 <
        # e^T Q e, no sigma and no xi; the ratio (e^T Q e - rho^2 ||v||^2) / (2 ||Rt B+ d||^2)
        eQe = np.sum(w0.Q[None, :] * e * e, axis=1)
        rbd2 = rt_bplus_d_sq(Xs, p.l, w0.Rt, d)
        series["e_Q_e"] = eQe
        series["rt_bplus_d_sq"] = rbd2
        mnum = eQe - rv2
        matched = _summary(t_h, mnum > 2.0 * rbd2, mnum / (2.0 * rbd2))
    return {"scenario": str(getattr(s, "path", "") or ""), "samples": int(t_h.size),
            "states": int(t_days.size), "t_end_h": float(t_h[-1]) if t_h.size else None,
            "rho": w0.rho, "sigma": float(sigma), "Rt": w0.Rt.tolist(),
            "Qt": {q: w.Qt.tolist() for q, w in ws.items()},
            "readings": readings, "bound": bounds, "matched": matched, "series": series}


def _matched_share(d: np.ndarray) -> np.ndarray:
    """||B B+ d|| / ||d|| (K,): B B+ = diag(0, I6), so the share of d in rows 6..11 (1 for
    the SRP, which acts in the acceleration rows only: all matched)."""
    n = np.linalg.norm(d, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(n > 0, np.linalg.norm(d[:, 6:], axis=1) / n, np.nan)


# ---------------------------------------------------------------------------------------------
# figure and text


def figure(res: Mapping[str, Any], path: str | Path, title: str = "") -> Path:
    """eq40 figure: the disturbance norms against the tolerated bound (top) and the ratio
    tolerated / needed of each reading (bottom), on the log-time axis."""
    import matplotlib  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    s = res["series"]
    t = np.asarray(s["t_h"], dtype=float)
    tiny = 1e-300
    fig, ax = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True, constrained_layout=True)
    ax[0].loglog(t, np.sqrt(np.asarray(s["d_sq"])) + tiny, "k", lw=1.2, label="||d|| (SRP)")
    for g, ls in zip(G_READINGS, ("--", ":")):
        ax[0].plot(t, np.sqrt(np.asarray(s[f"g_max_sq_{g}"])) + tiny, color="C3", ls=ls,
                   lw=1.0, label=f"g_max on {'e' if g == 'error' else 'X'}")
    for q, col in zip(QT_READINGS, ("C0", "C2")):
        ga = np.sqrt(np.asarray(s[f"g_allow_sq_{q}"]))
        ax[0].plot(t, np.where(ga > 0, ga, np.nan), col, lw=1.0,
                   label=f"g_allow (Qt {q}, xi^2 = {res['readings'][q]['xi2']:.3g})")
    ax[0].set_yscale("log")
    ax[0].set_ylabel("non-dimensional disturbance norm")
    ax[0].legend(fontsize=7)
    for q, col in zip(QT_READINGS, ("C0", "C2")):
        ga = np.asarray(s[f"g_allow_sq_{q}"])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.sqrt(ga / np.asarray(s["d_sq"]))
        ax[1].plot(t, np.where(r > 0, r, np.nan), col, lw=1.0,
                   label=f"g_allow / ||d|| (Qt {q})")
        with np.errstate(divide="ignore", invalid="ignore"):
            rg = np.sqrt(ga / np.asarray(s["g_max_sq_error"]))
        ax[1].plot(t, np.where(rg > 0, rg, np.nan), col, lw=0.8, ls="--",
                   label=f"g_allow / g_max(e) (Qt {q})")
    ax[1].axhline(1.0, color="k", lw=0.6, ls=":", label="holds above 1")
    ax[1].set_yscale("log")
    ax[1].set_ylabel("tolerated / needed")
    ax[1].legend(fontsize=7)
    for a in ax:
        log_time(a, t, label=a is ax[1])
        a.grid(alpha=0.3, which="both")
    fig.suptitle(title or "Eq. 40 along the run", fontsize=9)
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _g(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


def markdown(name: str, res: Mapping[str, Any], fig: str | None = None) -> list[str]:
    """Markdown lines: one row per reading (where it holds, first violation, least ratio)."""
    L = [f"### {name}", "",
         f"{res['samples']} of {res['states']} states evaluated (all, or log-spaced in "
         f"time), run "
         f"length {_g(res['t_end_h'])} h; rho = {_g(res['rho'])}, sigma = {_g(res['sigma'])} "
         f"I6, Rt = diag({', '.join(_g(v) for v in res['Rt'])}).", "",
         "Ratio: g_allow^2 over the compared x^2 (the condition holds where it is above 1).",
         "",
         "| Qt | xi^2 = lambda_min(Qt) | compared with g_allow | holds (time share) | "
         "first violation [h] | least ratio | at [h] | largest ratio | at [h] |",
         "|---|---|---|---|---|---|---|---|---|"]
    for q, r in res["readings"].items():
        for key, what in (("srp", "the SRP ‖d‖"), ("paper_error", "g_max on e"),
                          ("paper_state", "g_max on X")):
            c = r[key]
            L.append(f"| {q} | {_g(r['xi2'])} | {what} | {_g(c['fraction_of_time'])} | "
                     f"{_g(c['first_violation_h'])} | {_g(c['ratio_min'])} | "
                     f"{_g(c['ratio_min_at_h'])} | {_g(c['ratio_max'])} | "
                     f"{_g(c['ratio_max_at_h'])} |")
    m = res.get("matched")
    if m:
        L += ["", f"Matched form (docs/control.md §14.5: rho^2 ‖v‖^2 + 2 ‖Rt B+ d‖^2 < "
              f"e^T Q e with the SRP d): holds for a time share {_g(m['fraction_of_time'])}, "
              f"first violation {_g(m['first_violation_h'])} h, ratio from "
              f"{_g(m['ratio_min'])} (at {_g(m['ratio_min_at_h'])} h) to "
              f"{_g(m['ratio_max'])} (at {_g(m['ratio_max_at_h'])} h)."]
    L += ["", "| assumption ‖d‖ <= g_max | holds (time share) | first violation [h] | "
          "least g_max^2 / ‖d‖^2 |", "|---|---|---|---|"]
    for g, c in res["bound"].items():
        L.append(f"| g_max on {'e' if g == 'error' else 'X'} | {_g(c['fraction_of_time'])} | "
                 f"{_g(c['first_violation_h'])} | {_g(c['ratio_min'])} |")
    if fig:
        L += ["", f"![Eq. 40]({fig})"]
    return L + [""]


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)


def write(res: Mapping[str, Any], out: Path, name: str, stem: str) -> list[str]:
    """<stem>.json, <stem>.png in `out`; returns the markdown lines."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.json").write_text(json.dumps(res, default=_jsonable))
    fig = figure(res, out / f"{stem}.png", title=f"{name}: Eq. 40 along the run")
    return markdown(name, res, fig.name)


def batch_histories(scenario: str | Path, folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """t_days and X of the scenario's batch closed loop (ctf-batch, every step)."""
    hp = folder / "eq40.hist"
    batch.run(scenario, history=hp, every=1, timeout_s=3600.0)
    if not hp.exists():
        raise RuntimeError(f"ctf-batch wrote no history for {scenario}")
    h = batch.read_history(hp)
    hp.unlink()
    return np.asarray(h["t_s"], dtype=float) / 86400.0, np.asarray(h["X"], dtype=float)


def study_section(out: Path, runs: Sequence[tuple[str, str | Path, Any]]) -> list[str]:
    """The study's Eq. 40 section: for each (name, scenario, histories or None) the
    evaluation (from the run's histories, else a batch closed loop) in out/eq40/."""
    L = ["## The paper's robustness condition (Eq. 40, docs/control.md §14)", "",
         "Where the condition holds along the runs: the SRP disturbance and the paper's bound "
         "g_max against the largest disturbance g_allow the weights tolerate at each state "
         "(ctfsil.robust_condition). Made by `python -m ctfsil eq40 SCENARIO` for one "
         "scenario.", ""]
    folder = out / "eq40"
    folder.mkdir(parents=True, exist_ok=True)
    for name, scn, h in runs:
        try:
            if h is None:
                t, X = batch_histories(scn, folder)
            else:
                t, X = np.asarray(h["t_days"]), np.asarray(h["X"])
            res = evaluate(t, X, scn)
        except Exception as e:  # noqa: BLE001 - a scenario that cannot be evaluated is reported
            L += [f"### {name}", "", f"Not evaluated: {type(e).__name__}: {e}", ""]
            continue
        stem = "eq40_" + Path(str(scn)).stem
        L += [ln.replace(f"]({stem}.png)", f"](eq40/{stem}.png)")
              for ln in write(res, folder, name, stem)]
    return L


# ---------------------------------------------------------------------------------------------
# command line


def args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario JSON file")
    p.add_argument("--run-dir", default=None,
                   help="a SIL run folder (run.npz or run.lcmlog) to evaluate instead of a "
                        "batch closed loop")
    p.add_argument("--history", default=None,
                   help="a ctf-batch history (--history of ctf-batch run) to evaluate")
    p.add_argument("--out", default=None, help="output folder (default runs/eq40-<scenario>)")
    p.add_argument("--samples", type=int, default=SAMPLES,
                   help=f"states evaluated, log-spaced in time (default {SAMPLES})")
    p.add_argument("--sigma", type=float, default=SIGMA_PAPER,
                   help=f"sigma of g_max^2 = (C z)^T sigma I6 (C z) (default {SIGMA_PAPER:g})")


def cmd(a: argparse.Namespace) -> int:
    s = load_scenario(a.scenario)
    stem = "eq40_" + Path(a.scenario).stem
    out = Path(a.out) if a.out else Path("runs") / f"eq40-{Path(a.scenario).stem}"
    if a.run_dir:
        rd = Path(a.run_dir)
        log = (logio.load_npz(rd / "run.npz") if (rd / "run.npz").exists()
               else logio.read_log(rd / "run.lcmlog"))
        h = report.histories(log, s)
        t, X = h["t_days"], h["X"]
    elif a.history:
        hh = batch.read_history(a.history)
        t, X = np.asarray(hh["t_s"]) / 86400.0, np.asarray(hh["X"])
    else:
        with tempfile.TemporaryDirectory(prefix="ctf-eq40-") as tmp:
            t, X = batch_histories(a.scenario, Path(tmp))
    res = evaluate(t, X, s, samples=a.samples, sigma=a.sigma)
    L = [f"# Eq. 40 along {Path(a.scenario).name}", ""] + write(res, out, Path(a.scenario).name,
                                                               stem)
    (out / f"{stem}.md").write_text("\n".join(L))
    print("\n".join(L))
    print(f"written: {out / (stem + '.json')}, {out / (stem + '.md')}, {out / (stem + '.png')}")
    return 0
