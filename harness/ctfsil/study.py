"""`python -m ctfsil study`: the paper study that `make run` runs (docs/design.md).

1. The default scenario (paper-tuned.json) end to end over LCM: lockstep SIL in a private
   network namespace, the Python reference closed loop over the first days, the report.
2. The paper-literal scenario (paper.json) the same way: it stops at its divergence guard,
   and its report shows why (the diagnostics of docs/control.md §8).
3. The default scenario with a 30 m Debye length (plant and charge law), also over LCM.
4. The tuning set ctfsil.design.SWEEP (the cases the weights were chosen on), the held-out
   robustness set ctfsil.design.HELDOUT (model errors and conditions not used for tuning) and
   the controller comparison of ctfsil.design.COMPARE (theta-D, its LQR part, SDRE), each a
   batch closed loop (`ctf-batch`: the same plant and flight-software code without LCM;
   bit-identical to the lockstep SIL run, tests/py/test_sil.py).
5. study.md and study.json in the study folder: the claims of both scenarios side by side,
   the tuning and held-out tables and the comparison table, with a figure of the comparison.

Exit status of `cmd_study` (`make run`), docs/claims.md §1 (`exit_status`): 0 iff (a) every
claim of the default scenario's SIL run (unless --skip-sil) has the physical verdict
"reproduced" ("not evaluated" and "not physically possible" are not passes; the strict
verdicts are reported beside them, not required), and (b) no case of the tuning or held-out
set loses a convergence claim (`CONVERGENCE_KEYS`) that the nominal case reproduces, nor stops
early; else 1, after a block listing every failure. `cmd_robustness` applies (b) alone.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import batch, design, figures, pipeline, report, robust_condition, transient
from .scenario import load_scenario

SCN_DIR = Path(__file__).resolve().parents[1] / "scenarios"
DEFAULT = SCN_DIR / "paper-tuned.json"
PAPER = SCN_DIR / "paper.json"
NAV = SCN_DIR / "paper-tuned-nav.json"  # the default design flying on the default sensors
NAV_SIL = "paper-tuned-nav.json (sensors + filter)"  # its SIL run in study.json
HISTORY_EVERY = 1  # the claims need every step (peaks)
# "converged": these claims of report.evaluate_claims all "reproduced" (report.CRITERIA) and
# the run not stopped early; "not evaluated" is not a pass
CONVERGENCE_KEYS = ("position", "attitude", "length")
NOMINAL = "nominal"  # the name of the tuning set's nominal case starts so (design.SWEEP)
TUNED_SIL = "paper-tuned.json (Debye 20 m)"  # the default design's SIL run in study.json
# the scenarios whose runs the Eq. 40 section evaluates (docs/control.md §14), those present
EQ40_SCENARIOS = ("paper.json", "paper-tuned.json", "paper-tuned-nav.json")

# metrics of the sweep / comparison tables: key, column title, format (the tolerances are
# the claims' strict ones, report.CRITERIA)
_C = report.CRITERIA
COLUMNS: list[tuple[str, str, str]] = [
    ("settle_pos_days", f"pos < {_C['position']['max_km']:.3g} km from [d]", "{:.1f}"),
    ("pos_err_after30_km", "pos err after 30 d [km]", "{:.3f}"),
    ("settle_angles_days", f"angles < {_C['attitude']['max_rad']:g} rad from [d]", "{:.2f}"),
    ("angle_after_period_rad", "max angle after 27.3 d [rad]", "{:.4f}"),
    ("settle_length_days", f"Ld within {_C['length']['tol_m']:g} m from [d]", "{:.2f}"),
    ("length_err_after_period_m", "max Ld err after 27.3 d [m]", "{:.3f}"),
    ("Ld_max_m", "Ld max [m]", "{:.2f}"),
    ("Ld_overshoot_m", "Ld overshoot [m]", "{:.2f}"),
    ("alpha_peak_rad", "peak abs(alpha) [rad]", "{:.3f}"),
    ("beta_peak_rad", "peak abs(beta) [rad]", "{:.3f}"),
    ("alpha_swing_rad", "alpha swing past 0 [rad]", "{:.4f}"),
    ("beta_swing_rad", "beta swing past 0 [rad]", "{:.4f}"),
    ("settle_length_h", "Ld settles [h]", "{:.1f}"),
    ("thrust_peak_mN", "thrust peak [mN]", "{:.2f}"),
    ("thrust_after5_mN", "thrust after 5 d [mN]", "{:.3f}"),
    ("transverse_after5_uN", "transverse after 5 d [uN]", "{:.2f}"),
    ("coulomb_after5_uN", "Coulomb after 5 d [uN]", "{:.2f}"),
    ("charge_peak_uC", "charge peak [uC]", "{:.2f}"),
]


def _log(msg: str) -> None:
    print(f"[study {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _sil_default(scenario: Path, out: Path, window_days: float, quiet: bool) -> dict[str, Any]:
    """run-default (SIL + reference window + report) of one scenario; its summary.json."""
    rc, _folder = pipeline.run_default(str(scenario), out, str(out.parent),
                                       window_days=window_days, quiet=quiet)
    sm = json.loads((out / "summary.json").read_text())
    sm["rc"] = rc
    return sm


def _batch_case(scn_doc: Mapping[str, Any], name: str, overrides: Mapping[str, Any],
                folder: Path) -> dict[str, Any]:
    """One batch closed loop of a scenario document with overrides: metrics and claims."""
    slug = "".join(ch if ch.isalnum() else "-" for ch in
                   name.lower().replace("+", "plus").replace("-", "minus")).strip("-")
    folder.mkdir(parents=True, exist_ok=True)
    doc = design.apply_overrides(scn_doc, overrides)
    sp = folder / f"{slug}.json"
    sp.write_text(json.dumps(doc, indent=1))
    hp = folder / f"{slug}.hist"
    t0 = time.monotonic()
    res = batch.run(sp, history=hp, every=HISTORY_EVERY, timeout_s=3600.0)
    wall = time.monotonic() - t0
    s = load_scenario(sp)
    out: dict[str, Any] = {"name": name, "overrides": dict(overrides), "scenario": str(sp),
                           "exit": res.get("exit"), "returncode": res.get("returncode"),
                           "reason": res.get("reason"), "wall_s": wall,
                           "steps": res.get("steps")}
    if hp.exists():
        h = report.histories(batch.HistoryLog(batch.read_history(hp)), s)
        stopped = None if res.get("exit") == "ok" else f"{res.get('exit')}: {res.get('reason')}"
        bound = design.thrust_lower_bound(s)
        claims = report.evaluate_claims(
            h | report.hold_histories(h, s), target_Ld_m=s.target.Ld_m, stopped=stopped,
            planned_days=s.sim.duration_days, thrust_bound_N=bound.per_axis_N,
            thrust_catch_N=bound.catch_N(report.CRITERIA["thrust_max"]["catch_days"]),
            limits=report.scenario_limits(s))
        out["metrics"] = (report.metrics(h, target_Ld_m=s.target.Ld_m)
                          | transient.metrics(h, target_Ld_m=s.target.Ld_m))
        out["claims"] = [report.claim_dict(c) for c in claims]
        # all three convergence claims reproduced (physical verdicts; "not evaluated" is not a
        # pass, docs/claims.md §1)
        out["converged"] = not case_failures(out)
        # every 60th step, and every step of the first 360 (the transient, drawn on the
        # log-time axis of the comparison figure)
        k = np.union1d(np.arange(min(360, h["t_days"].size)), np.arange(0, h["t_days"].size, 60))
        out["series"] = {"t_days": h["t_days"][k].tolist(),
                         "pos_err_km": h["pos_err_km"][k].tolist(),
                         "angle_rad": np.maximum(np.abs(h["alpha"]), np.abs(h["beta"]))[k]
                         .tolist(),
                         "Ld_err_m": (h["Ld_m"] - s.target.Ld_m)[k].tolist()}
        hp.unlink()  # ~90 MB each; the metrics and the decimated series are kept
    _log(f"batch {name}: {out['exit']} in {wall:.1f} s")
    return out


def _physical(c: Mapping[str, Any]) -> str:
    """A claim's physical verdict (report.claim_dict writes it; a claim without one is "not
    evaluated", never a pass)."""
    return str(c.get("physical_verdict", "not evaluated"))


