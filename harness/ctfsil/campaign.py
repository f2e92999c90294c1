"""Monte Carlo campaigns: dispersed `ctf-batch` runs on Dask, statistics and plots.

    python -m ctfsil campaign FILE [--workers N | --scheduler ADDR] [--out DIR] [--runs N]
    python -m ctfsil campaign rerun RESULTS_DIR RUN_ID      # one run alone, compared
    python -m ctfsil campaign scaling FILE --runs N --workers-list 1 2 [--out DIR]

A campaign file (JSON, docs/montecarlo.md) names a base scenario, the number of runs, a seed,
fixed overrides and dispersions per scenario key path. `load_spec` validates it (errors name
the file, the key, the value and what was expected); `draw` turns it into one list of
`--set key=value` overrides per run (numpy PCG64 from the seed, keys in file order); each run
is one `ctf-batch run` (plant + flight software in one process, batch/) in a temporary
folder on a Dask worker (`run_one`), whose history gives the report's metrics
(ctfsil.report.histories + metrics + evaluate_claims), to which the batch runner's own
summary (final errors, maxima, impulse, limited/safe steps) and the mode-change counts of the
history are added. A run that fails (bad value, guard stop, timeout, exception) is a result
with its status, never a crash; every result is appended to results.jsonl as it arrives.

Outputs in the campaign folder: results.jsonl (one JSON object per run as it finished),
results.parquet (pyarrow) or results.csv (one row per run: status, the applied values, the
exact --set strings, the metrics), histories.npz (decimated time histories, NaN-padded),
campaign.json (the spec, seed, versions, wall time, throughput), summary.json (success rate,
percentiles of each metric), histograms.png, scatter_<metric>.png, envelope.png, summary.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import batch, report
from .codes import FLAG_INPUT_ERROR, FLAG_STALE_INPUT, MODE_HOLD, MODE_SAFE
from .design import apply_overrides
from .paths import binary as _binary
from .progress import ProgressBar
from .scenario import ScenarioError, validate_scenario

__all__ = ["CampaignError", "Spec", "Dispersion", "load_spec", "parse_spec", "draw", "run_one",
           "run_campaign", "rerun", "summarize", "main"]


DISTS = ("uniform", "normal", "list", "choice", "same_as")
APPLY = ("value", "offset", "scale")
# the time histories kept per run (report.histories keys) and the envelope plot's panels
HIST_KEYS = ("pos_err_km", "alpha", "beta", "Ld_m")
# the batch runner's summary (--metrics-json) kept as metrics (ctf-batch run --help)
BATCH_KEYS = ("final_pos_err_m", "final_ld_err_m", "final_alpha_rad", "final_beta_rad",
              "max_thrust_N", "max_torque_Nm", "max_charge_C", "impulse_Ns", "limited_steps",
              "safe_steps", "steps")
TIMING_KEYS = ("wall_s", "batch_wall_s")  # wall-clock costs: not compared by rerun
STATUSES = ("ok", "guard", "invalid", "timeout", "error", "lost")


class CampaignError(ValueError):
    """A campaign file that cannot be used; str(err) names the file, key, value, expected."""

    def __init__(self, name: str, key: str, value: Any, expected: str, *,
                 shown: bool = False) -> None:
        self.name, self.key, self.value, self.expected = name, key, value, expected
        text = str(value) if shown else _show(value)  # shown: already JSON text
        super().__init__(f"campaign {name}: key {key}: value {text}: expected {expected}")


def _show(v: Any, limit: int = 80) -> str:
    if isinstance(v, str) and v.startswith("(") and v.endswith(")"):
        return v  # a description such as "(missing)"
    try:
        s = json.dumps(v, separators=(",", ":"))
    except (TypeError, ValueError):
        s = repr(v)
    return s if len(s) <= limit else s[: limit - 3] + "..."


# --- the campaign file ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Dispersion:
    """One dispersed key: `dist` with its parameters, each a scalar or one entry per axis
    (n = the length of the key's value, 1 for a scalar key)."""

    path: str
    dist: str
    apply: str
    n: int  # components (1: a scalar key)
    nominal: Any  # the base scenario's value
    params: dict[str, Any]


@dataclass
class Spec:
    file: str
    name: str
    scenario: str  # absolute path of the base scenario
    runs: int
    seed: int
    overrides: dict[str, Any]
    dispersions: list[Dispersion]
    history_every: int  # control steps between kept history samples; 0: no histories
    metrics: list[str] | None  # None: all
    success: dict[str, dict[str, float]]
    timeout_s: float
    description: str = ""
    doc: dict[str, Any] = field(default_factory=dict)  # the file as read

    def base_doc(self) -> dict[str, Any]:
        return json.loads(Path(self.scenario).read_text())


TOP_KEYS = {"name", "description", "scenario", "runs", "seed", "overrides", "dispersions",
            "history", "metrics", "success", "timeout_s"}


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _lookup(doc: Mapping[str, Any], path: str) -> tuple[bool, Any]:
    cur: Any = doc
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return False, None
        cur = cur[k]
    return True, cur


def _vec(name: str, key: str, v: Any, n: int, what: str) -> np.ndarray:
    """A parameter: a number (broadcast to n) or a list of n numbers."""
    if _is_num(v):
        return np.full(n, float(v))
    if isinstance(v, list) and len(v) == n and all(_is_num(x) for x in v):
        return np.asarray(v, dtype=float)
    raise CampaignError(name, key, v, f"{what}: a finite number or a list of {n} numbers")


def _dispersion(name: str, path: str, d: Any, base: Mapping[str, Any],
                fixed: Mapping[str, Any], earlier: Sequence[str]) -> Dispersion:
    key = f"dispersions.{path}"
    found, nominal = _lookup(base, path)
    if not found:
        raise CampaignError(name, key, "(not in the scenario)",
                            "a key path of the base scenario (e.g. srp.A1, initial.dpos_km)")
    if path in fixed:
        nominal = fixed[path]
    if isinstance(nominal, list):
        if not all(_is_num(x) for x in nominal):
            raise CampaignError(name, key, nominal, "a numeric key (number or numeric array)")
        n = len(nominal)
    elif _is_num(nominal):
        n = 1
    else:
        raise CampaignError(name, key, nominal, "a numeric key (number or numeric array)")
    if not isinstance(d, dict):
        raise CampaignError(name, key, d, 'an object such as {"dist": "uniform", "low": 1, '
                                          '"high": 2}')
    dist = d.get("dist", "(missing)")
    if dist not in DISTS:
        raise CampaignError(name, f"{key}.dist", dist, "one of " + ", ".join(DISTS))
    apply = d.get("apply", "value")
    if apply not in APPLY:
        raise CampaignError(name, f"{key}.apply", apply,
                            "value (the draw is the value), offset (nominal + draw) or "
                            "scale (nominal x draw)")
    allowed = {"dist", "apply"} | {"uniform": {"low", "high"}, "normal": {"mean", "sigma"},
                                   "list": {"values"}, "choice": {"values"},
                                   "same_as": {"key"}}[dist]
    for k in d:
        if k not in allowed:
            raise CampaignError(name, f"{key}.{k}", d[k],
                                f"no such parameter of {dist} (allowed: "
                                + ", ".join(sorted(allowed)) + ")")
    for k in sorted(allowed - {"apply", "dist"}):
        if k not in d and not (dist == "normal" and k == "mean"):
            raise CampaignError(name, f"{key}.{k}", "(missing)", f"the {k} of {dist}")
    p: dict[str, Any] = {}
    if dist == "uniform":
        lo = _vec(name, f"{key}.low", d["low"], n, "low")
        hi = _vec(name, f"{key}.high", d["high"], n, "high")
        if not np.all(hi >= lo):
            raise CampaignError(name, f"{key}.high", d["high"], f">= low ({_show(d['low'])})")
        p = {"low": lo, "high": hi}
    elif dist == "normal":
        default_mean = 0.0 if apply == "offset" else (1.0 if apply == "scale" else nominal)
        mu = _vec(name, f"{key}.mean", d.get("mean", default_mean), n, "mean")
        sg = _vec(name, f"{key}.sigma", d["sigma"], n, "sigma")
        if not np.all(sg >= 0.0):
            raise CampaignError(name, f"{key}.sigma", d["sigma"], "sigma >= 0")
        p = {"mean": mu, "sigma": sg}
    elif dist in ("list", "choice"):
        vals = d["values"]
        if not isinstance(vals, list) or not vals:
            raise CampaignError(name, f"{key}.values", vals, "a non-empty list of values")
        p = {"values": np.stack([_vec(name, f"{key}.values[{i}]", v, n, "each value")
                                 for i, v in enumerate(vals)])}
    else:  # same_as
        other = d["key"]
        if other not in earlier:
            raise CampaignError(name, f"{key}.key", other,
                                "a key dispersed earlier in the file (" +
                                (", ".join(earlier) or "none so far") + ")")
        p = {"key": other}
    return Dispersion(path, dist, apply, n, nominal, p)


def parse_spec(doc: Any, name: str, base_dir: str | os.PathLike = ".") -> Spec:
    """Validates a decoded campaign document; `name` stands for the file in messages and
    the scenario path is relative to `base_dir` (the campaign file's folder)."""
    if not isinstance(doc, dict):
        raise CampaignError(name, "(document)", "(not an object)", "a JSON object")
    for k in doc:
        if k not in TOP_KEYS:
            raise CampaignError(name, k, doc[k], "no such key (allowed: "
                                + ", ".join(sorted(TOP_KEYS)) + ")")
    scn = doc.get("scenario", "(missing)")
    if not isinstance(scn, str) or scn == "(missing)":
        raise CampaignError(name, "scenario", scn, "the base scenario file (a string)")
    scn_path = (Path(base_dir) / scn).resolve()
    try:
        base = json.loads(scn_path.read_text())
    except (OSError, ValueError) as e:
        raise CampaignError(name, "scenario", scn, f"a readable scenario JSON file ({e})") \
            from None
    runs = doc.get("runs", "(missing)")
    if not (isinstance(runs, int) and not isinstance(runs, bool) and runs >= 1):
        raise CampaignError(name, "runs", runs, "an integer >= 1")
    seed = doc.get("seed", "(missing)")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise CampaignError(name, "seed", seed, "an integer >= 0")
    ov = doc.get("overrides", {})
    if not isinstance(ov, dict):
        raise CampaignError(name, "overrides", ov, "an object {key.path: value}")
    for k, v in ov.items():
        found, _ = _lookup(base, k)
        if not found:
            raise CampaignError(name, f"overrides.{k}", v, "a key path of the base scenario")
    disp_doc = doc.get("dispersions", {})
    if not isinstance(disp_doc, dict):
        raise CampaignError(name, "dispersions", disp_doc, "an object {key.path: {dist...}}")
    disps: list[Dispersion] = []
    for path, d in disp_doc.items():
        if path in ov:
            raise CampaignError(name, f"dispersions.{path}", d,
                                "a key not also fixed in overrides")
        disps.append(_dispersion(name, path, d, base, ov, [x.path for x in disps]))
    hist = doc.get("history", {})
    if not isinstance(hist, dict) or set(hist) - {"every"}:
        raise CampaignError(name, "history", hist, '{"every": N} (N control steps between '
                            'kept samples, 0: keep none)')
    every = hist.get("every", 60)
    if not (isinstance(every, int) and not isinstance(every, bool) and every >= 0):
        raise CampaignError(name, "history.every", every, "an integer >= 0")
    mets = doc.get("metrics")
    known = metric_names()
    if mets is not None:
        if not isinstance(mets, list) or not mets:
            raise CampaignError(name, "metrics", mets, "a non-empty list of metric names")
        for i, m in enumerate(mets):
            if m not in known:
                raise CampaignError(name, f"metrics[{i}]", m, "one of " + ", ".join(known))
    succ = doc.get("success", {})
    if not isinstance(succ, dict):
        raise CampaignError(name, "success", succ, '{metric: {"max": x} or {"min": x}}')
    for m, c in succ.items():
        if m not in known:
            raise CampaignError(name, f"success.{m}", c, "a metric name (" + ", ".join(known)
                                + ")")
        if not (isinstance(c, dict) and c and set(c) <= {"min", "max", "abs_max"}
                and all(_is_num(x) for x in c.values())):
            raise CampaignError(name, f"success.{m}", c,
                                '{"max": x}, {"min": x} and/or {"abs_max": x}')
    tmo = doc.get("timeout_s", 600.0)
    if not (_is_num(tmo) and tmo > 0):
        raise CampaignError(name, "timeout_s", tmo, "a number > 0 (seconds per run)")
    nm = doc.get("name", Path(name).stem)
    desc = doc.get("description", "")
    if not isinstance(nm, str) or not isinstance(desc, str):
        raise CampaignError(name, "name", nm, "strings for name and description")
    spec = Spec(file=name, name=nm, scenario=str(scn_path), runs=runs, seed=seed,
                overrides=dict(ov), dispersions=disps, history_every=every, metrics=mets,
                success={k: dict(v) for k, v in succ.items()}, timeout_s=float(tmo),
                description=desc, doc=doc)
    # the fixed overrides must make a valid scenario (the dispersed values are checked per run)
    scenario_of(spec, {})
    return spec


def load_spec(path: str | os.PathLike) -> Spec:
    """Reads and validates a campaign file."""
    name = str(path)
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as e:
        raise CampaignError(name, "(file)", f"(unreadable: {e.strerror or e})",
                            "a readable JSON file") from None
    except ValueError as e:
        raise CampaignError(name, "(document)", f"(not JSON: {e})", "JSON text") from None
    return parse_spec(doc, name, Path(path).resolve().parent)


def scenario_of(spec: Spec, applied: Mapping[str, Any]):
    """The validated scenario (ctfsil.scenario.Scenario) of the base with the fixed overrides
    and `applied` values; raises CampaignError naming the campaign for a bad fixed value."""
    doc = apply_overrides(spec.base_doc(), {**spec.overrides, **applied})
    try:
        return validate_scenario(doc, spec.scenario)
    except ScenarioError as e:
        if not applied:
            raise CampaignError(spec.file, f"overrides.{e.key}", e.value, e.expected,
                                shown=True) from None
        raise


# --- draws ------------------------------------------------------------------------------------


def draw(spec: Spec) -> list[dict[str, Any]]:
    """The applied values of every run: a list (run_id order) of {key path: value} (a float,
    or a list of floats for a vector key). One numpy PCG64 generator seeded with spec.seed
    draws each dispersion for all runs at once, in file order (uniform and normal: an array
    (runs, n); choice: indices); list values are taken in run order, cyclically."""
    rng = np.random.default_rng(spec.seed)
    cols: dict[str, np.ndarray] = {}
    R = spec.runs
    for d in spec.dispersions:
        if d.dist == "uniform":
            x = rng.uniform(d.params["low"], d.params["high"], size=(R, d.n))
        elif d.dist == "normal":
            x = rng.normal(d.params["mean"], d.params["sigma"], size=(R, d.n))
        elif d.dist == "choice":
            x = d.params["values"][rng.integers(0, len(d.params["values"]), size=R)]
        elif d.dist == "list":
            x = d.params["values"][np.arange(R) % len(d.params["values"])]
        else:  # same_as: the other key's applied value
            cols[d.path] = cols[d.params["key"]].copy()
            continue
        nom = np.asarray(d.nominal, dtype=float).reshape(d.n)
        if d.apply == "offset":
            x = nom + x
        elif d.apply == "scale":
            x = nom * x
        cols[d.path] = x
    out: list[dict[str, Any]] = []
    for i in range(R):
        row: dict[str, Any] = {}
        for d in spec.dispersions:
            v = [float(a) for a in cols[d.path][i]]
            row[d.path] = v[0] if d.n == 1 and not isinstance(d.nominal, list) else v
        out.append(row)
    return out


def set_args(spec: Spec, applied: Mapping[str, Any]) -> list[str]:
    """The `--set key=value` strings of a run: the fixed overrides, then the applied values
    (JSON numbers in Python's shortest round-trip form: the C side parses the same doubles)."""
    return [f"{k}={json.dumps(v)}" for k, v in {**spec.overrides, **applied}.items()]


# --- one run (on a worker) --------------------------------------------------------------------


def metric_names() -> list[str]:
    """Every metric a run can have, in table order."""
    t = np.array([0.0, 1.0])
    z = np.zeros(2)
    h = {"t_days": t, "pos_err_km": z, "alpha": z, "beta": z, "Ld_m": z + 35.0,
         "thrust_N": np.zeros((2, 3)), "transverse_N": np.zeros((2, 2)), "coulomb_N": z,
         "q1_C": z}
    names = list(BATCH_KEYS) + ["final_angle_rad"] + list(report.metrics(h))
    names += ["mode_changes", "safe_entries", "safe_steps_hist", "hold_steps_hist",
              "stale_steps", "input_error_steps", "claims_reproduced", "claims_evaluated",
              "batch_wall_s", "wall_s"]
    return names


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


def _nan_metrics() -> dict[str, float]:
    return {k: float("nan") for k in metric_names()}


def run_one(task: Mapping[str, Any]) -> dict[str, Any]:
    """One run: `ctf-batch run` with the task's --set strings in a temporary folder, then the
    metrics. Never raises: a failure is a result with status invalid/guard/timeout/error.
    task: run_id, scenario, sets, applied, binary, history_every, timeout_s, spec (the
    campaign document, for scenario_of), base_dir. Returns the result record."""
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
        spec = task["spec_obj"]
        scn = scenario_of(spec, task["applied"])
        log = batch.HistoryLog(hraw)
        h = report.histories(log, scn)
        rec.update(report.metrics(h, target_Ld_m=scn.target.Ld_m))
        rec.update(mode_counts(hraw["mode"], hraw["flags"]))
        claims = report.evaluate_claims(h, target_Ld_m=scn.target.Ld_m,
                                        stopped=rec["reason"] if rec["status"] == "guard"
                                        else None)
        rec["claims_reproduced"] = sum(1 for c in claims if c.reproduced)
        rec["claims_evaluated"] = sum(1 for c in claims if c.reproduced is not None)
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


# --- the campaign -----------------------------------------------------------------------------


def _tasks(spec: Spec, binary: Path, applied: Sequence[Mapping[str, Any]],
           ids: Sequence[int]) -> list[dict[str, Any]]:
    return [{"run_id": i, "scenario": spec.scenario, "sets": set_args(spec, applied[i]),
             "applied": dict(applied[i]), "binary": str(binary),
             "history_every": spec.history_every, "timeout_s": spec.timeout_s,
             "spec_obj": spec} for i in ids]


def _client(scheduler: str | None, workers: int):
    """(client, cluster or None): a LocalCluster of `workers` processes with one thread each,
    or a client of the scheduler at `scheduler`."""
    import dask  # noqa: PLC0415
    from distributed import Client, LocalCluster  # noqa: PLC0415

    # the workers import ctfsil: put its folder on their path
    here = str(Path(__file__).resolve().parents[1])
    pp = os.environ.get("PYTHONPATH", "")
    if here not in pp.split(os.pathsep):
        os.environ["PYTHONPATH"] = here + (os.pathsep + pp if pp else "")
    if scheduler:
        return Client(scheduler), None
    # the local workers' heartbeats can race the scheduler's close at the end: keep their
    # logs to critical messages (a task's failure is in its result, not in a log)
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
    dask.config.set({"distributed.worker.daemon": False})
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, host="127.0.0.1", silence_logs=50)
    return Client(cluster), cluster


