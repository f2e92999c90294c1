"""Campaigns on a separately started Dask cluster (docs/montecarlo.md §Several machines).

A `dask scheduler` and `dask worker` processes are started on 127.0.0.1 (free ports) with the
venv's Python, from a temporary folder, without PYTHONPATH; the scheduler is BARE: `ctfsil`
is made unimportable in it (the venv's editable install would otherwise provide it), so any
task pickled by reference to the harness fails there. Every process is ended by its PID in
the fixture, and the test fails if one is still alive.

Independent facts checked: the same campaign gives bit-identical records on the external
cluster and on a LocalCluster, and its batch metrics equal direct `ctf-batch run`s of the
recorded --set strings; a task function pickled by reference is refused by the bare
scheduler with "Error during deserialization of the task graph", so
the scheduler is really bare and the campaign's own submission is what makes it work; a
worker whose checkout has no build is named in one line with the missing program, and the
campaign runs on the other worker; with no worker able to run, the exit status is 1 with the
cause in one line; all runs lost (tasks pickled by reference) exit 1 with the cause; the worst runs'
printed re-run commands re-run each run alone with a record identical to the recorded one,
and a changed recorded verdict is detected; the overview counts claims and numeric metrics
against values recomputed here from the records, including a metric it was never told of;
with the only worker stopped mid-campaign, the pending runs end as lost instead of waiting.
"""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from procs import alive

from conftest import Program
from ctfsil import batch, campaign, campaign_remote, campaign_summary, campaign_task
from ctfsil.campaign_spec import BATCH_KEYS

DAYS = 0.05  # 432 control steps per run
# a scheduler that cannot import ctfsil at all (not even through the venv's .pth)
BARE_SCHEDULER = ("import sys; sys.modules['ctfsil'] = None; "
                  "from distributed.cli.dask_scheduler import main; main()")
