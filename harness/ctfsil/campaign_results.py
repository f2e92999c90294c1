"""A campaign's results: the results table (results.parquet or results.csv), the kept
histories (histories.npz), the statistics (`summarize`, `is_success`), the plots and
summary.md."""

from __future__ import annotations

import csv
import json
import math
import os
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import transient
from .campaign_spec import HIST_KEYS, STATUSES, Spec, _is_num, metric_names, scenario_of
from .figures import hours, log_time
from .paths import repo_relative


def _flat_applied(spec: Spec, applied: Mapping[str, Any]) -> dict[str, float]:
    """p.<key> (scalar keys) or p.<key>[i] (vector keys) columns of the applied values."""
    cols: dict[str, float] = {}
    for d in spec.dispersions:
        v = applied.get(d.path)
        if isinstance(v, list):
            for i, x in enumerate(v):
                cols[f"p.{d.path}[{i}]"] = float(x)
        else:
            cols[f"p.{d.path}"] = float("nan") if v is None else float(v)
    return cols


def _kept(spec: Spec) -> list[str]:
    return spec.metrics if spec.metrics is not None else metric_names()


def _rows(recs: Sequence[Mapping[str, Any]], spec: Spec) -> list[dict[str, Any]]:
    rows = []
    for r in recs:
        row = {"run_id": r["run_id"], "status": r["status"],
               "success": bool(is_success(r, spec)),
               "exit_status": -1 if r.get("exit_status") is None else int(r["exit_status"]),
               "reason": str(r.get("reason", ""))}
        row.update(_flat_applied(spec, r.get("applied", {})))
        row["applied_json"] = json.dumps(r.get("applied", {}))
        row["sets_json"] = json.dumps(r.get("sets", []))
        for m in _kept(spec):
            v = r.get(m)
            row[m] = float(v) if _is_num(v) or (isinstance(v, float)) else float("nan")
        rows.append(row)
    return rows


def write_results(out: Path, recs: Sequence[Mapping[str, Any]], spec: Spec) -> Path:
    """results.parquet (pyarrow) or results.csv: one row per run."""
    rows = _rows(recs, spec)
    try:
        import pyarrow as pa  # noqa: PLC0415 - pyarrow is optional (results.csv without it)
        import pyarrow.parquet as pq  # noqa: PLC0415 - pyarrow is optional (results.csv without it)
    except ImportError:

        p = out / "results.csv"
        with p.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["run_id"])
            w.writeheader()
            for row in rows:
                w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
        return p
    p = out / "results.parquet"
    pq.write_table(pa.Table.from_pylist(rows), p)
    return p


