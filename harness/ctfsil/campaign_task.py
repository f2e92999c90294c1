"""One campaign run, the task a Dask worker executes (`run_one`): one `ctf-batch run` in a
temporary folder, whose history gives the report's metrics (ctfsil.report.histories + metrics +
evaluate_claims) and the transient metrics (ctfsil.transient), to which the batch runner's own
summary and the mode-change counts of the history are added. A run that fails (bad value,
guard stop, timeout, exception) is a result with its status, never a crash."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import batch, design, report, transient
from .campaign_spec import (
    BATCH_KEYS,
    HIST_KEYS,
    Spec,
    _is_num,
    metric_names,
    parse_spec,
    scenario_of,
)
from .codes import FLAG_INPUT_ERROR, FLAG_STALE_INPUT, MODE_HOLD, MODE_SAFE
from .study import claims_pass

# --- one run (on a worker) --------------------------------------------------------------------


def mode_counts(mode: np.ndarray, flags: np.ndarray) -> dict[str, int]:
    """Mode changes of the history's mode column (the flight application's mode: 0 nominal,
    1 hold, 2 safe) and flag counts."""
    mode = np.asarray(mode, dtype=float)
    flags = np.asarray(flags).astype(np.int64)
    safe = mode == MODE_SAFE
    return {"mode_changes": int(np.count_nonzero(mode[1:] != mode[:-1])) if mode.size else 0,
            "safe_entries": int(np.count_nonzero(safe[1:] & ~safe[:-1])
                                + (1 if safe.size and safe[0] else 0)),
            "safe_steps_hist": int(np.count_nonzero(safe)),
            "hold_steps_hist": int(np.count_nonzero(mode == MODE_HOLD)),
            "stale_steps": int(np.count_nonzero(flags & FLAG_STALE_INPUT)),
            "input_error_steps": int(np.count_nonzero(flags & FLAG_INPUT_ERROR))}


def _claims(h: Mapping[str, np.ndarray], scn: Any, stopped: str | None) -> list:
    """The claims of a run under both readings, as the study's batch cases evaluate them
    (docs/claims.md §1): with the hold forces along the history and the thrust bounds of the
    scenario, so that the physical readings are evaluated; without the bound (its design
    cannot be made for this scenario) those readings are not evaluated."""
    hh = dict(h)
    kw: dict[str, Any] = {}
    try:
        bound = design.thrust_lower_bound(scn)
    except (np.linalg.LinAlgError, ValueError):
        bound = None
    if bound is not None:
        hh.update(report.hold_histories(h, scn))
        kw = {"thrust_bound_N": bound.per_axis_N,
              "thrust_catch_N": bound.catch_N(report.CRITERIA["thrust_max"]["catch_days"])}
    return report.evaluate_claims(hh, target_Ld_m=scn.target.Ld_m, stopped=stopped,
                                  planned_days=scn.sim.duration_days,
                                  limits=report.scenario_limits(scn), **kw)


def _spec_of(task: Mapping[str, Any]) -> Spec:
    """The campaign of a task sent as plain data (ctfsil.campaign_remote): its file as read
    (spec_doc, spec_file) with the base scenario at the task's path on this machine."""
    return parse_spec({**task["spec_doc"], "scenario": str(task["scenario"])},
                      str(task["spec_file"]))


def _nan_metrics() -> dict[str, float]:
    return {k: float("nan") for k in metric_names()}