NOT_COMPARED = ("wall_s", "batch_wall_s", "worker_pid")  # wall clocks and process ids


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Cluster:
    """A scheduler and workers started as separate processes; `close` ends each by PID."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.procs: dict[str, subprocess.Popen] = {}
        self.env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",
                                                                   "CTFSIL_ROOT")}
        self.address = ""

    def _start(self, name: str, argv: list[str], env: dict[str, str]) -> subprocess.Popen:
        log = (self.folder / f"{name}.log").open("w")
        p = subprocess.Popen(argv, cwd=self.folder, env=env, stdout=log,
                             stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        log.close()
        self.procs[name] = p
        return p

    def start_scheduler(self) -> str:
        port = _free_port()
        self._start("scheduler", [sys.executable, "-c", BARE_SCHEDULER, "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], self.env)
        self.address = f"tcp://127.0.0.1:{port}"
        return self.address

    def start_worker(self, name: str, **env: str) -> None:
        self._start(name, [sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                           "--nthreads", "1", "--no-nanny", "--no-dashboard",
                           "--host", "127.0.0.1", "--name", name], {**self.env, **env})

    def wait_workers(self, n: int, timeout: float = 90.0) -> None:
        """Until the scheduler has exactly n workers."""
        from distributed import Client  # noqa: PLC0415 - Dask is slow to import

        deadline = time.monotonic() + timeout
        with Client(self.address, timeout="60s") as c:
            while len(c.scheduler_info()["workers"]) != n:
                assert time.monotonic() < deadline, f"not {n} workers: {self.logs()}"
                time.sleep(0.2)

    def stop(self, name: str) -> None:
        p = self.procs.pop(name)
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        assert not alive(p.pid)

    def close(self) -> None:
        pids = [p.pid for p in self.procs.values()]
        for name in [n for n in self.procs if n != "scheduler"] + (
                ["scheduler"] if "scheduler" in self.procs else []):
            self.stop(name)
        left = [pid for pid in pids if alive(pid)]
        assert not left, f"processes left behind: {left}"

    def logs(self) -> str:
        return " | ".join(f"{p.name}: {p.read_text()[-400:]}" for p in
                          sorted(self.folder.glob("*.log")))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory) -> Iterator[Cluster]:
    """A bare scheduler and two workers (the checkout and its build at the same paths)."""
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        c.start_scheduler()
        c.start_worker("w1")
        c.start_worker("w2")
        c.wait_workers(2)
        yield c
    finally:
        c.close()


@pytest.fixture
def exe(bin_dir: Path) -> Path:
    return Program(bin_dir / "ctf-batch").require()


def _file(tmp: Path, scenarios_dir: Path, runs: int = 4) -> Path:
    p = tmp / "c.json"
    p.write_text(json.dumps({
        "name": "cl", "scenario": str(scenarios_dir / "paper-tuned.json"), "runs": runs,
        "seed": 7, "overrides": {"sim.duration_days": DAYS}, "history": {"every": 0},
        "dispersions": {"srp.A2": {"dist": "normal", "apply": "scale", "sigma": 0.1},
                        "initial.alpha": {"dist": "uniform", "low": 0.05, "high": 0.15}}}))
    return p


def _cli(args: list[str], repo_root: Path, build_dir: Path,
         timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "CTF_BUILD": str(build_dir)}
    return subprocess.run([sys.executable, "-m", "ctfsil", "campaign", *args],
                          capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=repo_root)


def _same_records(a: dict, b: dict) -> list[str]:
    keys = (set(a) | set(b)) - set(NOT_COMPARED)
    return sorted(k for k in keys if not campaign._same_json(a.get(k), b.get(k)))


def test_bare_scheduler_serves_a_campaign_equal_to_local_and_direct_runs(
        tmp_path, cluster, scenarios_dir, repo_root, build_dir, exe):
    from distributed import Client  # noqa: PLC0415 - Dask is slow to import

    # the scheduler is bare: it cannot import ctfsil, and a task pickled by reference to
    # the harness is refused there
    with Client(cluster.address) as c:
        def probe() -> str:
            try:
                import ctfsil  # noqa: F401, PLC0415 - the probe
            except ImportError:
                return "not importable"
            return "importable"

        assert c.run_on_scheduler(probe) == "not importable"
        with pytest.raises(Exception, match="deserialization of the task graph"):
            c.submit(campaign_task.mode_counts, np.zeros(3), np.zeros(3), pure=False
                     ).result(timeout=60)
    f = _file(tmp_path, scenarios_dir)
    r = _cli([str(f), "--scheduler", cluster.address, "--out", str(tmp_path / "ext"),
              "--quiet", "--no-plots"], repo_root, build_dir)
    assert r.returncode == 0, r.stdout + r.stderr + cluster.logs()
    assert "success 4/4" in r.stdout and "on 2 workers" in r.stdout, r.stdout
    assert "cannot run" not in r.stderr, r.stderr
    ext = campaign_summary.read_jsonl(tmp_path / "ext" / "results.jsonl")
    assert {rec["worker_pid"] for rec in ext} <= {p.pid for p in cluster.procs.values()}
    # the same campaign on a LocalCluster: the same records bit for bit
    r = _cli([str(f), "--workers", "2", "--out", str(tmp_path / "loc"), "--quiet",
              "--no-plots"], repo_root, build_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    loc = campaign_summary.read_jsonl(tmp_path / "loc" / "results.jsonl")
    assert [x["run_id"] for x in ext] == [x["run_id"] for x in loc] == [0, 1, 2, 3]
    for a, b in zip(ext, loc):
        assert a["status"] == "ok" and not _same_records(a, b), _same_records(a, b)
    # and the batch metrics of each run equal a direct ctf-batch run of its --set strings
    for rec in ext:
        m = tmp_path / f"direct{rec['run_id']}.json"
        d = batch.run(scenarios_dir / "paper-tuned.json", sets=rec["sets"], metrics_json=m)
        assert d["returncode"] == 0, d
        direct = json.loads(m.read_text())
        for k in BATCH_KEYS:
            assert rec[k] == direct[k], (rec["run_id"], k, rec[k], direct[k])


def _copy_without_build(repo_root: Path, dest: Path) -> Path:
    """A checkout at `dest` with the harness (the package and the scenarios) and no build."""
    shutil.copytree(repo_root / "harness", dest / "harness",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def test_worker_problem_named_in_one_line_then_no_worker_exits_1(
        tmp_path, scenarios_dir, repo_root, build_dir, exe):
    c = Cluster(tmp_path)
    try:
        c.start_scheduler()
        c.start_worker("good")
        # this worker finds "the checkout" elsewhere (CTFSIL_ROOT), and there is no build
        other = _copy_without_build(repo_root, tmp_path / "elsewhere")
        c.start_worker("nobuild", CTFSIL_ROOT=str(other))
        c.wait_workers(2)
        f = _file(tmp_path, scenarios_dir, runs=3)
        r = _cli([str(f), "--scheduler", c.address, "--out", str(tmp_path / "o1"), "--quiet",
                  "--no-plots"], repo_root, build_dir)
        assert r.returncode == 0, r.stdout + r.stderr + c.logs()
        assert "success 3/3" in r.stdout and "on 1 workers" in r.stdout, r.stdout
        missing = other / "build" / "bin" / "ctf-batch"
        lines = [ln for ln in r.stderr.splitlines() if "cannot run" in ln]
        assert len(lines) == 1, r.stderr
        assert re.search(r"worker tcp://127\.0\.0\.1:\d+ \(host [^)]+\) cannot run it: "
                         r"no build: " + re.escape(str(missing)), lines[0]), lines[0]
        info = json.loads((tmp_path / "o1" / "campaign.json").read_text())
        assert [p["problem"] for p in info["worker_problems"].values()] == [
            lines[0].split("cannot run it: ", 1)[1]]
        # the good worker gone: no worker can run the campaign, exit 1 with the cause
        c.stop("good")
        c.wait_workers(1)
        r = _cli([str(f), "--scheduler", c.address, "--out", str(tmp_path / "o2"), "--quiet",
                  "--no-plots"], repo_root, build_dir)
        assert r.returncode == 1, r.stdout + r.stderr
        last = r.stderr.strip().splitlines()[-1]
        assert last.startswith("campaign cl: no run ran (3 error): no worker can run the "
                               "campaign: worker tcp://127.0.0.1:") and str(missing) in last, \
            r.stderr
        recs = campaign_summary.read_jsonl(tmp_path / "o2" / "results.jsonl")
        assert len(recs) == 3 and all(x["status"] == "error" for x in recs)
    finally:
        c.close()


@pytest.mark.parametrize("what", ["no checkout", "no build", "another scenario"])
def test_worker_problem_lines(tmp_path, repo_root, scenarios_dir, exe, monkeypatch, what):
    """campaign_remote.problem of a task on this machine, one line naming the path."""
    spec = campaign.load_spec(_file(tmp_path, scenarios_dir))
    task = campaign._tasks(spec, exe, campaign.draw(spec), [0])[0]
    assert campaign_remote.problem(task) == ""
    root = tmp_path / "other"
    if what != "no checkout":
        _copy_without_build(repo_root, root)
    if what == "another scenario":
        (root / "build" / "bin").mkdir(parents=True)
        shutil.copy2(exe, root / "build" / "bin" / "ctf-batch")
        scn = root / "harness" / "scenarios" / "paper-tuned.json"
        scn.write_text(scn.read_text() + " ")
    monkeypatch.setenv(campaign_remote.ROOT_ENV, str(root))
    why = campaign_remote.problem(task)
    assert why.startswith(what + ":") and "\n" not in why, why
    assert str(root) in why, why


def test_all_runs_lost_exit_1_with_the_cause(tmp_path, cluster, scenarios_dir, repo_root,
                                             monkeypatch, capsys, exe):
    """The task function submitted by reference (campaign_task.run_one itself) to the bare
    scheduler: every run is lost and the command exits 1 with the cause."""
    real = campaign.run_campaign

    def by_reference(*a, **k):
        return real(*a, **{**k, "task_fn": campaign_task.run_one})

    monkeypatch.setattr(campaign, "run_campaign", by_reference)
    monkeypatch.setenv("CTF_BUILD", str(exe.parents[1]))
    f = _file(tmp_path, scenarios_dir, runs=3)
    rc = campaign.main([str(f), "--scheduler", cluster.address, "--out", str(tmp_path / "o"),
                        "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("campaign cl: no run ran (3 lost): RuntimeError: Error during "
                           "deserialization of the task graph"), err
    assert last.endswith("(3 runs, e.g. run 0)"), last


def test_worst_runs_rerun_commands_and_overview(tmp_path, scenarios_dir, repo_root,
                                                build_dir, exe):
    """The printed re-run commands of the worst runs give the recorded record again; the
    overview's counts against the records (and a metric added to them afterwards)."""
    f = _file(tmp_path, scenarios_dir, runs=5)
    doc = json.loads(f.read_text())
    doc["overrides"]["sim.duration_days"] = 0.2  # the thrust claims have a verdict
    doc["dispersions"]["initial.Ld_m"] = {"dist": "list", "values": [25, 25, 1200, 25, 25]}
    f.write_text(json.dumps(doc))
    out = tmp_path / "o"
    r = _cli([str(f), "--workers", "2", "--out", str(out), "--quiet", "--no-plots"],
             repo_root, build_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    cmds = re.findall(r"^worst: run (\d+) \(([a-z]+), missed: [^)]*\): (.+)$", r.stdout, re.M)
    assert len(cmds) == campaign.SHOW_WORST, r.stdout
    assert cmds[0][:2] == ("2", "guard"), cmds  # the guard stop (Ld 1200 m) is the worst
    recs = {x["run_id"]: x for x in campaign_summary.read_jsonl(out / "results.jsonl")}
    for rid, _status, cmd in cmds:
        argv = shlex.split(cmd)
        assert argv[:5] == ["python", "-m", "ctfsil", "campaign", "rerun"], cmd
        assert argv[-1] == rid and Path(argv[-2]) == out, cmd
        rr = subprocess.run([sys.executable, *argv[1:]], capture_output=True, text=True,
                            timeout=120, cwd=repo_root,
                            env={**os.environ, "CTF_BUILD": str(build_dir)})
        # "identical": every field of the results table and of the results.jsonl record
        assert rr.returncode == 0 and "identical" in rr.stdout, rr.stdout + rr.stderr
    # a recorded verdict changed is detected by the same command
    rid = int(cmds[1][0])
    lines = (out / "results.jsonl").read_text().splitlines()
    j = next(k for k, ln in enumerate(lines) if json.loads(ln)["run_id"] == rid)
    bad = json.loads(lines[j])
    c0 = next(iter(bad["claims"]))
    bad["claims"][c0]["physical_verdict"] = "changed"
    lines[j] = json.dumps(bad)
    (out / "results.jsonl").write_text("\n".join(lines) + "\n")
    _, diff = campaign.rerun(out, rid)
    assert diff == ["claims"], diff
    lines[j] = json.dumps(recs[rid])  # restored
    # the overview against the records: claim counts, claims_pass, a metric's statistics,
    # and a numeric field the summary was never told of
    for ln_rec in recs.values():
        ln_rec["zz_new_metric"] = float(ln_rec["run_id"]) ** 2
    (out / "results.jsonl").write_text("".join(json.dumps(x) + "\n" for x in recs.values()))
    ov = campaign_summary.write(out)
    n_pass = sum(1 for x in recs.values() if x.get("claims") and all(
        v["physical_verdict"] == "reproduced" for v in x["claims"].values()))
    assert ov["claims_pass"] == n_pass
    for key, cc in ov["claims"].items():
        want = sum(1 for x in recs.values() if x.get("claims", {}).get(key, {}).get(
            "physical_verdict") == "reproduced")
        assert cc["physical"]["reproduced"] == want, key
        assert sum(cc["physical"].values()) == len(recs)
    ran = [x for x in recs.values() if x["status"] in ("ok", "guard")]
    z = np.asarray([x["zz_new_metric"] for x in ran])
    s = ov["metrics"]["zz_new_metric"]
    assert s["n"] == len(ran) == 5 and s["max"] == 16.0 and s["max_run"] == 4
    assert s["mean"] == pytest.approx(np.mean(z), rel=1e-15) and s["p50"] == 4.0
    fp = [x["final_pos_err_m"] for x in ran if math.isfinite(x["final_pos_err_m"])]
    assert ov["metrics"]["final_pos_err_m"]["min"] == min(fp)
    md = (out / "overview.md").read_text()
    assert "| zz_new_metric | 5 |" in md and "## Worst runs" in md
    (out / "overview.md").unlink()
    r = _cli(["summary", str(out)], repo_root, build_dir, timeout=60)
    assert r.returncode == 0 and f"claims: {n_pass} of 5 runs" in r.stdout, r.stdout + r.stderr
    assert (out / "overview.md").read_text() == md


def test_workers_gone_mid_campaign_pending_runs_lost(tmp_path, scenarios_dir, monkeypatch, exe):
    """The only worker stopped while its task runs: the runs still pending are recorded lost
    with that cause once no worker has been connected for WAIT_WORKERS_S (Dask alone would
    wait for a worker for ever), and the campaign ends."""
    import threading  # noqa: PLC0415 - only this test

    monkeypatch.setattr(campaign, "WAIT_WORKERS_S", 2.0)
    monkeypatch.setattr(campaign, "WATCH_S", 0.5)
    c = Cluster(tmp_path)
    try:
        c.start_scheduler()
        c.start_worker("only")
        c.wait_workers(1)
        started = tmp_path / "started"

        def slow(task):
            started.write_text(str(task["run_id"]))
            time.sleep(120)
            return {"run_id": task["run_id"], "status": "ok"}

        def stop_when_started() -> None:
            deadline = time.monotonic() + 60
            while not started.exists() and time.monotonic() < deadline:
                time.sleep(0.1)
            c.stop("only")

        th = threading.Thread(target=stop_when_started)
        th.start()
        spec = campaign.load_spec(_file(tmp_path, scenarios_dir, runs=3))
        t0 = time.monotonic()
        campaign.run_campaign(spec, tmp_path / "o", scheduler=c.address, binary=exe,
                              progress=False, plots=False, task_fn=slow)
        th.join(timeout=60)
        assert time.monotonic() - t0 < 100  # not the 120 s of a task, nor for ever
        recs = campaign_summary.read_jsonl(tmp_path / "o" / "results.jsonl")
        assert [x["status"] for x in recs] == ["lost"] * 3, recs
        assert all("no worker that can run the campaign connected for 2 s" in x["reason"]
                   for x in recs), recs
    finally:
        c.close()
