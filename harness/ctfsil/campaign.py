"""Monte Carlo campaigns: dispersed `ctf-batch` runs on Dask, statistics and plots.

    python -m ctfsil campaign FILE [--workers N | --scheduler ADDR] [--out DIR] [--runs N]
    python -m ctfsil campaign rerun RESULTS_DIR RUN_ID      # one run alone, compared
    python -m ctfsil campaign summary RESULTS_DIR           # overview.md again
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

Parts: ctfsil.campaign_spec (the file and its draws), ctfsil.campaign_task (one run on a
worker), ctfsil.campaign_remote (what is sent to the cluster: the worker check and the task
function, pickled by value so that a bare scheduler serves the campaign),
ctfsil.campaign_results (the results table, statistics, plots, summary.md),
ctfsil.campaign_summary (overview.md: claims per run, every numeric metric, the worst
runs); this module runs them on Dask and holds rerun, scaling and the command line.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import pickle
import platform
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import cloudpickle
import numpy as np

from . import campaign_remote, campaign_summary
from .campaign_results import (
    PCTS,
    _jdefault,
    _kept,
    is_success,
    make_plots,
    read_results,
    summarize,
    summary_markdown,
    write_histories,
    write_results,
)
from .campaign_spec import (
    BATCH_KEYS,
    TIMING_KEYS,
    CampaignError,
    Dispersion,
    Spec,
    _is_num,
    draw,
    load_spec,
    metric_names,
    parse_spec,
    scenario_of,
    set_args,
)
from .campaign_task import _nan_metrics, mode_counts, run_one
from .paths import binary as _binary
from .paths import REPO, repo_relative
from .progress import ProgressBar

# the campaign's public names, from its three parts (campaign_spec, campaign_task,
# campaign_results) and from here
__all__ = ["CampaignError", "Spec", "Dispersion", "load_spec", "parse_spec", "scenario_of",
           "draw", "set_args", "metric_names", "BATCH_KEYS", "run_one", "mode_counts",
           "run_campaign", "rerun", "scaling", "summarize", "is_success", "PCTS",
           "read_results", "write_results", "args_campaign", "cmd_campaign", "main"]


# --- the campaign -----------------------------------------------------------------------------


def _rel(path: str | os.PathLike) -> str | None:
    """A path relative to this checkout (a worker finds it in its own), or None outside."""
    q = Path(path).resolve()
    return str(q.relative_to(REPO)) if q.is_relative_to(REPO) else None


def _tasks(spec: Spec, binary: Path, applied: Sequence[Mapping[str, Any]],
           ids: Sequence[int]) -> list[dict[str, Any]]:
    """The tasks of the runs `ids`, plain data only (ctfsil.campaign_remote: a bare scheduler
    deserializes them): the campaign file as read, the paths of the checkout, the program and
    the base scenario here (and relative to the checkout), the scenario's SHA-256."""
    common = {"root": str(REPO), "binary": str(binary), "binary_rel": _rel(binary),
              "scenario": spec.scenario, "scenario_rel": _rel(spec.scenario),
              "scenario_sha256": _sha256(spec.scenario), "spec_doc": spec.doc,
              "spec_file": spec.file, "history_every": spec.history_every,
              "timeout_s": spec.timeout_s}
    return [{**common, "run_id": i, "sets": set_args(spec, applied[i]),
             "applied": dict(applied[i])} for i in ids]


class ClusterError(RuntimeError):
    """The cluster cannot run the campaign (no scheduler, no workers); one line."""


SHOW_WORST = 3  # worst runs printed with their re-run command after a campaign
CONNECT_S = 30  # a scheduler that does not answer within this is "no scheduler"
WAIT_WORKERS_S = 60.0  # a scheduler without a worker for this long cannot run a campaign
WATCH_S = 5.0  # how often a campaign waiting for results looks at the workers
CLOSE_S = 60  # the wait for a LocalCluster's workers to stop