def run_one(task: Mapping[str, Any]) -> dict[str, Any]:
    """One run: `ctf-batch run` with the task's --set strings in a temporary folder, then the
    metrics. Never raises: a failure is a result with status invalid/guard/timeout/error.
    task: run_id, scenario, sets, applied, binary, history_every, timeout_s and the campaign
    (for scenario_of): spec_obj (a Spec) or spec_doc and spec_file (the file as read, sent
    as plain data by ctfsil.campaign_remote). Returns the result record."""
    rid = int(task["run_id"])
    rec: dict[str, Any] = {"run_id": rid, "status": "error", "exit_status": None, "reason": "",
                           "applied": task["applied"], "sets": list(task["sets"]),
                           "worker_pid": os.getpid()}
    rec.update(_nan_metrics())
    hist: dict[str, np.ndarray] | None = None
    t0 = time.perf_counter()
    tmp = tempfile.mkdtemp(prefix=f"ctf-mc-{rid}-")
    try:
        hpath, mpath = Path(tmp) / "h.bin", Path(tmp) / "m.json"
        argv = [str(task["binary"]), "run", "--scenario", str(task["scenario"])]
        for s in task["sets"]:
            argv += ["--set", s]
        argv += ["--history", str(hpath), "--every", "1", "--metrics-json", str(mpath)]
        try:
            r = subprocess.run(argv, capture_output=True, text=True,
                               timeout=float(task["timeout_s"]))
        except subprocess.TimeoutExpired:
            rec.update(status="timeout", reason=f"no end within {task['timeout_s']:g} s")
            return rec
        rec["exit_status"] = r.returncode
        lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
        summary = json.loads(lines[-1]) if lines else {}
        rec["reason"] = summary.get("reason", "") or r.stderr.strip()[-300:]
        if _is_num(summary.get("wall_s")):
            rec["batch_wall_s"] = summary["wall_s"]  # ctf-batch's own loop time
        exit_ = summary.get("exit", "")
        if r.returncode == 2 or exit_ == "usage":
            rec["status"] = "invalid"
            return rec
        if r.returncode not in (0, 4):
            rec["status"] = "error"
            return rec
        rec["status"] = "ok" if r.returncode == 0 else "guard"
        bm = json.loads(mpath.read_text()) if mpath.exists() else {}
        for k in BATCH_KEYS:
            if k in bm:
                rec[k] = bm[k]
        if _is_num(bm.get("final_alpha_rad")) and _is_num(bm.get("final_beta_rad")):
            rec["final_angle_rad"] = max(abs(bm["final_alpha_rad"]), abs(bm["final_beta_rad"]))
        hraw = batch.read_history(hpath)
        spec = task["spec_obj"] if "spec_obj" in task else _spec_of(task)
        scn = scenario_of(spec, task["applied"])
        log = batch.HistoryLog(hraw)
        h = report.histories(log, scn)
        rec.update(report.metrics(h, target_Ld_m=scn.target.Ld_m))
        rec.update(transient.metrics(h, target_Ld_m=scn.target.Ld_m))
        rec.update(mode_counts(hraw["mode"], hraw["flags"]))
        claims = _claims(h, scn, rec["reason"] if rec["status"] == "guard" else None)
        rec["claims_reproduced"] = sum(1 for c in claims if c.reproduced)
        rec["claims_evaluated"] = sum(1 for c in claims if c.reproduced is not None)
        # the physical verdicts decide whether a run reproduces the paper (docs/claims.md §1)
        rec["claims_physical_reproduced"] = sum(1 for c in claims if c.physical_reproduced)
        cds = [report.claim_dict(c) for c in claims]
        rec["claims_pass"] = int(claims_pass(cds))
        rec["claims"] = {c["key"]: {"verdict": c["verdict"],
                                    "physical_verdict": c["physical_verdict"]} for c in cds}
        every = int(task["history_every"])
        if every > 0:
            hist = {k: np.asarray(h[k], dtype=float)[::every] for k in ("t_days",) + HIST_KEYS}
    except Exception as e:  # noqa: BLE001 - a failed run is a result
        rec.update(status="error", reason=f"{type(e).__name__}: {e} | "
                   + traceback.format_exc(limit=3).replace("\n", " ")[-400:])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        rec["wall_s"] = time.perf_counter() - t0
    if hist is not None:
        rec["_history"] = hist
    return rec


