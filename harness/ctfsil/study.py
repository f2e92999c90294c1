"""`python -m ctfsil study`: the paper study that `make run` runs (docs/design.md).

1. The default scenario (paper-tuned.json) end to end over LCM: lockstep SIL in a private
   network namespace, the Python reference closed loop over the first days, the report.
2. The paper-literal scenario (paper.json) the same way: it stops at its divergence guard,
   and its report shows why (the diagnostics of docs/control.md §8).
3. The default scenario with a 30 m Debye length (plant and charge law), also over LCM.
4. The sweep of ctfsil.design.SWEEP (the same weights on nearby plants) and the controller
   comparison of ctfsil.design.COMPARE (theta-D, its LQR part, SDRE), each a batch closed
   loop (`ctf-batch`: the same plant and flight-software code without LCM; bit-identical to
   the lockstep SIL run, tests/py/test_sil.py).
5. study.md and study.json in the study folder: the claims of both scenarios side by side,
   the sweep table and the comparison table, with a figure of the comparison.

Exit status (docs/claims.md §1): 0 iff every sweep case converged and, unless --skip-sil,
every claim of the default scenario's SIL run has the physical verdict "reproduced" ("not
evaluated" and "not physically possible" are not passes; the strict verdicts are reported
beside them, not required); else 1.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import batch, design, pipeline, report
from .scenario import load_scenario

SCN_DIR = Path(__file__).resolve().parents[1] / "scenarios"
DEFAULT = SCN_DIR / "paper-tuned.json"
PAPER = SCN_DIR / "paper.json"
HISTORY_EVERY = 1  # the claims need every step (peaks)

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
        out["metrics"] = report.metrics(h, target_Ld_m=s.target.Ld_m)
        out["claims"] = [report.claim_dict(c) for c in claims]
        # "not evaluated" is not a pass (docs/claims.md §1)
        out["converged"] = bool(stopped is None and all(
            c.physical_verdict == "reproduced" for c in claims
            if c.key in ("position", "attitude", "length")))
        out["series"] = {"t_days": h["t_days"][::60].tolist(),
                         "pos_err_km": h["pos_err_km"][::60].tolist(),
                         "angle_rad": np.maximum(np.abs(h["alpha"]), np.abs(h["beta"]))[::60]
                         .tolist(),
                         "Ld_err_m": (h["Ld_m"] - s.target.Ld_m)[::60].tolist()}
        hp.unlink()  # ~90 MB each; the metrics and the decimated series are kept
    _log(f"batch {name}: {out['exit']} in {wall:.1f} s")
    return out


def claims_pass(claims: Sequence[Mapping[str, Any]]) -> bool:
    """The claims part of `make run`'s exit status (docs/claims.md §1): every claim's
    physical verdict is "reproduced". "not evaluated" and "not physically possible" are not
    passes; the strict verdicts are reported, not required. No claims: not a pass."""
    return bool(claims) and all(c.get("physical_verdict") == "reproduced" for c in claims)


def _claims_table(cols: Sequence[tuple[str, Mapping[str, Any]]]) -> list[str]:
    """Markdown: one row per claim (its paper reference and both criteria), per scenario our
    value, the strict and the physical verdict and the chosen limit it is reached through."""
    L = ["| claim | paper (ref) | strict criterion | physical criterion | "
         + " | ".join(n for n, _ in cols) + " |",
         "|---|---|---|---|" + "---|" * len(cols)]
    first = cols[0][1]["claims"]
    for i, c in enumerate(first):
        cells = []
        for _n, sm in cols:
            ci = sm["claims"][i]
            why = f" ({ci['reason']})" if ci.get("reason") else ""
            pwhy = f" ({ci['physical_reason']})" if ci.get("physical_reason") else ""
            lim = f"; through a chosen limit: {ci['limit']}" if ci.get("limit") else ""
            cells.append(f"{ci['ours']} — strict **{ci['verdict']}**{why}; physical "
                         f"**{ci.get('physical_verdict', 'not evaluated')}**{pwhy}{lim}")
        L.append(f"| {c['claim']} | {c['paper']} ({c.get('ref', '')}) | {c['criterion']} | "
                 f"{c.get('physical_criterion', '')} | " + " | ".join(cells) + " |")
    return L


def _metrics_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    L = ["| case | end | converged | " + " | ".join(t for _k, t, _f in COLUMNS) + " |",
         "|---|---|---|" + "---|" * len(COLUMNS)]
    for r in rows:
        m = r.get("metrics") or {}
        cells = []
        for k, _t, f in COLUMNS:
            v = m.get(k)
            cells.append("n/a" if v is None or not math.isfinite(v) else f.format(v))
        end = r.get("exit") or "?"
        if end != "ok":
            end += f" ({r.get('reason')})"
        L.append(f"| {r['name']} | {end} | {'yes' if r.get('converged') else 'NO'} | "
                 + " | ".join(cells) + " |")
    return L


def _figure(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    try:
        import matplotlib  # noqa: PLC0415

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # noqa: PLC0415
    except Exception:  # noqa: BLE001
        return None
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for r in rows:
        s = r.get("series")
        if not s:
            continue
        t = np.asarray(s["t_days"])
        ax[0].semilogy(t, np.maximum(np.asarray(s["pos_err_km"]), 1e-6), label=r["name"])
        ax[1].semilogy(t, np.maximum(np.asarray(s["angle_rad"]), 1e-9), label=r["name"])
        ax[2].semilogy(t, np.maximum(np.abs(np.asarray(s["Ld_err_m"])), 1e-6), label=r["name"])
    ax[0].axhline(_C["position"]["max_km"], color="k", lw=0.5, ls="--")
    ax[1].axhline(_C["attitude"]["max_rad"], color="k", lw=0.5, ls="--")
    ax[2].axhline(_C["length"]["tol_m"], color="k", lw=0.5, ls="--")
    ax[0].set_ylabel("|r - r_L2| [km]")
    ax[1].set_ylabel("max(|alpha|, |beta|) [rad]")
    ax[2].set_ylabel("|Ld - 35 m| [m]")
    ax[2].set_xlabel("t [days]")
    ax[0].legend(fontsize=8)
    ax[0].set_title("paper-tuned.json: theta-D against its LQR part and SDRE (batch closed loop)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_study(out: Path, *, window_days: float = 2.0, jobs: int = 2, quiet: bool = False,
              skip_sil: bool = False) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    doc = json.loads(DEFAULT.read_text())
    result: dict[str, Any] = {"default": str(DEFAULT), "paper": str(PAPER)}

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        # the long SDRE batch first, in the background, while the SIL runs go
        futs_cmp = {n: pool.submit(_batch_case, doc, n, ov, out / "compare")
                    for n, ov in design.COMPARE.items()}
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
        futs_sw = {n: pool.submit(_batch_case, doc, n, ov, out / "sweep")
                   for n, ov in design.SWEEP.items()}
        futs_mm = {n: pool.submit(_batch_case, doc, n, ov, out / "mismatch")
                   for n, ov in design.MISMATCH.items()}
        sweep = [futs_sw[n].result() for n in design.SWEEP]
        mismatch = [futs_mm[n].result() for n in design.MISMATCH]
        compare = [futs_cmp[n].result() for n in design.COMPARE]

    bound = design.thrust_lower_bound(load_scenario(DEFAULT))
    result.update({"sil": {k: {kk: v.get(kk) for kk in ("run_dir", "status", "claims",
                                                        "metrics", "accuracy", "rc")}
                           for k, v in sil.items()},
                   "sweep": sweep, "mismatch": mismatch, "compare": compare,
                   "thrust_bound": asdict(bound),
                   "bryson_scales": design.BRYSON_SCALES,
                   "wall_s": time.monotonic() - t_start})
    fig = _figure(compare, out / "compare.png")
    (out / "study.json").write_text(json.dumps(result, indent=1, default=report._json_default))

    L = ["# Paper study: the printed design and the sound default design", ""]
    L.append(f"Made by `python -m ctfsil study` (`make run`) in {result['wall_s']:.0f} s; "
             f"folder `{out}`. Design: docs/design.md.")
    L.append("")
    L.append("## Claims side by side (SIL over LCM, lockstep)")
    L.append("")
    if sil:
        order = ["paper.json (printed weights)", "paper-tuned.json (Debye 20 m)",
                 "paper-tuned.json (Debye 30 m)"]
        L += _claims_table([(k, sil[k]) for k in order if k in sil])
        L.append("")
        tuned = sil.get("paper-tuned.json (Debye 20 m)")
        L.append(f"Claims part of the exit status (docs/claims.md §1): every physical verdict of "
                 f"paper-tuned.json (Debye 20 m) reproduced: "
                 f"**{'yes' if tuned and claims_pass(tuned['claims']) else 'NO'}**; the strict "
                 f"verdicts are reported, not required.")
        L.append("")
        L.append(f"The thrust bound: from this start the unstable L2 mode (eigenvalue "
                 f"{bound.lam:.4f} per unit time, doubling in {bound.doubling_days:.2f} days) "
                 f"needs at least {bound.per_axis_N * 1e3:.3f} mN per axis at t = 0 with any "
                 f"controller (ctfsil.design.thrust_lower_bound); the paper's start with "
                 f"non-dimensional rates needs far more (paper.json's report).")
        for k, v in sil.items():
            L.append(f"- {k}: report `{v['run_dir']}/report.md`, status {v['status']}")
        L.append("")
    L.append("## Sweep: the default weights on nearby plants (batch closed loop)")
    L.append("")
    L.append(f"Converged: the physical verdicts of the paper's three convergence claims "
             f"(docs/claims.md): position within {_C['position']['max_km']:.3g} km from day 30 "
             f"on, both angles within {_C['attitude']['max_rad']:g} rad and Ld within "
             f"{_C['length']['tol_m']:g} m of 35 m after one period. "
             "The Debye length is set in the plant and in the flight software's charge law.")
    L.append("")
    L += _metrics_table(sweep)
    L.append("")
    L.append(f"All converging: **{'yes' if all(r.get('converged') for r in sweep) else 'NO'}**")
    L.append("")
    L.append("For information, a model error of the charge law (plant Debye length differs from "
             "the assumed 20 m): the Coulomb force is off by the ratio of the Debye factors, "
             "the length loop's stiffness with it, so the SRP length response scales.")
    L.append("")
    L += _metrics_table(mismatch)
    L.append("")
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
    p = out / "study.md"
    p.write_text("\n".join(L))
    return p


def cmd_study(a: argparse.Namespace) -> int:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = Path(a.out) if a.out else Path(a.runs_dir) / f"study-{stamp}"
    p = run_study(out, window_days=a.window_days, jobs=a.jobs, quiet=a.quiet,
                  skip_sil=a.skip_sil)
    print(p.read_text())
    print(f"study: {p}")
    js = json.loads((out / "study.json").read_text())
    ok = all(r.get("converged") for r in js["sweep"])
    tuned = js["sil"].get("paper-tuned.json (Debye 20 m)")
    if tuned or not a.skip_sil:  # the claims of the default scenario (docs/claims.md §1)
        ok = ok and claims_pass((tuned or {}).get("claims") or [])
    return 0 if ok else 1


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