def _versions() -> dict[str, str]:
    import dask  # noqa: PLC0415
    import distributed  # noqa: PLC0415

    v = {"python": platform.python_version(), "numpy": np.__version__,
         "dask": dask.__version__, "distributed": distributed.__version__}
    try:
        import pyarrow  # noqa: PLC0415

        v["pyarrow"] = pyarrow.__version__
    except ImportError:
        pass
    root = Path(__file__).resolve().parents[2]
    try:
        v["git"] = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                                  capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        v["git"] = ""
    return v


def run_campaign(spec: Spec, out: str | os.PathLike, *, workers: int = 2,
                 scheduler: str | None = None, max_runs: int | None = None,
                 binary: str | os.PathLike | None = None, progress: bool = True,
                 plots: bool = True, task_fn: Callable[[Mapping[str, Any]], dict] | None = None
                 ) -> dict[str, Any]:
    """Runs the campaign (the first `max_runs` runs of it when given: the same draws) on Dask
    and writes the outputs into `out`; returns campaign.json's content. task_fn: the
    function run per task (default run_one; the tests give one that fails)."""
    import uuid  # noqa: PLC0415

    from distributed import as_completed  # noqa: PLC0415

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    exe = Path(binary) if binary is not None else _binary("ctf-batch")
    applied = draw(spec)
    n = spec.runs if max_runs is None else min(spec.runs, max_runs)
    tasks = _tasks(spec, exe.resolve(), applied, range(n))
    jl = out / "results.jsonl"
    jl.write_text("")
    records: dict[int, dict[str, Any]] = {}
    hists: dict[int, dict[str, np.ndarray]] = {}
    bar = None
    t_setup = time.perf_counter()
    client, cluster = _client(scheduler, workers)
    try:
        if progress:
            bar = ProgressBar(f"campaign {spec.name}")
        nworkers = len(client.scheduler_info()["workers"]) if scheduler else workers
        t0 = time.perf_counter()
        # task keys unique to this campaign (a shared scheduler may hold other campaigns')
        tag = f"{spec.name}-{uuid.uuid4().hex[:12]}-run-"
        fn = task_fn if task_fn is not None else run_one
        ac = as_completed([client.submit(fn, t, pure=False, key=f"{tag}{t['run_id']}")
                           for t in tasks])
        with jl.open("a") as f:
            for k, fut in enumerate(ac, 1):
                rid = int(str(fut.key)[len(tag):])
                try:
                    rec = fut.result()
                except Exception as e:  # noqa: BLE001 - a lost task (worker died) is a result
                    rec = {"run_id": rid, "status": "lost", "exit_status": None,
                           "reason": f"{type(e).__name__}: {e}", "applied": tasks[rid]["applied"],
                           "sets": tasks[rid]["sets"], **_nan_metrics()}
                fut.release()  # the result leaves the worker's memory
                del fut
                h = rec.pop("_history", None)
                if h is not None:
                    hists[rid] = h
                records[rid] = rec
                f.write(json.dumps(rec, default=_jdefault) + "\n")
                f.flush()
                if bar is not None:
                    bar.update(k, n)
        wall = time.perf_counter() - t0
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    recs = [records[i] for i in sorted(records)]
    table = write_results(out, recs, spec)
    if hists:
        write_histories(out / "histories.npz", hists, n)
    summ = summarize(recs, spec)
    per_run = [r["wall_s"] for r in recs if _is_num(r.get("wall_s"))]
    info = {"name": spec.name, "file": spec.file, "spec": spec.doc,
            "scenario": _repo_rel(spec.scenario),
            "seed": spec.seed, "runs": n, "runs_in_spec": spec.runs,
            "workers": nworkers, "scheduler": scheduler or "LocalCluster (processes, 1 thread "
                                                         "each)",
            "wall_s": wall, "setup_s": t0 - t_setup, "throughput_runs_per_s": n / wall,
            "per_run_wall_s": {"mean": float(np.mean(per_run)) if per_run else None,
                               "median": float(np.median(per_run)) if per_run else None},
            "results": table.name, "versions": _versions(), "binary": _repo_rel(exe),
            "scenario_sha256": _sha256(spec.scenario),
            "host": {"cpus": os.cpu_count(), "load_avg_at_end": list(os.getloadavg())},
            "utc_end": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    (out / "campaign.json").write_text(json.dumps(info, indent=1, default=_jdefault) + "\n")
    (out / "summary.json").write_text(json.dumps(summ, indent=1, default=_jdefault) + "\n")
    figs = make_plots(out, recs, spec, hists) if plots else []
    (out / "summary.md").write_text(summary_markdown(info, summ, spec, figs))
    return info


def _repo_rel(path: str | os.PathLike) -> str:
    """A path inside the checkout relative to its root (a record names no other checkout's
    folders); other paths as given."""
    root = Path(__file__).resolve().parents[2]
    p = Path(path).resolve()
    return str(p.relative_to(root)) if p.is_relative_to(root) else str(path)


def _sha256(path: str | os.PathLike) -> str:
    import hashlib  # noqa: PLC0415

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _jdefault(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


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
        import pyarrow as pa  # noqa: PLC0415
        import pyarrow.parquet as pq  # noqa: PLC0415
    except ImportError:
        import csv  # noqa: PLC0415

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
        import pyarrow.parquet as pq  # noqa: PLC0415

        return pq.read_table(folder / "results.parquet").to_pylist()
    import csv  # noqa: PLC0415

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
             "limited_steps")
SCATTER_PLOT = ("final_pos_err_m", "final_ld_err_m", "final_angle_rad")


def _plt():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def make_plots(out: Path, recs: Sequence[Mapping[str, Any]], spec: Spec,
               hists: Mapping[int, Mapping[str, np.ndarray]]) -> list[tuple[str, str]]:
    """histograms.png, scatter_<metric>.png (final errors against each dispersed parameter
    component), envelope.png (percentile bands of the kept time histories). Returns
    (file, caption) pairs."""
    plt = _plt()
    figs: list[tuple[str, str]] = []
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
                import warnings  # noqa: PLC0415

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    lo, p5, p50, p95, hi = np.nanpercentile(a, [0, 5, 50, 95, 100], axis=0)
            ax.fill_between(t, lo, hi, color="C0", alpha=0.15, label="min-max")
            ax.fill_between(t, p5, p95, color="C0", alpha=0.35, label="5-95 %")
            ax.plot(t, p50, color="C0", lw=1.2, label="median")
            ax.set_title(f"{k} [{units[k]}]", fontsize=9)
            ax.set_xlabel("t [days]", fontsize=8)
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
                     "alpha, beta, Ld): median, 5-95 % band, min-max band"))
    return figs