def claims_pass(claims: Sequence[Mapping[str, Any]]) -> bool:
    """The claims part of `make run`'s exit status (docs/claims.md §1): every claim's
    physical verdict is "reproduced". "not evaluated" and "not physically possible" are not
    passes; the strict verdicts are reported, not required. No claims: not a pass."""
    return bool(claims) and all(_physical(c) == "reproduced" for c in claims)


def _claims_table(cols: Sequence[tuple[str, Mapping[str, Any]]]) -> list[str]:
    """Markdown: one row per claim (its paper reference and both criteria), per scenario our
    value, the strict and the physical verdict and the chosen limit it is reached through."""
    L = ["| claim | paper (ref) | strict criterion | physical criterion | "
         + " | ".join(n for n, _ in cols) + " |",
         "|---|---|---|---|" + "---|" * len(cols)]
    first = cols[0][1]["claims"]
    for i, c0 in enumerate(first):
        # the criteria's text from a run whose data-dependent bounds exist (a run stopped
        # early has none: "nan")
        c = next((sm["claims"][i] for _n, sm in cols
                  if "nan" not in str(sm["claims"][i].get("physical_criterion", ""))), c0)
        cells = []
        for _n, sm in cols:
            ci = sm["claims"][i]
            why = f" ({ci['reason']})" if ci.get("reason") else ""
            pwhy = f" ({ci['physical_reason']})" if ci.get("physical_reason") else ""
            lim = f"; through a chosen limit: {ci['limit']}" if ci.get("limit") else ""
            cells.append(f"{ci['ours']} — strict **{ci['verdict']}**{why}; physical "
                         f"**{_physical(ci)}**{pwhy}{lim}")
        L.append(f"| {c['claim']} | {c['paper']} ({c.get('ref', '')}) | {c['criterion']} | "
                 f"{c.get('physical_criterion', '')} | " + " | ".join(cells) + " |")
    return L


