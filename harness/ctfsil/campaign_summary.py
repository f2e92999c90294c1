"""A campaign's overview (docs/montecarlo.md §The overview): from its folder's results.jsonl,
the claims each run reproduces (the criteria of ctfsil.claims, strict and physical verdicts,
docs/claims.md §1), the distribution of every numeric metric the runs record (whatever
metrics the records carry: none is listed here) with the run at each extreme, and the worst
runs with the command that re-runs each alone (`python -m ctfsil campaign rerun DIR ID`,
which compares the new record with the recorded one).

    python -m ctfsil campaign summary RESULTS_DIR      # writes overview.json, overview.md
"""

from __future__ import annotations

import json
import math
import os
import shlex
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .claims import CRITERIA
from .campaign_results import PCTS, _jdefault

# record fields that are numbers but not metrics of the run
NOT_METRICS = ("run_id", "exit_status", "worker_pid")
RAN = ("ok", "guard")  # the runs whose metrics are statistics (as summary.json's)
VERDICTS = ("reproduced", "NOT reproduced", "not physically possible", "not evaluated")
WORST = 10  # worst runs listed with their re-run command


def read_jsonl(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The records of a results.jsonl (NaN as json.dumps writes it), in run_id order."""
    recs = [json.loads(ln) for ln in Path(path).read_text().splitlines() if ln.strip()]
    return sorted(recs, key=lambda r: int(r["run_id"]))


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def numeric_metrics(recs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every key with a number in some record (NOT_METRICS aside), in first-seen order."""
    seen: dict[str, None] = {}
    for r in recs:
        for k, v in r.items():
            if k not in NOT_METRICS and not k.startswith("_") and _num(v):
                seen.setdefault(k, None)
    return list(seen)


def distributions(recs: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per numeric metric over the runs that ran (RAN): n (finite values), n_nonfinite, mean,
    std (population), min, the percentiles PCTS, max and the run_id of the min and the max."""
    ran = [r for r in recs if r.get("status") in RAN]
    out: dict[str, dict[str, Any]] = {}
    for m in numeric_metrics(recs):
        ids = np.asarray([int(r["run_id"]) for r in ran], dtype=np.int64)
        a = np.asarray([r[m] if _num(r.get(m)) else math.nan for r in ran], dtype=float)
        fin = np.isfinite(a)
        s: dict[str, Any] = {"n": int(fin.sum()), "n_nonfinite": int((~fin).sum())}
        if fin.any():
            v, vi = a[fin], ids[fin]
            s.update(mean=float(np.mean(v)), std=float(np.std(v)), min=float(np.min(v)))
            s.update({f"p{p}": float(q) for p, q in zip(PCTS, np.percentile(v, PCTS))})
            s.update(max=float(np.max(v)), min_run=int(vi[np.argmin(v)]),
                     max_run=int(vi[np.argmax(v)]))
        out[m] = s
    return out


def claim_counts(recs: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per claim of ctfsil.claims.CRITERIA: the number of runs of each strict and physical
    verdict ("no verdict": a run without claims, one that did not run) and the run_ids whose
    physical verdict is not "reproduced"."""
    out: dict[str, dict[str, Any]] = {}
    for key in CRITERIA:
        strict = {v: 0 for v in VERDICTS} | {"no verdict": 0}
        phys = {v: 0 for v in VERDICTS} | {"no verdict": 0}
        missed: list[int] = []
        for r in recs:
            c = (r.get("claims") or {}).get(key)
            if c is None:
                strict["no verdict"] += 1
                phys["no verdict"] += 1
                missed.append(int(r["run_id"]))
                continue
            strict[c["verdict"]] = strict.get(c["verdict"], 0) + 1
            phys[c["physical_verdict"]] = phys.get(c["physical_verdict"], 0) + 1
            if c["physical_verdict"] != "reproduced":
                missed.append(int(r["run_id"]))
        out[key] = {"ref": CRITERIA[key].get("ref", ""), "strict": strict, "physical": phys,
                    "physical_missed_runs": missed}
    return out


def _missed(r: Mapping[str, Any]) -> list[str]:
    """The claims whose physical verdict a record does not reproduce (all without claims)."""
    cl = r.get("claims") or {}
    return [k for k in CRITERIA if (cl.get(k) or {}).get("physical_verdict") != "reproduced"]


def worst_runs(recs: Sequence[Mapping[str, Any]], k: int = WORST) -> list[dict[str, Any]]:
    """The k worst runs: not ended normally first, then the most claims missed (physical
    verdicts), then the largest final position error; each with its status, reason, the
    missed claims and its final position error."""
    def fpe(r: Mapping[str, Any]) -> float:
        v = r.get("final_pos_err_m")
        return float(v) if _num(v) and math.isfinite(v) else math.inf

    order = sorted(recs, key=lambda r: (r.get("status") != "ok", len(_missed(r)), fpe(r),
                                        -int(r["run_id"])), reverse=True)
    return [{"run_id": int(r["run_id"]), "status": r.get("status"),
             "reason": str(r.get("reason") or "").splitlines()[0][:200] if r.get("reason")
             else "", "claims_missed": _missed(r),
             "final_pos_err_m": r.get("final_pos_err_m")} for r in order[:k]]


def rerun_command(folder: str | os.PathLike, run_id: int) -> str:
    return f"python -m ctfsil campaign rerun {shlex.quote(str(folder))} {int(run_id)}"


def overview(folder: str | os.PathLike) -> dict[str, Any]:
    """The overview of a campaign folder (campaign.json, results.jsonl)."""
    folder = Path(folder)
    info = json.loads((folder / "campaign.json").read_text())
    recs = read_jsonl(folder / "results.jsonl")
    counts: dict[str, int] = {}
    for r in recs:
        counts[str(r.get("status"))] = counts.get(str(r.get("status")), 0) + 1
    worst = worst_runs(recs)
    for w in worst:
        w["rerun"] = rerun_command(folder, w["run_id"])
    passed = sum(1 for r in recs if r.get("claims_pass") == 1)
    return {"name": info.get("name"), "runs": len(recs), "status_counts": counts,
            "claims_pass": passed, "claims": claim_counts(recs),
            "criteria": {k: {"strict": c.get("strict", ""), "physical": c.get("physical", "")}
                         for k, c in CRITERIA.items()},
            "metrics": distributions(recs), "worst_runs": worst,
            "wall_s": info.get("wall_s"), "workers": info.get("workers"),
            "per_run_wall_s": info.get("per_run_wall_s")}


def _g(v: Any) -> str:
    return f"{v:.4g}" if _num(v) and math.isfinite(v) else "n/a"


def _ids(ids: Sequence[int], k: int = 12) -> str:
    return ", ".join(map(str, ids[:k])) + (f", ... ({len(ids)} runs)" if len(ids) > k else "")


def markdown(ov: Mapping[str, Any]) -> str:
    n = ov["runs"]
    L = [f"# Campaign {ov['name']}: overview", "",
         f"{n} runs; status " + ", ".join(f"{k} {v}" for k, v in ov["status_counts"].items())
         + f"; wall time {_g(ov['wall_s'])} s on {ov['workers']} workers, per-run wall mean "
         f"{_g((ov.get('per_run_wall_s') or {}).get('mean'))} s.", "",
         "## Claims per run", "",
         f"Runs whose every claim has the physical verdict \"reproduced\" (claims_pass, "
         f"docs/claims.md §1): **{ov['claims_pass']} of {n}**.", "",
         "| claim | ref | physical: reproduced | NOT reproduced | not evaluated | strict: "
         "reproduced | NOT reproduced | not physically possible | not evaluated | no verdict "
         "| runs missing it (physical) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, c in ov["claims"].items():
        p, s = c["physical"], c["strict"]
        L.append(f"| {key} | {c['ref']} | {p['reproduced']} | {p['NOT reproduced']} | "
                 f"{p['not evaluated']} | {s['reproduced']} | {s['NOT reproduced']} | "
                 f"{s['not physically possible']} | {s['not evaluated']} | "
                 f"{p['no verdict']} | {_ids(c['physical_missed_runs'])} |")
    L += ["", "Criteria (ctfsil.claims.CRITERIA):", ""]
    for key, c in ov["criteria"].items():
        L.append(f"- {key}: strict: {c['strict']}; physical: {c['physical']}")
    L += ["", "## Every numeric metric", "",
          "Over the runs that ran (ok or guard); n: finite values; the run at the min and at "
          "the max in brackets (re-run it with the command below).", "",
          "| metric | n | non-finite | mean | std | min (run) | "
          + " | ".join(f"p{p}" for p in PCTS) + " | max (run) |",
          "|---|---|---|---|---|---|" + "---|" * len(PCTS) + "---|"]
    for m, s in ov["metrics"].items():
        if not s["n"]:
            L.append(f"| {m} | 0 | {s['n_nonfinite']} | | | | " + "| " * len(PCTS) + "|")
            continue
        L.append(f"| {m} | {s['n']} | {s['n_nonfinite']} | {_g(s['mean'])} | {_g(s['std'])} "
                 f"| {_g(s['min'])} ({s['min_run']}) | "
                 + " | ".join(_g(s[f"p{p}"]) for p in PCTS)
                 + f" | {_g(s['max'])} ({s['max_run']}) |")
    L += ["", "## Worst runs", "",
          "Not ended normally first, then the most claims missed (physical verdicts), then "
          "the largest final position error. Each command re-runs the run alone and exits 0 "
          "when its record equals the recorded one bit for bit.", "",
          "| run | status | claims missed | final_pos_err_m | re-run |", "|---|---|---|---|---|"]
    for w in ov["worst_runs"]:
        st = w["status"] + (f" ({w['reason']})" if w["reason"] and w["status"] != "ok" else "")
        L.append(f"| {w['run_id']} | {st} | {', '.join(w['claims_missed']) or '-'} | "
                 f"{_g(w['final_pos_err_m'])} | `{w['rerun']}` |")
    return "\n".join(L) + "\n"


def write(folder: str | os.PathLike) -> dict[str, Any]:
    """overview.json and overview.md in the campaign folder; returns the overview."""
    folder = Path(folder)
    ov = overview(folder)
    (folder / "overview.json").write_text(json.dumps(ov, indent=1, default=_jdefault) + "\n")
    (folder / "overview.md").write_text(markdown(ov))
    return ov