def read_results(folder: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of results.parquet or results.csv of a campaign folder."""
    folder = Path(folder)
    if (folder / "results.parquet").exists():
        import pyarrow.parquet as pq  # noqa: PLC0415 - pyarrow is optional (results.csv without it)

        return pq.read_table(folder / "results.parquet").to_pylist()

    with (folder / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        for k, v in row.items():
            if k in ("status", "reason", "applied_json", "sets_json"):
                continue
            try:
                row[k] = int(v) if k in ("run_id", "exit_status") else float(v)
            except ValueError:
                row[k] = v == "True" if v in ("True", "False") else v
    return rows


def write_histories(path: Path, hists: Mapping[int, Mapping[str, np.ndarray]], n: int) -> None:
    """histories.npz: run_id (R,), t_days and each HIST_KEYS as (R, K) padded with NaN."""
    ids = sorted(hists)
    K = max(len(hists[i]["t_days"]) for i in ids)
    arrs: dict[str, np.ndarray] = {"run_id": np.asarray(ids)}
    for k in ("t_days",) + HIST_KEYS:
        a = np.full((len(ids), K), np.nan)
        for j, i in enumerate(ids):
            v = hists[i][k]
            a[j, :len(v)] = v
        arrs[k] = a
    np.savez_compressed(path, **arrs)


def _jdefault(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


# --- statistics -------------------------------------------------------------------------------

PCTS = (1, 5, 50, 95, 99)


def is_success(r: Mapping[str, Any], spec: Spec) -> bool:
    """Ended normally (status ok) and meets the file's success criteria."""
    if r.get("status") != "ok":
        return False
    for m, c in spec.success.items():
        v = r.get(m)
        if not _is_num(v):
            return False
        if "max" in c and not v <= c["max"]:
            return False
        if "min" in c and not v >= c["min"]:
            return False
        if "abs_max" in c and not abs(v) <= c["abs_max"]:
            return False
    return True


def summarize(recs: Sequence[Mapping[str, Any]], spec: Spec) -> dict[str, Any]:
    """Success rate, counts per status and, for each kept metric, n (finite values), mean,
    std, min, percentiles PCTS and max over the runs that ended normally or at a guard."""
    n = len(recs)
    counts = {s: sum(1 for r in recs if r.get("status") == s) for s in STATUSES}
    ok = [r for r in recs if r.get("status") in ("ok", "guard")]
    stats: dict[str, Any] = {}
    for m in _kept(spec):
        a = np.asarray([r.get(m) for r in ok if _is_num(r.get(m))], dtype=float)
        if a.size == 0:
            stats[m] = {"n": 0}
            continue
        s = {"n": int(a.size), "mean": float(np.mean(a)), "std": float(np.std(a)),
             "min": float(np.min(a))}
        for p in PCTS:
            s[f"p{p}"] = float(np.percentile(a, p))
        s["max"] = float(np.max(a))
        stats[m] = s
    succ = sum(1 for r in recs if is_success(r, spec))
    return {"runs": n, "status_counts": counts, "success": succ,
            "success_rate": succ / n if n else float("nan"), "criteria": spec.success,
            "metrics": stats}


# --- plots ------------------------------------------------------------------------------------

HIST_PLOT = ("final_pos_err_m", "final_ld_err_m", "final_angle_rad", "max_thrust_N",
             "impulse_Ns", "max_torque_Nm", "settle_angles_days", "settle_length_days",
             "limited_steps", "Ld_overshoot_m", "alpha_peak_rad", "beta_peak_rad")
SCATTER_PLOT = ("final_pos_err_m", "final_ld_err_m", "final_angle_rad")


def _plt():
    import matplotlib  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - matplotlib is slow to import and only the figures need it

    return plt


def make_plots(out: Path, recs: Sequence[Mapping[str, Any]], spec: Spec,
               hists: Mapping[int, Mapping[str, np.ndarray]],
               target_Ld_m: float | None = None) -> list[tuple[str, str]]:
    """histograms.png, scatter_<metric>.png (final errors against each dispersed parameter
    component), envelope.png (percentile bands of the kept time histories on the log-time
    axis, with the target length when given). Returns (file, caption) pairs."""
    plt = _plt()
    figs: list[tuple[str, str]] = []
    if target_Ld_m is None:
        try:
            target_Ld_m = float(scenario_of(spec, {}).target.Ld_m)
        except Exception:  # noqa: BLE001 - the envelope is drawn without the target line
            target_Ld_m = None
    done = [r for r in recs if r.get("status") in ("ok", "guard")]
    kept = _kept(spec)
    hm = [m for m in HIST_PLOT if m in kept]
    if hm and done:
        nc = 3
        nr = int(math.ceil(len(hm) / nc))
        fig, axs = plt.subplots(nr, nc, figsize=(4.2 * nc, 3.0 * nr), squeeze=False)
        for ax, m in zip(axs.flat, hm):
            a = np.asarray([r[m] for r in done if _is_num(r.get(m))], dtype=float)
            if a.size:
                ax.hist(a, bins=min(40, max(5, a.size // 10)), color="C0", alpha=0.8)
                for p, ls in ((5, ":"), (50, "-"), (95, ":")):
                    ax.axvline(np.percentile(a, p), color="k", ls=ls, lw=0.8)
            ax.set_title(f"{m} (n={a.size})", fontsize=9)
            ax.tick_params(labelsize=7)
        for ax in list(axs.flat)[len(hm):]:
            ax.axis("off")
        fig.suptitle(f"{spec.name}: {len(recs)} runs (lines: 5, 50, 95 %)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "histograms.png", dpi=90)
        plt.close(fig)
        figs.append(("histograms.png", "histograms of the key metrics over the runs that ran "
                     "(ok or guard), with the 5/50/95 % percentiles"))
    rows = _rows(recs, spec)
    # the dispersed parameter components that vary (not a same_as copy, not constant)
    copies = {d.path for d in spec.dispersions if d.dist == "same_as"}
    pcols = [k for k in (rows[0] if rows else {}) if k.startswith("p.")
             and k[2:].split("[")[0] not in copies
             and len({row[k] for row in rows if _is_num(row[k])}) > 1]
    if pcols and done:
        for m in [m for m in SCATTER_PLOT if m in kept]:
            nc = min(4, len(pcols))
            nr = int(math.ceil(len(pcols) / nc))
            fig, axs = plt.subplots(nr, nc, figsize=(3.6 * nc, 2.8 * nr), squeeze=False)
            for ax, pc in zip(axs.flat, pcols):
                for st, col in (("ok", "C0"), ("guard", "C3")):
                    xs = [row[pc] for row in rows if row["status"] == st]
                    ys = [row[m] for row in rows if row["status"] == st]
                    if xs:
                        ax.plot(xs, ys, ".", ms=3, color=col, label=st)
                ax.set_xlabel(pc[2:], fontsize=8)
                ax.set_ylabel(m, fontsize=8)
                ax.tick_params(labelsize=7)
            for ax in list(axs.flat)[len(pcols):]:
                ax.axis("off")
            fig.suptitle(f"{spec.name}: {m} against the dispersed parameters", fontsize=10)
            fig.tight_layout()
            fig.savefig(out / f"scatter_{m}.png", dpi=90)
            plt.close(fig)
            figs.append((f"scatter_{m}.png", f"{m} of each run against each dispersed "
                         "parameter (blue: ended normally, red: guard stop)"))
    if hists:
        ids = sorted(hists)
        K = max(len(hists[i]["t_days"]) for i in ids)
        longest = max(ids, key=lambda i: len(hists[i]["t_days"]))
        t = hists[longest]["t_days"]
        fig, axs = plt.subplots(2, 2, figsize=(11, 6.5))
        units = {"pos_err_km": "km", "alpha": "rad", "beta": "rad", "Ld_m": "m"}
        for ax, k in zip(axs.flat, HIST_KEYS):
            a = np.full((len(ids), K), np.nan)
            for j, i in enumerate(ids):
                a[j, :len(hists[i][k])] = hists[i][k]
            with np.errstate(all="ignore"):

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    lo, p5, p50, p95, hi = np.nanpercentile(a, [0, 5, 50, 95, 100], axis=0)
            th = hours(t)  # the log-time axis of every time history (figures.log_time)
            ax.fill_between(th, lo, hi, color="C0", alpha=0.15, label="min-max")
            ax.fill_between(th, p5, p95, color="C0", alpha=0.35, label="5-95 %")
            ax.plot(th, p50, color="C0", lw=1.2, label="median")
            if k == "Ld_m" and _is_num(target_Ld_m):
                ax.axhline(float(target_Ld_m), color="k", lw=0.6, ls=":", label="target")
            ax.set_title(f"{k} [{units[k]}]", fontsize=9)
            log_time(ax, th)
            ax.xaxis.label.set_fontsize(8)
            ax.tick_params(labelsize=7)
            if k == "pos_err_km":
                ax.set_yscale("log")
        axs.flat[0].legend(fontsize=7)
        fig.suptitle(f"{spec.name}: envelope of {len(ids)} runs (every "
                     f"{spec.history_every} control steps)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "envelope.png", dpi=90)
        plt.close(fig)
        figs.append(("envelope.png", "envelope of the time histories (position error from L2, "
                     "alpha, beta, Ld) on a log-time axis (the transient in the first hours): "
                     "median, 5-95 % band, min-max band"))
    return figs


def transient_markdown(summ: Mapping[str, Any]) -> list[str]:
    """The transient metrics' distributions (ctfsil.transient, docs/claims.md §9): the
    length overshoot, the angle peaks, the settling times and the first-day peaks."""
    rows = [(m, summ["metrics"][m]) for m in transient.KEYS if m in summ.get("metrics", {})]
    if not rows:
        return []
    L = ["## Transient (ctfsil.transient, docs/claims.md §9)", "",
         "The reconfiguration's first hours over the runs that ran (ok or guard): Ld's extremes "
         "and overshoot over the target, the angles' peaks after the start, the settling times "
         "to the claims' strict bands (hours from the start; n counts the runs that settle) "
         "and the first day's peaks.", "",
         "| metric | n | p50 | p95 | p99 | max |", "|---|---|---|---|---|---|"]
    for m, s in rows:
        L.append(f"| {m} | {s.get('n', 0)} | " + " | ".join(
            _g(s.get(k)) for k in ("p50", "p95", "p99", "max")) + " |")
    return L + [""]


def _g(v: Any) -> str:
    return f"{v:.4g}" if _is_num(v) else "n/a"


def summary_markdown(info: Mapping[str, Any], summ: Mapping[str, Any], spec: Spec,
                     figs: Sequence[tuple[str, str]]) -> str:
    L = [f"# Campaign {spec.name}", ""]
    if spec.description:
        L += [spec.description, ""]
    L += [f"- file: `{spec.file}`; base scenario `{repo_relative(spec.scenario)}`; "
          f"seed {spec.seed}",
          f"- runs: {info['runs']} (of {info['runs_in_spec']} in the file) on "
          f"{info['workers']} workers ({info['scheduler']})",
          f"- wall time {info['wall_s']:.1f} s (+ {info['setup_s']:.1f} s cluster start), "
          f"throughput {info['throughput_runs_per_s']:.3f} runs/s, per-run wall mean "
          f"{_g(info['per_run_wall_s']['mean'])} s",
          f"- fixed overrides: `{json.dumps(spec.overrides)}`",
          "- dispersions: " + "; ".join(
              f"`{d.path}` {d.dist} ({d.apply})" for d in spec.dispersions), "",
          f"Success: {summ['success']} of {summ['runs']} "
          f"({100 * summ['success_rate']:.1f} %); criteria: status ok"
          + "".join(f", {m} {' '.join(f'{k} {v:g}' for k, v in c.items())}"
                    for m, c in spec.success.items()),
          "",
          "Status counts: " + ", ".join(f"{k} {v}" for k, v in summ["status_counts"].items()),
          "", "| metric | n | mean | min | p1 | p5 | p50 | p95 | p99 | max |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for m, s in summ["metrics"].items():
        if not s.get("n"):
            L.append(f"| {m} | 0 | | | | | | | | |")
            continue
        L.append(f"| {m} | {s['n']} | " + " | ".join(
            _g(s[k]) for k in ("mean", "min", "p1", "p5", "p50", "p95", "p99", "max")) + " |")
    L.append("")
    L += transient_markdown(summ)
    for f, cap in figs:
        L += [f"![{f}]({f})", "", f"*{cap}*", ""]
    return "\n".join(L) + "\n"