def _g(v: Any) -> str:
    return f"{v:.4g}" if _is_num(v) else "n/a"


def summary_markdown(info: Mapping[str, Any], summ: Mapping[str, Any], spec: Spec,
                     figs: Sequence[tuple[str, str]]) -> str:
    L = [f"# Campaign {spec.name}", ""]
    if spec.description:
        L += [spec.description, ""]
    L += [f"- file: `{spec.file}`; base scenario `{_repo_rel(spec.scenario)}`; seed {spec.seed}",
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
    for f, cap in figs:
        L += [f"![{f}]({f})", "", f"*{cap}*", ""]
    return "\n".join(L) + "\n"


# --- re-run alone -----------------------------------------------------------------------------


def _same(a: Any, b: Any) -> bool:
    if _is_num(a) or isinstance(a, float):
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return a == b
    return a == b


def rerun(folder: str | os.PathLike, run_id: int, *,
          binary: str | os.PathLike | None = None) -> tuple[dict[str, Any], list[str]]:
    """Runs one run of a campaign folder alone from its recorded --set strings (results
    table) and the campaign.json spec; returns (the new record, the kept metrics that differ
    from the recorded ones, compared exactly: bit-for-bit, NaN equal to NaN)."""
    folder = Path(folder)
    info = json.loads((folder / "campaign.json").read_text())
    # the base scenario at its recorded absolute path, unchanged since the campaign
    spec = parse_spec({**info["spec"], "scenario": info["scenario"]}, info["file"])
    if _sha256(spec.scenario) != info.get("scenario_sha256"):
        raise CampaignError(info["file"], "scenario", info["scenario"],
                            "the base scenario as it was in the campaign (its SHA-256 "
                            "differs from campaign.json's)")
    rows = {int(r["run_id"]): r for r in read_results(folder)}
    if run_id not in rows:
        raise CampaignError(str(folder), "run_id", run_id,
                            f"a run of the campaign (0..{max(rows) if rows else -1})")
    row = rows[run_id]
    exe = Path(binary) if binary is not None else _binary("ctf-batch")
    task = {"run_id": run_id, "scenario": spec.scenario, "sets": json.loads(row["sets_json"]),
            "applied": json.loads(row["applied_json"]), "binary": str(exe.resolve()),
            "history_every": 0, "timeout_s": spec.timeout_s, "spec_obj": spec}
    rec = run_one(task)
    diff = [m for m in ["status"] + _kept(spec) if m not in TIMING_KEYS
            and not _same(rec.get(m), row.get(m))]
    return rec, diff


# --- scaling ----------------------------------------------------------------------------------


def scaling(spec: Spec, out: str | os.PathLike, workers_list: Sequence[int], runs: int,
            binary: str | os.PathLike | None = None) -> dict[str, Any]:
    """The first `runs` runs of the campaign at each worker count (LocalCluster), one after
    the other; scaling.json with wall time and throughput of each."""
    out = Path(out)
    res = []
    for w in workers_list:
        info = run_campaign(spec, out / f"workers-{w}", workers=w, max_runs=runs,
                            binary=binary, plots=False)
        res.append({"workers": w, "runs": info["runs"], "wall_s": info["wall_s"],
                    "throughput_runs_per_s": info["throughput_runs_per_s"],
                    "per_run_wall_s_mean": info["per_run_wall_s"]["mean"],
                    "load_avg_at_end": info["host"]["load_avg_at_end"]})
    base = res[0]["throughput_runs_per_s"]
    for r in res:
        r["speedup"] = r["throughput_runs_per_s"] / base
    doc = {"campaign": spec.file, "runs": runs, "results": res,
           "utc_end": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    (out / "scaling.json").write_text(json.dumps(doc, indent=1) + "\n")
    return doc


# --- command line -----------------------------------------------------------------------------


def args_campaign(p: argparse.ArgumentParser) -> None:
    p.add_argument("argv", nargs=argparse.REMAINDER,
                   help="FILE [options] | rerun RESULTS_DIR RUN_ID | scaling FILE [options] "
                        "(`python -m ctfsil campaign FILE --help` for the options)")


def _run_parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="runs a Monte Carlo campaign file on "
                                "Dask (docs/montecarlo.md)")
    p.add_argument("file", help="campaign JSON file")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=2,
                   help="LocalCluster worker processes, one thread each (default 2)")
    g.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="address of a running Dask scheduler (e.g. tcp://host:8786); its "
                        "workers need this repository and build at the same paths")
    p.add_argument("--out", default=None,
                   help="campaign folder (default runs/campaign-<name>-<UTC time>)")
    p.add_argument("--runs", type=int, default=None,
                   help="run only the first N runs of the file (the same draws)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="no figures")
    return p


def cmd_campaign(a: argparse.Namespace) -> int:
    """`campaign`: a Monte Carlo campaign of ctf-batch runs on Dask (docs/montecarlo.md).
    Forms: `campaign FILE [--workers N | --scheduler ADDR] [--out DIR] [--runs N]`,
    `campaign rerun RESULTS_DIR RUN_ID` (one run alone; exit 0 when its metrics are
    identical to the recorded ones), `campaign scaling FILE --runs N [--workers-list 1 2]
    [--out DIR]` (throughput at each worker count)."""
    argv = list(a.argv)
    if not argv:
        print("usage: python -m ctfsil campaign FILE [options] | rerun RESULTS_DIR RUN_ID | "
              "scaling FILE [options]", file=sys.stderr)
        return 2
    if argv[0] == "rerun":
        p = argparse.ArgumentParser(prog="python -m ctfsil campaign rerun")
        p.add_argument("results", help="campaign folder")
        p.add_argument("run_id", type=int)
        r = p.parse_args(argv[1:])
        rec, diff = rerun(r.results, r.run_id)
        print(f"run {r.run_id}: status {rec['status']}, {rec['wall_s']:.2f} s; "
              + ("metrics identical to the recorded ones (bit for bit)" if not diff else
                 "DIFFERENT: " + ", ".join(diff)))
        return 0 if not diff else 1
    if argv[0] == "scaling":
        p = argparse.ArgumentParser(prog="python -m ctfsil campaign scaling")
        p.add_argument("file")
        p.add_argument("--runs", type=int, required=True)
        p.add_argument("--workers-list", type=int, nargs="+", default=[1, 2])
        p.add_argument("--out", default=None)
        r = p.parse_args(argv[1:])
        spec = load_spec(r.file)
        out = Path(r.out) if r.out else _default_out(spec, "scaling")
        doc = scaling(spec, out, r.workers_list, r.runs)
        for x in doc["results"]:
            print(f"{x['workers']} workers: {x['runs']} runs in {x['wall_s']:.1f} s, "
                  f"{x['throughput_runs_per_s']:.3f} runs/s (x{x['speedup']:.2f})")
        print(out / "scaling.json")
        return 0
    r = _run_parser("python -m ctfsil campaign").parse_args(argv)
    spec = load_spec(r.file)
    out = Path(r.out) if r.out else _default_out(spec, "campaign")
    info = run_campaign(spec, out, workers=r.workers, scheduler=r.scheduler, max_runs=r.runs,
                        progress=not r.quiet, plots=not r.no_plots)
    summ = json.loads((out / "summary.json").read_text())
    print(f"campaign {spec.name}: {info['runs']} runs in {info['wall_s']:.1f} s on "
          f"{info['workers']} workers ({info['throughput_runs_per_s']:.3f} runs/s); success "
          f"{summ['success']}/{summ['runs']}; status " + ", ".join(
              f"{k} {v}" for k, v in summ["status_counts"].items() if v))
    print(out / "summary.md")
    return 0


def _default_out(spec: Spec, what: str) -> Path:
    ts = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    return Path("runs") / f"{what}-{spec.name}-{ts}"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctfsil.campaign")
    args_campaign(ap)
    try:
        return cmd_campaign(ap.parse_args(argv))
    except ValueError as e:
        print(e, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