def _client(scheduler: str | None, workers: int):
    """(client, cluster or None): a LocalCluster of `workers` processes with one thread each,
    or a client of the scheduler at `scheduler`."""
    import dask  # noqa: PLC0415 - Dask is slow to import and only a campaign needs it
    from distributed import (  # noqa: PLC0415 - Dask is slow to import and only a campaign needs it
        Client,
        LocalCluster,
    )

    # the workers import ctfsil: put its folder on their path
    here = str(Path(__file__).resolve().parents[1])
    pp = os.environ.get("PYTHONPATH", "")
    if here not in pp.split(os.pathsep):
        os.environ["PYTHONPATH"] = here + (os.pathsep + pp if pp else "")
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_S}s")
        except (OSError, TimeoutError) as e:
            raise ClusterError(f"no Dask scheduler at {scheduler} ({type(e).__name__}: "
                               f"{e})") from None
        try:
            client.wait_for_workers(1, timeout=WAIT_WORKERS_S)
        except (TimeoutError, OSError):
            client.close()
            raise ClusterError(f"the Dask scheduler at {scheduler} has no workers (waited "
                               f"{WAIT_WORKERS_S:g} s; start `dask worker {scheduler}`)"
                               ) from None
        return client, None
    # the local workers' heartbeats can race the scheduler's close at the end: keep their
    # logs to critical messages (a task's failure is in its result, not in a log)
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
    dask.config.set({"distributed.worker.daemon": False})
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, host="127.0.0.1", silence_logs=50)
    return Client(cluster), cluster


def close_cluster(client: Any, cluster: Any) -> None:
    """Closes the client and the LocalCluster (if any). On a loaded machine the workers can
    take longer to stop than Dask's close waits for; they are then killed by their nannies,
    and the campaign, whose results are all in hand, goes on writing them."""
    client.close()
    if cluster is None:
        return
    try:
        cluster.close(timeout=CLOSE_S)
    except (TimeoutError, OSError):
        pass