def _metrics_table(rows: Sequence[Mapping[str, Any]], what: bool = False) -> list[str]:
    """Markdown: one row per case; `what`: a column with the case's overrides."""
    w = "what differs | " if what else ""
    L = ["| case | " + w + "end | converged | holds | " + " | ".join(t for _k, t, _f in COLUMNS)
         + " |", "|---|" + ("---|" if what else "") + "---|---|---|" + "---|" * len(COLUMNS)]
    for r in rows:
        m = r.get("metrics") or {}
        cells = []
        for k, _t, f in COLUMNS:
            v = m.get(k)
            cells.append("n/a" if v is None or not math.isfinite(v) else f.format(v))
        end = r.get("exit") or "?"
        if end != "ok":
            end += f" ({r.get('reason')})"
        wc = f"{design.describe_overrides(r.get('overrides') or {})} | " if what else ""
        holds = "n/a" if "holds" not in r else ("yes" if r["holds"] else "NO")
        L.append(f"| {r['name']} | {wc}{end} | {'yes' if r.get('converged') else 'NO'} | "
                 f"{holds} | " + " | ".join(cells) + " |")
    return L


def _noise_section(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown: the sensor-noise sweep, one row per factor, per claim its physical verdict and
    value (docs/navigation.md §5)."""
    L = ["## Sensor noise sweep (paper-tuned-nav.json, batch closed loop)", "",
         "Every sensor's sigma scaled by the factor (ctfsil.design.NOISE_SWEEP); the filter is "
         "made for the same sigmas. Per claim the physical verdict (same criteria as above) and "
         "our value. Reported, not part of the exit status.", ""]
    first = next((r.get("claims") for r in rows if r.get("claims")), None)
    if not first:
        return L + ["(no case produced claims)", ""]
    keys = [c["key"] for c in first]
    L.append("| case | end | " + " | ".join(c["claim"] for c in first) + " |")
    L.append("|---|---|" + "---|" * len(keys))
    for r in rows:
        cl = {c["key"]: c for c in r.get("claims") or []}
        end = r.get("exit") or "?"
        if end != "ok":
            end += f" ({r.get('reason')})"
        cells = []
        for k in keys:
            c = cl.get(k)
            cells.append("n/a" if c is None else
                         f"{'yes' if _physical(c) == 'reproduced' else 'NO'}: {c.get('ours')}")
        L.append(f"| {r['name']} | {end} | " + " | ".join(cells) + " |")
    held = [r["name"] for r in rows if r.get("holds")]
    L += ["", f"Cases keeping every convergence claim the nominal perfect-state case "
          f"reproduces: {', '.join(held) or 'none'}.", ""]
    return L


def _converged_text() -> str:
    """What "converged" means, from report.CRITERIA (the paper's three convergence claims)."""
    c = report.CRITERIA
    return (f"Converged: the run ends normally and the paper's three convergence claims have "
            f"the physical verdict reproduced (report.CRITERIA, docs/claims.md): position "
            f"within {c['position']['max_km']:g} km from day {c['position']['from_day']:g} on, "
            f"both angles within {c['attitude']['max_rad']:g} rad and Ld within "
            f"{c['length']['tol_m']:g} m of the target after one period "
            f"({c['attitude']['from_day']:.1f} days); a claim not evaluated does not count as "
            f"reproduced. Holds: the run ends normally and keeps every convergence claim the "
            f"nominal case reproduces (what a model error must not take away; the nominal "
            f"case's own misses are the default design's, reported in the claims table). The "
            f"exit status counts holds.")


def _criterion(c: Mapping[str, Any]) -> str:
    """The criterion the physical verdict was taken on (the strict one where they agree)."""
    pc = c.get("physical_criterion")
    return str(c.get("criterion") if not pc or pc == "as strict" else pc)


def case_failures(r: Mapping[str, Any], keys: Sequence[str] = CONVERGENCE_KEYS) -> list[str]:
    """Why a batch case did not converge in the claims `keys`: one line per such claim whose
    physical verdict is not "reproduced" (value vs criterion), or the early stop; [] when all
    hold. Computed from the run's end and its claims (report.evaluate_claims), so a row's
    flags cannot disagree with it."""
    if r.get("exit") != "ok":
        return [f"run stopped: {r.get('exit')} ({r.get('reason')})"]
    claims = {c.get("key"): c for c in r.get("claims") or []}
    out = []
    for k in keys:
        c = claims.get(k)
        if c is None:
            out.append(f"{k}: not evaluated")
        elif _physical(c) != "reproduced":
            crit = _criterion(c)
            out.append(f"{k}: {c.get('ours')} vs {crit} ({_physical(c)})")
    return out


def nominal_keys(js: Mapping[str, Any]) -> tuple[str, ...]:
    """The convergence claims the nominal case of the tuning set reproduces (physical
    verdicts): what every other case must keep to hold (docs/claims.md §1). Without a nominal
    case, or when it stopped early, all of CONVERGENCE_KEYS."""
    for r in js.get("sweep") or []:
        if str(r.get("name", "")).startswith(NOMINAL):
            why = case_failures(r)
            if any(line.startswith("run stopped") for line in why):
                return CONVERGENCE_KEYS
            bad = {line.split(":")[0] for line in why}
            return tuple(k for k in CONVERGENCE_KEYS if k not in bad)
    return CONVERGENCE_KEYS


def exit_status(js: Mapping[str, Any], *, need_sil: bool = False) -> tuple[int, list[str]]:
    """(exit status, failure lines) of a study.json (docs/claims.md §1): 1 when a claim of
    the default design's SIL run does not have the physical verdict "reproduced" (need_sil:
    also when that run is missing or has no claims), or a case of the tuning set ("sweep") or
    of the held-out set ("heldout") stopped early or lost a convergence claim the nominal
    case reproduces (`nominal_keys`); else 0. A study without cases fails."""
    fails: list[str] = []
    tuned = (js.get("sil") or {}).get(TUNED_SIL)
    if tuned is not None or need_sil:
        claims = (tuned or {}).get("claims") or []
        if not claims_pass(claims):
            fails += [f"SIL paper-tuned.json: {c.get('key')}: {c.get('ours')} vs "
                      f"{_criterion(c)} ({_physical(c)})"
                      for c in claims if _physical(c) != "reproduced"] or \
                ["SIL paper-tuned.json: no claims (the SIL run is missing or failed)"]
    keys = nominal_keys(js)
    cases = 0
    for label, key in (("tuning set", "sweep"), ("held-out", "heldout")):
        for r in js.get(key) or []:
            cases += 1
            fails += [f"{label}: {r.get('name')}: {why}" for why in case_failures(r, keys)]
    if cases == 0:
        fails.append("no tuning or held-out case was run")
    return (1 if fails else 0), fails


EXIT_TEXT = ("exit status 0: every claim of the default design is reproduced (physical "
             "reading) and no tuning or held-out case loses a claim the nominal case "
             "reproduces; 1: at least one failure (listed above; docs/claims.md §1)")


def _failure_block(fails: Sequence[str]) -> str:
    bar = "=" * 78
    if not fails:
        return "\n".join([bar, "ALL PASSED: no failure in the tuning set, the held-out set "
                          "or the SIL claims", EXIT_TEXT, bar])
    return "\n".join([bar, f"FAILURES ({len(fails)}):"] + [f"  - {f}" for f in fails]
                     + [EXIT_TEXT, bar])


def _figure(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    try:
        import matplotlib  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it
    except Exception:  # noqa: BLE001 - any failure is reported, not raised
        return None
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for r in rows:
        s = r.get("series")
        if not s:
            continue
        t = figures.hours(s["t_days"])  # the log-time axis (figures.log_time)
        ax[0].semilogy(t, np.maximum(np.asarray(s["pos_err_km"]), 1e-6), label=r["name"])
        ax[1].semilogy(t, np.maximum(np.asarray(s["angle_rad"]), 1e-9), label=r["name"])
        ax[2].semilogy(t, np.maximum(np.abs(np.asarray(s["Ld_err_m"])), 1e-6), label=r["name"])
    ax[0].axhline(_C["position"]["max_km"], color="k", lw=0.5, ls="--")
    ax[1].axhline(_C["attitude"]["max_rad"], color="k", lw=0.5, ls="--")
    ax[2].axhline(_C["length"]["tol_m"], color="k", lw=0.5, ls="--")
    ax[0].set_ylabel("|r - r_L2| [km]")
    ax[1].set_ylabel("max(|alpha|, |beta|) [rad]")
    ax[2].set_ylabel("|Ld - 35 m| [m]")
    ts = [figures.hours(r["series"]["t_days"]) for r in rows if r.get("series")]
    for a in ax:
        figures.log_time(a, np.concatenate(ts) if ts else np.zeros(1), label=a is ax[2])
    ax[0].legend(fontsize=8)
    ax[0].set_title("paper-tuned.json: theta-D against its LQR part and SDRE (batch closed loop)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_study(out: Path, *, window_days: float = 2.0, jobs: int = 2, quiet: bool = False,
              skip_sil: bool = False, robustness_only: bool = False) -> Path:
    """The study into `out`; robustness_only: the tuning and held-out sets alone (no SIL, no
    controller comparison), written as robustness.md."""
    skip_sil = skip_sil or robustness_only
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    doc = json.loads(DEFAULT.read_text())
    result: dict[str, Any] = {"default": str(DEFAULT), "paper": str(PAPER)}

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        # the long SDRE batch first, in the background, while the SIL runs go
        futs_cmp = {n: pool.submit(_batch_case, doc, n, ov, out / "compare")
                    for n, ov in design.COMPARE.items() if not robustness_only}
        nav_doc = json.loads(NAV.read_text())
        futs_nz = {n: pool.submit(_batch_case, nav_doc, n, ov, out / "noise")
                   for n, ov in design.NOISE_SWEEP.items() if not robustness_only}
        sil: dict[str, dict[str, Any]] = {}
        if not skip_sil:
            _log("SIL: paper-tuned.json (lockstep over LCM, private namespace)")
            sil["paper-tuned.json (Debye 20 m)"] = _sil_default(DEFAULT, out / "paper-tuned",
                                                                window_days, quiet)
            _log("SIL: paper.json (the printed weights)")
            sil["paper.json (printed weights)"] = _sil_default(PAPER, out / "paper",
                                                               window_days, quiet)
            d30 = out / "paper-tuned-debye30.json"
            d30.write_text(json.dumps(design.apply_overrides(doc, design.SWEEP["Debye 30 m"]),
                                      indent=1))
            _log("SIL: paper-tuned.json with a 30 m Debye length")
            sil["paper-tuned.json (Debye 30 m)"] = _sil_default(d30, out / "paper-tuned-debye30",
                                                                window_days, quiet)
            _log("SIL: paper-tuned-nav.json (flying on the sensors through the onboard filter)")
            sil[NAV_SIL] = _sil_default(NAV, out / "paper-tuned-nav", window_days, quiet)
        futs_sw = {n: pool.submit(_batch_case, doc, n, ov, out / "sweep")
                   for n, ov in design.SWEEP.items()}
        futs_ho = {n: pool.submit(_batch_case, doc, n, ov, out / "heldout")
                   for n, ov in design.HELDOUT.items()}
        sweep = [futs_sw[n].result() for n in design.SWEEP]
        heldout = [futs_ho[n].result() for n in design.HELDOUT]
        compare = [futs_cmp[n].result() for n in futs_cmp]
        noise = [futs_nz[n].result() for n in futs_nz]
    keys = nominal_keys({"sweep": sweep})
    for r in sweep + heldout + noise:
        r["holds"] = not case_failures(r, keys)

    bound = design.thrust_lower_bound(load_scenario(DEFAULT))
    result.update({"sil": {k: {kk: v.get(kk) for kk in ("run_dir", "status", "claims",
                                                        "metrics", "accuracy", "rc")}
                           for k, v in sil.items()},
                   "sweep": sweep, "heldout": heldout, "compare": compare, "noise": noise,
                   "thrust_bound": asdict(bound),
                   "bryson_scales": design.BRYSON_SCALES,
                   "wall_s": time.monotonic() - t_start})
    fig = _figure(compare, out / "compare.png") if compare else None
    (out / "study.json").write_text(json.dumps(result, indent=1, default=report._json_default))

    if robustness_only:
        L = ["# Robustness: the tuning set and the held-out set (batch closed loop)", "",
             f"Made by `python -m ctfsil robustness` in {result['wall_s']:.0f} s; folder "
             f"`{out}`. Method: docs/design.md §6.", ""]
    else:
        L = ["# Paper study: the printed design and the sound default design", ""]
        L.append(f"Made by `python -m ctfsil study` (`make run`) in {result['wall_s']:.0f} s; "
                 f"folder `{out}`. Design: docs/design.md.")
        L.append("")
        L.append("## Claims side by side (SIL over LCM, lockstep)")
        L.append("")
    if sil:
        order = ["paper.json (printed weights)", "paper-tuned.json (Debye 20 m)",
                 "paper-tuned.json (Debye 30 m)", NAV_SIL]
        L += _claims_table([(k, sil[k]) for k in order if k in sil])
        L.append("")
        tuned = sil.get("paper-tuned.json (Debye 20 m)")
        L.append(f"Claims part of the exit status (docs/claims.md §1): every physical verdict of "
                 f"paper-tuned.json (Debye 20 m) reproduced: "
                 f"**{'yes' if tuned and claims_pass(tuned['claims']) else 'NO'}**; the strict "
                 f"verdicts are reported, not required.")
        L.append("")
        L.append(f"The column {NAV_SIL} flies the default design on measurements (the default "
                 f"sensor suite and the onboard filter, docs/navigation.md) with the same "
                 f"criteria; it is reported, not part of the exit status (the navigation "
                 f"section of its report has the estimation errors and the filter's checks).")
        L.append("")
        L.append(f"The thrust bound: from this start the unstable L2 mode (eigenvalue "
                 f"{bound.lam:.4f} per unit time, doubling in {bound.doubling_days:.2f} days) "
                 f"needs at least {bound.per_axis_N * 1e3:.3f} mN per axis at t = 0 with any "
                 f"controller (ctfsil.design.thrust_lower_bound); the paper's start with "
                 f"non-dimensional rates needs far more (paper.json's report).")
        for k, v in sil.items():
            L.append(f"- {k}: report `{v['run_dir']}/report.md`, status {v['status']}")
        L.append("")
    L.append("## Tuning set: the cases the weights were chosen on (batch closed loop)")
    L.append("")
    L.append("These are the cases on which the Bryson scales were set (ctfsil.design.SWEEP): "
             "they show the design works where it was tuned, not that it is robust. "
             + _converged_text() + " The Debye length is set in the plant and in the flight "
             "software's charge law.")
    L.append("")
    L += _metrics_table(sweep)
    L.append("")
    L.append(f"Tuning set holding: **{sum(1 for r in sweep if r.get('holds'))} of {len(sweep)}**"
             f" (nominal reproduces: {', '.join(keys) or 'none'} of the convergence claims)")
    L.append("")
    L.append("## Robustness (held-out set)")
    L.append("")
    L.append("Cases not used for tuning (ctfsil.design.HELDOUT), fixed before they were run: "
             "model errors the flight software does not know (its table is generated from the "
             "nominal scenario; the plant_errors section and the plant-only keys of "
             "docs/model.md §11) and other conditions. They count in the exit status. "
             + _converged_text())
    L.append("")
    L += _metrics_table(heldout, what=True)
    L.append("")
    n_ok = sum(1 for r in heldout if r.get("holds"))
    L.append(f"Held-out holding: **{n_ok} of {len(heldout)}**")
    _code, fails = exit_status(result)
    if fails:
        L.append("")
        L.append("Failures (case, claim, value vs criterion):")
        L.append("")
        L += [f"- {f}" for f in fails]
    L.append("")
    if noise:
        L += _noise_section(noise)
    if not robustness_only:
        L += robust_condition.study_section(
            out, [(n, SCN_DIR / n, None) for n in EQ40_SCENARIOS if (SCN_DIR / n).exists()])
    if compare:
        L.append("## theta-D against its LQR part and SDRE (paper-tuned.json, batch closed loop)")
        L.append("")
        L += _metrics_table(compare)
        L.append("")
    for r in compare:
        L.append(f"- {r['name']}: {r['wall_s']:.1f} s wall for {r.get('steps')} steps")
    if fig is not None:
        L.append("")
        L.append(f"![comparison]({fig.name})")
    L.append("")
    p = out / ("robustness.md" if robustness_only else "study.md")
    p.write_text("\n".join(L))
    return p


def cmd_study(a: argparse.Namespace) -> int:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = Path(a.out) if a.out else Path(a.runs_dir) / f"study-{stamp}"
    p = run_study(out, window_days=a.window_days, jobs=a.jobs, quiet=a.quiet,
                  skip_sil=a.skip_sil)
    print(p.read_text())
    print(f"study: {p}")
    code, fails = exit_status(json.loads((out / "study.json").read_text()),
                              need_sil=not a.skip_sil)
    print(_failure_block(fails))
    return code


def cmd_robustness(a: argparse.Namespace) -> int:
    """`python -m ctfsil robustness`: the tuning and held-out sets alone (batch), with the
    exit status of cmd_study restricted to them."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = Path(a.out) if a.out else Path(a.runs_dir) / f"robustness-{stamp}"
    p = run_study(out, jobs=a.jobs, quiet=True, robustness_only=True)
    print(p.read_text())
    print(f"robustness: {p}")
    code, fails = exit_status(json.loads((out / "study.json").read_text()))
    print(_failure_block(fails))
    return code


def args_robustness(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs-dir", default="runs", help="parent folder (default runs)")
    p.add_argument("--out", default=None,
                   help="output folder (default RUNS_DIR/robustness-<UTC>)")
    p.add_argument("--jobs", type=int, default=2, help="batch runs at once (default 2)")


def cmd_claims(a: argparse.Namespace) -> int:
    """`claims`: one batch closed loop (ctf-batch) of a scenario, with optional overrides, and
    its claims table under both readings (docs/claims.md); exit 0 iff every physical verdict
    is reproduced (study.claims_pass)."""
    doc = json.loads(Path(a.scenario).read_text())
    ov: dict[str, Any] = {}
    for kv in a.set or []:
        k, _, v = kv.partition("=")
        if not k or not _:
            raise ValueError(f"--set {kv!r}: expected KEY=VALUE")
        ov[k] = json.loads(v)
    name = Path(a.scenario).name + "".join(f" {k}={v}" for k, v in ov.items())
    r = _batch_case(doc, name, ov, Path(a.out))
    if "claims" not in r:
        print(f"claims: no history ({r.get('exit')}: {r.get('reason')})")
        return 1
    print("\n".join(_claims_table([(name, r)])))
    (Path(a.out) / "claims.json").write_text(json.dumps(r, indent=1,
                                                         default=report._json_default))
    return 0 if claims_pass(r["claims"]) else 1


def args_claims(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default=str(DEFAULT), help="scenario (default paper-tuned.json)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario value (dotted path; JSON value), repeatable")
    p.add_argument("--out", default="runs/claims", help="folder of the batch run (default "
                   "runs/claims)")


def args_study(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs-dir", default="runs", help="parent folder (default runs)")
    p.add_argument("--out", default=None, help="study folder (default RUNS_DIR/study-<UTC>)")
    p.add_argument("--window-days", type=float, default=2.0,
                   help="reference closed-loop window of the SIL runs (default 2 days)")
    p.add_argument("--jobs", type=int, default=2, help="batch runs at once (default 2)")
    p.add_argument("--skip-sil", action="store_true", help="only the batch sweep and comparison")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