class ByValue:
    """A function of ctfsil.campaign_remote that pickles by value, also inside a task graph.

    distributed pickles a graph with the standard pickle first, which stores a module's
    function by reference (its module and name), and the scheduler then fails to import
    ctfsil; its by-value registry is consulted only for the top-level object, not for a
    function inside a graph. This wrapper's reduction is the cloudpickle bytes of the
    function pickled by value (campaign_remote registered with
    cloudpickle.register_pickle_by_value): what it loads needs only the standard library."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.fn(*args, **kwargs)

    def __reduce__(self) -> tuple[Any, tuple[bytes]]:
        cloudpickle.register_pickle_by_value(campaign_remote)
        # cloudpickle.loads is pickle.loads: the scheduler needs nothing else
        return pickle.loads, (cloudpickle.dumps(self.fn),)


def _check_workers(client: Any, task: Mapping[str, Any]) -> dict[str, dict[str, str]]:
    """campaign_remote.check_worker on every worker: {address: {"host", "problem"}}."""
    return {a: {"host": c["host"], "problem": c["problem"]}
            for a, c in client.run(ByValue(campaign_remote.check_worker), dict(task)).items()}


def _completed(client: Any, futs: Mapping[Any, int], able: Sequence[str] | None,
               tasks: Sequence[Mapping[str, Any]]) -> Iterator[tuple[int, dict[str, Any]]]:
    """(run_id, record) of each task as it finishes, its result released from the worker; a
    task that failed (a worker died, the scheduler refused it) is a `lost` record. When no
    worker that may run the tasks (`able`, None: any) has been connected for WAIT_WORKERS_S,
    the tasks still pending are cancelled and recorded as lost with that cause (Dask itself
    would wait for a worker for ever)."""
    from distributed import wait  # noqa: PLC0415 - Dask is slow to import

    pending = set(futs)
    alone_since: float | None = None
    while pending:
        try:
            done, pending = wait(pending, timeout=WATCH_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        for fut in done:
            rid = futs[fut]
            try:
                rec = fut.result()
            except Exception as e:  # noqa: BLE001 - a lost task (worker died) is a result
                rec = _lost(tasks[rid], f"{type(e).__name__}: {e}")
            fut.release()  # the result leaves the worker's memory
            yield rid, rec
        if done:
            continue
        have = set(client.scheduler_info(n_workers=-1)["workers"])
        if have & set(able) if able is not None else have:
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > WAIT_WORKERS_S:
            why = (f"no worker that can run the campaign connected for {WAIT_WORKERS_S:g} s "
                   f"(the workers left the scheduler)")
            client.cancel(list(pending))
            for fut in sorted(pending, key=lambda x: futs[x]):
                yield futs[fut], _lost(tasks[futs[fut]], why)
            return


def _lost(task: Mapping[str, Any], reason: str) -> dict[str, Any]:
    return {"run_id": int(task["run_id"]), "status": "lost", "exit_status": None,
            "reason": reason, "applied": task["applied"], "sets": task["sets"],
            **_nan_metrics()}


def _versions() -> dict[str, str]:
    import dask  # noqa: PLC0415 - Dask is slow to import and only a campaign needs it
    import distributed  # noqa: PLC0415 - Dask is slow to import and only a campaign needs it

    v = {"python": platform.python_version(), "numpy": np.__version__,
         "dask": dask.__version__, "distributed": distributed.__version__}
    try:
        import pyarrow  # noqa: PLC0415 - pyarrow is optional (results.csv without it)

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


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_campaign(spec: Spec, out: str | os.PathLike, *, workers: int = 2,
                 scheduler: str | None = None, max_runs: int | None = None,
                 binary: str | os.PathLike | None = None, progress: bool = True,
                 plots: bool = True, task_fn: Callable[[Mapping[str, Any]], dict] | None = None,
                 say: Callable[[str], None] = _stderr) -> dict[str, Any]:
    """Runs the campaign (the first `max_runs` runs of it when given: the same draws) on Dask
    and writes the outputs into `out`; returns campaign.json's content. Every worker is
    checked first (campaign_remote.check_worker): one line per worker that cannot run the
    tasks goes to `say` (and campaign.json's worker_problems), and the tasks go to the
    others; with none left every run is an `error` record naming the workers' causes.
    task_fn: the function run per task (default campaign_remote.run_task, which runs
    campaign_task.run_one on the worker; the tests give one that fails). Raises ClusterError
    when there is no scheduler at `scheduler` or it has no workers."""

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
    problems: dict[str, dict[str, str]] = {}
    try:
        # the task functions go by value: the scheduler need not import ctfsil
        # (docs/montecarlo.md §Several machines)
        fn: Callable[[Mapping[str, Any]], dict] = ByValue(campaign_remote.run_task)
        if task_fn is not None:
            fn = task_fn
        checks = _check_workers(client, tasks[0]) if tasks else {}
        problems = {a: c for a, c in checks.items() if c["problem"]}
        good = [a for a in checks if a not in problems]
        for a, c in problems.items():
            say(f"campaign {spec.name}: worker {a} (host {c['host']}) cannot run it: "
                f"{c['problem']}")
        nworkers = len(good) if scheduler else workers
        if progress:
            bar = ProgressBar(f"campaign {spec.name}")
        t0 = time.perf_counter()
        with jl.open("a") as f:
            if not good:
                # no worker can run a task: every run is an error with the workers' causes
                why = "; ".join(f"worker {a}: {c['problem']}" for a, c in problems.items()) \
                    or "the cluster has no workers"
                for t in tasks:
                    rec = {"run_id": t["run_id"], "status": "error", "exit_status": None,
                           "reason": f"no worker can run the campaign: {why}",
                           "applied": t["applied"], "sets": t["sets"], **_nan_metrics()}
                    records[t["run_id"]] = rec
                    f.write(json.dumps(rec, default=_jdefault) + "\n")
            else:
                # task keys unique to this campaign (a shared scheduler may hold others')
                tag = f"{spec.name}-{uuid.uuid4().hex[:12]}-run-"
                # only on the workers that passed the check (a loose restriction would let
                # work stealing move tasks to the others)
                where = {"workers": good} if problems else {}
                futs = {client.submit(fn, t, pure=False, key=f"{tag}{t['run_id']}", **where):
                        t["run_id"] for t in tasks}
                for k, (rid, rec) in enumerate(
                        _completed(client, futs, good if problems else None, tasks), 1):
                    h = rec.pop("_history", None)
                    if h is not None:
                        hists[rid] = h
                    for m, v in _nan_metrics().items():  # a worker's error record has none
                        rec.setdefault(m, v)
                    records[rid] = rec
                    f.write(json.dumps(rec, default=_jdefault) + "\n")
                    f.flush()
                    if bar is not None:
                        bar.update(k, n)
        wall = time.perf_counter() - t0
    finally:
        if bar is not None:
            bar.close()
        close_cluster(client, cluster)
    recs = [records[i] for i in sorted(records)]
    table = write_results(out, recs, spec)
    if hists:
        write_histories(out / "histories.npz", hists, n)
    summ = summarize(recs, spec)
    per_run = [r["wall_s"] for r in recs if _is_num(r.get("wall_s"))]
    info = {"name": spec.name, "file": spec.file, "spec": spec.doc,
            "scenario": repo_relative(spec.scenario),
            "seed": spec.seed, "runs": n, "runs_in_spec": spec.runs,
            "workers": nworkers, "worker_problems": problems,
            "scheduler": scheduler or "LocalCluster (processes, 1 thread each)",
            "wall_s": wall, "setup_s": t0 - t_setup, "throughput_runs_per_s": n / wall,
            "per_run_wall_s": {"mean": float(np.mean(per_run)) if per_run else None,
                               "median": float(np.median(per_run)) if per_run else None},
            "results": table.name, "versions": _versions(), "binary": repo_relative(exe),
            "scenario_sha256": _sha256(spec.scenario),
            "host": {"cpus": os.cpu_count(), "load_avg_at_end": list(os.getloadavg())},
            "utc_end": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    (out / "campaign.json").write_text(json.dumps(info, indent=1, default=_jdefault) + "\n")
    (out / "summary.json").write_text(json.dumps(summ, indent=1, default=_jdefault) + "\n")
    figs = make_plots(out, recs, spec, hists) if plots else []
    (out / "summary.md").write_text(
        summary_markdown(info, summ, spec, figs) + "\nThe claims of each run, every numeric "
        "metric and the worst runs with their re-run commands: [overview.md](overview.md)\n")
    campaign_summary.write(out)
    return info


def _sha256(path: str | os.PathLike) -> str:

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
    exe = Path(binary) if binary is not None else _recorded_binary(info)
    task = {"run_id": run_id, "scenario": spec.scenario, "sets": json.loads(row["sets_json"]),
            "applied": json.loads(row["applied_json"]), "binary": str(exe.resolve()),
            "history_every": 0, "timeout_s": spec.timeout_s, "spec_obj": spec}
    rec = run_one(task)
    diff = [m for m in ["status"] + _kept(spec) if m not in TIMING_KEYS
            and not _same(rec.get(m), row.get(m))]
    # and every other field of its results.jsonl record (claims' verdicts, reason, counts)
    jl = folder / "results.jsonl"
    old = {int(r["run_id"]): r for r in campaign_summary.read_jsonl(jl)} if jl.exists() else {}
    for k, v in old.get(run_id, {}).items():
        if k in TIMING_KEYS or k in ("worker_pid",) or k in diff:
            continue
        if not _same_json(rec.get(k), v):
            diff.append(k)
    return rec, diff


def _same_json(a: Any, b: Any) -> bool:
    """A new record's value against its results.jsonl text decoded (NaN equal to NaN)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(_same_json(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, list):
        return len(a) == len(b) and all(_same_json(x, y) for x, y in zip(a, b))
    return _same(a, b)


def _recorded_binary(info: Mapping[str, Any]) -> Path:
    """The program the campaign ran (campaign.json, relative to the checkout) when it is
    still there, else the one of CTF_BUILD."""
    rec = info.get("binary")
    if rec:
        p = Path(rec) if Path(rec).is_absolute() else REPO / rec
        if p.is_file():
            return p
    return _binary("ctf-batch")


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
                   help="FILE [options] | rerun RESULTS_DIR RUN_ID | summary RESULTS_DIR | "
                        "scaling FILE [options] "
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
                        "workers need this checkout and its build at the same paths (or "
                        "at the worker's CTFSIL_ROOT)")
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
    identical to the recorded ones), `campaign summary RESULTS_DIR` (overview.md again),
    `campaign scaling FILE --runs N [--workers-list 1 2] [--out DIR]` (throughput at each
    worker count). Exit 1 when no run of a campaign ran (one line with the cause) or the
    cluster cannot run it."""
    argv = list(a.argv)
    if not argv:
        print("usage: python -m ctfsil campaign FILE [options] | rerun RESULTS_DIR RUN_ID | "
              "summary RESULTS_DIR | scaling FILE [options]", file=sys.stderr)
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
    if argv[0] == "summary":
        p = argparse.ArgumentParser(prog="python -m ctfsil campaign summary")
        p.add_argument("results", help="campaign folder")
        r = p.parse_args(argv[1:])
        ov = campaign_summary.write(r.results)
        print(f"claims: {ov['claims_pass']} of {ov['runs']} runs reproduce every claim "
              f"(physical verdicts); {Path(r.results) / 'overview.md'}")
        return 0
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
    try:
        info = run_campaign(spec, out, workers=r.workers, scheduler=r.scheduler,
                            max_runs=r.runs, progress=not r.quiet, plots=not r.no_plots)
    except ClusterError as e:
        print(f"campaign {spec.name}: {e}", file=sys.stderr)
        return 1
    summ = json.loads((out / "summary.json").read_text())
    print(f"campaign {spec.name}: {info['runs']} runs in {info['wall_s']:.1f} s on "
          f"{info['workers']} workers ({info['throughput_runs_per_s']:.3f} runs/s); success "
          f"{summ['success']}/{summ['runs']}; status " + ", ".join(
              f"{k} {v}" for k, v in summ["status_counts"].items() if v))
    print(out / "summary.md")
    ov = json.loads((out / "overview.json").read_text())
    print(f"claims: {ov['claims_pass']} of {ov['runs']} runs reproduce every claim (physical "
          f"verdicts); {out / 'overview.md'}")
    for w in ov["worst_runs"][:SHOW_WORST]:
        print(f"worst: run {w['run_id']} ({w['status']}, missed: "
              f"{', '.join(w['claims_missed']) or 'none'}): {w['rerun']}")
    why = nothing_ran(campaign_summary.read_jsonl(out / "results.jsonl"))
    if why:
        print(f"campaign {spec.name}: {why}", file=sys.stderr)
        return 1
    return 0


def nothing_ran(recs: Sequence[Mapping[str, Any]]) -> str:
    """"" when a run of the campaign ran (ended normally or at a guard, whatever its
    metrics); else one line: the counts per status and the most frequent cause, with a run
    that had it."""
    if any(r.get("status") in ("ok", "guard") for r in recs):
        return ""
    if not recs:
        return "no run ran: the campaign has no runs"
    counts: dict[str, int] = {}
    causes: dict[str, list[int]] = {}
    for r in recs:
        counts[str(r.get("status"))] = counts.get(str(r.get("status")), 0) + 1
        # the first line of the reason (a Dask error spans several)
        cause = (str(r.get("reason") or "(no reason)").strip().splitlines() or [""])[0]
        causes.setdefault(cause, []).append(int(r["run_id"]))
    top = max(causes, key=lambda c: len(causes[c]))
    return (f"no run ran ({', '.join(f'{v} {k}' for k, v in counts.items())}): "
            f"{top} ({len(causes[top])} runs, e.g. run {causes[top][0]})")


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
