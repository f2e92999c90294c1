"""Monte Carlo campaigns (ctfsil.campaign, docs/montecarlo.md) on a Dask LocalCluster.

Independent facts checked: a zero-dispersion campaign gives 50 identical results, equal to a
direct `ctf-batch run` of the base scenario (its own --metrics-json, not the campaign code);
the seed reproduces the draws and another seed does not; the draws follow the requested
distributions (Kolmogorov-Smirnov against the closed-form CDFs, chi-square for a choice);
a run re-run alone matches its recorded metrics bit for bit (and a changed record is
detected); failures (bad value, guard stop, missing program) are results, not crashes;
mode-change counts against a hand-made mode column; file errors name file, key, value.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from conftest import Program
from ctfsil import batch, campaign
from ctfsil.campaign import CampaignError

DAYS = 0.2  # short runs: 1728 control steps each


@pytest.fixture(scope="module")
def exe(bin_dir: Path) -> Path:
    return Program(bin_dir / "ctf-batch").require()


@pytest.fixture(scope="module")
def tuned(scenarios_dir: Path) -> Path:
    """The default scenario (paper-tuned.json): it converges (paper.json does not)."""
    return scenarios_dir / "paper-tuned.json"


@pytest.fixture(scope="module")
def tuned_dict(tuned: Path) -> dict:
    return json.loads(tuned.read_text())


@pytest.fixture(scope="module")
def scheduler():
    """One LocalCluster (2 processes, 1 thread each) for the module's campaigns."""
    client, cluster = campaign._client(None, 2)
    try:
        yield cluster.scheduler_address
    finally:
        client.close()
        cluster.close()


def _spec(tmp: Path, tuned: Path, doc: dict, name: str = "c.json") -> campaign.Spec:
    full = {"scenario": str(tuned), "overrides": {"sim.duration_days": DAYS}, **doc}
    p = tmp / name
    p.write_text(json.dumps(full))
    return campaign.load_spec(p)


# --- the file format ---------------------------------------------------------------------------


@pytest.mark.parametrize("doc,key,expected", [
    ({"runs": 0, "seed": 1}, "runs", "integer >= 1"),
    ({"runs": 2, "seed": -1}, "seed", "integer >= 0"),
    ({"runs": 2, "seed": 1, "extra": 1}, "extra", "no such key"),
    ({"runs": 2, "seed": 1, "dispersions": {"srp.A9": {"dist": "uniform", "low": 0,
                                                       "high": 1}}},
     "dispersions.srp.A9", "key path of the base scenario"),
    ({"runs": 2, "seed": 1, "dispersions": {"srp.A1": {"dist": "gauss", "sigma": 1}}},
     "dispersions.srp.A1.dist", "one of uniform"),
    ({"runs": 2, "seed": 1, "dispersions": {"srp.A1": {"dist": "normal"}}},
     "dispersions.srp.A1.sigma", "the sigma of normal"),
    ({"runs": 2, "seed": 1, "dispersions": {"initial.dpos_km": {"dist": "normal",
                                                                "sigma": [1, 2]}}},
     "dispersions.initial.dpos_km.sigma", "a list of 3 numbers"),
    ({"runs": 2, "seed": 1, "dispersions": {"srp.A1": {"dist": "uniform", "low": 2,
                                                       "high": 1}}},
     "dispersions.srp.A1.high", ">= low"),
    ({"runs": 2, "seed": 1, "dispersions": {"control.debye_m": {"dist": "same_as",
                                                                "key": "debye_m"}}},
     "dispersions.control.debye_m.key", "dispersed earlier"),
    ({"runs": 2, "seed": 1, "metrics": ["final_pos_err_m", "bogus"]}, "metrics[1]", "one of"),
    ({"runs": 2, "seed": 1, "overrides": {"sim.duration_days": -1}},
     "overrides.sim.duration_days", "value -1: expected a number in (0, 1000]"),
])
def test_file_errors_name_file_key_value(tmp_path, tuned, doc, key, expected):
    with pytest.raises(CampaignError) as ei:
        _spec(tmp_path, tuned, doc, "bad.json")
    msg = str(ei.value)
    assert ei.value.key == key, msg
    assert "bad.json" in msg and f"key {key}:" in msg and expected in msg, msg


def test_missing_file_and_not_json(tmp_path):
    with pytest.raises(CampaignError, match="unreadable"):
        campaign.load_spec(tmp_path / "none.json")
    (tmp_path / "x.json").write_text("{")
    with pytest.raises(CampaignError, match="not JSON"):
        campaign.load_spec(tmp_path / "x.json")


# --- draws --------------------------------------------------------------------------------------


DISP = {
    "initial.dpos_km": {"dist": "normal", "apply": "offset", "sigma": [10, 20, 0]},
    "srp.A1": {"dist": "uniform", "apply": "scale", "low": 0.7, "high": 1.3},
    "initial.Ld_m": {"dist": "uniform", "low": 22, "high": 28},
    "limits.thrust_N": {"dist": "choice", "values": [0.008, 0.01, 0.012]},
    "debye_m": {"dist": "list", "values": [15, 20, 25, 30]},
    "control.debye_m": {"dist": "same_as", "key": "debye_m"},
}


def test_draws_follow_distributions_and_seed(tmp_path, tuned, tuned_dict):
    spec = _spec(tmp_path, tuned, {"runs": 20000, "seed": 7, "dispersions": DISP})
    d = campaign.draw(spec)
    assert len(d) == 20000
    nom = tuned_dict["initial"]["dpos_km"]
    pos = np.array([r["initial.dpos_km"] for r in d])
    # offset normal: N(nominal, sigma) per axis; sigma 0 gives the nominal exactly
    for i, sg in enumerate((10.0, 20.0)):
        p = stats.kstest(pos[:, i], stats.norm(loc=nom[i], scale=sg).cdf).pvalue
        assert p > 1e-3, (i, p)
    assert np.all(pos[:, 2] == nom[2])
    a1 = np.array([r["srp.A1"] for r in d])  # nominal x U(0.7, 1.3)
    A1 = tuned_dict["srp"]["A1"]
    assert stats.kstest(a1, stats.uniform(loc=0.7 * A1, scale=0.6 * A1).cdf).pvalue > 1e-3
    ld = np.array([r["initial.Ld_m"] for r in d])
    assert ld.min() >= 22 and ld.max() <= 28
    assert stats.kstest(ld, stats.uniform(loc=22, scale=6).cdf).pvalue > 1e-3
    th = np.array([r["limits.thrust_N"] for r in d])
    counts = [np.count_nonzero(th == v) for v in (0.008, 0.01, 0.012)]
    assert sum(counts) == 20000
    assert stats.chisquare(counts).pvalue > 1e-3
    db = [r["debye_m"] for r in d]
    assert db[:8] == [15, 20, 25, 30, 15, 20, 25, 30]
    assert all(r["control.debye_m"] == r["debye_m"] for r in d)
    # a negative control: the KS test does reject a wrong distribution
    assert stats.kstest(ld, stats.uniform(loc=22, scale=7).cdf).pvalue < 1e-6
    # the seed reproduces the draws; another seed does not
    assert campaign.draw(spec) == d
    spec2 = _spec(tmp_path, tuned, {"runs": 20000, "seed": 8, "dispersions": DISP})
    d2 = campaign.draw(spec2)
    assert d2[0]["srp.A1"] != d[0]["srp.A1"]


def test_mode_counts_closed_form():
    mode = np.array([0, 0, 2, 2, 0, 2, 0, 1, 1, 0], dtype=float)
    flags = np.array([0, 8, 16, 16 | 32, 0, 16, 8, 8, 8, 0])
    c = campaign.mode_counts(mode, flags)
    assert c == {"mode_changes": 6, "safe_entries": 2, "safe_steps_hist": 3,
                 "hold_steps_hist": 2, "stale_steps": 4, "input_error_steps": 1}


# --- campaigns on Dask ---------------------------------------------------------------------------


def _direct(exe: Path, scenario: Path, tmp: Path, sets: list[str]) -> dict:
    """A direct ctf-batch run (not through ctfsil.campaign): its --metrics-json."""
    m = tmp / "direct.json"
    r = batch.run(scenario, sets=sets, metrics_json=m)
    assert r["returncode"] == 0, r
    return json.loads(m.read_text())


def test_zero_dispersion_identical_and_equal_to_direct_run(tmp_path, tuned,
                                                          tuned_dict, exe, scheduler):
    nom = tuned_dict["initial"]["dpos_km"]
    A1 = tuned_dict["srp"]["A1"]
    spec = _spec(tmp_path, tuned, {"runs": 50, "seed": 3, "dispersions": {
        "initial.dpos_km": {"dist": "normal", "apply": "offset", "sigma": 0},
        "srp.A1": {"dist": "uniform", "low": A1, "high": A1}}})
    out = tmp_path / "zero"
    info = campaign.run_campaign(spec, out, scheduler=scheduler, binary=exe, progress=False,
                                 plots=False)
    assert info["runs"] == 50
    rows = campaign.read_results(out)
    assert sorted(r["run_id"] for r in rows) == list(range(50))
    assert all(r["status"] == "ok" for r in rows)
    assert all(json.loads(r["applied_json"]) == {"initial.dpos_km": nom, "srp.A1": A1}
               for r in rows)
    direct = _direct(exe, tuned, tmp_path, [f"sim.duration_days={DAYS}"])
    for k in campaign.BATCH_KEYS:
        vals = {r[k] for r in rows}
        assert len(vals) == 1, (k, vals)  # 50 identical results
        assert vals.pop() == direct[k], k  # equal to the direct run, exactly
    for k in ("settle_angles_days", "settle_length_days", "thrust_peak_mN", "charge_peak_uC",
              "mode_changes"):
        assert len({repr(r[k]) for r in rows}) == 1, k  # repr: a NaN (never settled) equals itself
    assert direct["steps"] == round(DAYS * 86400 / 10)


def test_dispersed_campaign_outputs_and_rerun(tmp_path, tuned, exe, scheduler,
                                              monkeypatch):
    spec = _spec(tmp_path, tuned, {
        "runs": 50, "seed": 11, "dispersions": DISP, "history": {"every": 30},
        "success": {"final_ld_err_m": {"abs_max": 1.0}}})
    out = tmp_path / "mc"
    info = campaign.run_campaign(spec, out, scheduler=scheduler, binary=exe, progress=False)
    rows = sorted(campaign.read_results(out), key=lambda r: r["run_id"])
    assert [r["run_id"] for r in rows] == list(range(50))
    assert all(r["status"] == "ok" for r in rows), [r["reason"] for r in rows]
    # every applied value is recorded: exactly the draws of the seed
    d = campaign.draw(spec)
    assert [json.loads(r["applied_json"]) for r in rows] == d
    assert [r["p.srp.A1"] for r in rows] == [x["srp.A1"] for x in d]
    # the dispersion reaches the plant: different initial offsets give different final errors
    assert len({r["final_pos_err_m"] for r in rows}) == 50
    # the results against direct ctf-batch runs of two recorded --set lists
    for i in (0, 37):
        direct = _direct(exe, tuned, tmp_path, json.loads(rows[i]["sets_json"]))
        for k in ("final_pos_err_m", "final_ld_err_m", "impulse_Ns", "limited_steps"):
            assert rows[i][k] == direct[k], (i, k)
    # outputs
    for f in ("campaign.json", "summary.json", "summary.md", "results.jsonl",
              "results.parquet", "histories.npz", "histograms.png", "envelope.png",
              "scatter_final_pos_err_m.png"):
        assert (out / f).stat().st_size > 0, f
    cj = json.loads((out / "campaign.json").read_text())
    assert cj["seed"] == 11 and cj["spec"]["runs"] == 50 and cj["versions"]["dask"]
    assert math.isclose(cj["throughput_runs_per_s"], 50 / cj["wall_s"])
    sj = json.loads((out / "summary.json").read_text())
    succ = sum(1 for r in rows if abs(r["final_ld_err_m"]) <= 1.0)
    assert sj["success"] == succ and sj["success_rate"] == succ / 50
    fe = np.array([r["final_pos_err_m"] for r in rows])
    assert sj["metrics"]["final_pos_err_m"]["p50"] == float(np.percentile(fe, 50))
    assert len((out / "results.jsonl").read_text().splitlines()) == 50
    h = np.load(out / "histories.npz")
    assert h["pos_err_km"].shape == (50, math.ceil(1728 / 30))
    # without pyarrow the same rows go to results.csv and read back exactly
    recs = [json.loads(ln) for ln in (out / "results.jsonl").read_text().splitlines()]
    recs.sort(key=lambda r: r["run_id"])
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    (tmp_path / "csv").mkdir()
    assert campaign.write_results(tmp_path / "csv", recs, spec).name == "results.csv"
    monkeypatch.delitem(sys.modules, "pyarrow")
    csv_rows = sorted(campaign.read_results(tmp_path / "csv"), key=lambda r: r["run_id"])
    assert len(csv_rows) == 50
    for a, b in zip(csv_rows, rows):
        for k, v in b.items():
            same = (isinstance(v, float) and math.isnan(v) and math.isnan(a[k])) or a[k] == v
            assert same, (k, a[k], v)
    # re-run alone from the recorded values: identical metrics, bit for bit
    for i in (5, 44):
        rec, diff = campaign.rerun(out, i, binary=exe)
        assert diff == [], (i, diff)
        assert rec["final_pos_err_m"] == rows[i]["final_pos_err_m"]
    # the comparison can fail: a record changed by one ulp is detected
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    bad = campaign.read_results(out)
    j = next(k for k, r in enumerate(bad) if r["run_id"] == 5)
    bad[j]["final_pos_err_m"] = math.nextafter(bad[j]["final_pos_err_m"], math.inf)
    pq.write_table(pa.Table.from_pylist(bad), out / "results.parquet")
    _, diff = campaign.rerun(out, 5, binary=exe)
    assert diff == ["final_pos_err_m"]


def test_failures_are_results(tmp_path, tuned, tuned_dict, exe, scheduler):
    spec = _spec(tmp_path, tuned, {"runs": 6, "seed": 1, "dispersions": {
        "initial.Ld_m": {"dist": "list", "values": [25, 1200, 25]},  # 1200 m: guard at step 1
        "debye_m": {"dist": "list", "values": [20, 20, -1, 20, 20, 20]}}})  # -1: invalid
    out = tmp_path / "fail"
    campaign.run_campaign(spec, out, scheduler=scheduler, binary=exe, progress=False)
    st = {r["run_id"]: r for r in campaign.read_results(out)}
    assert [st[i]["status"] for i in range(6)] == ["ok", "guard", "invalid", "ok", "guard",
                                                   "ok"]
    assert "Ld" in st[1]["reason"] and "debye_m" in st[2]["reason"]
    assert st[1]["exit_status"] == 4 and st[2]["exit_status"] == 2
    sj = json.loads((out / "summary.json").read_text())
    assert sj["status_counts"]["guard"] == 2 and sj["success"] == 3
    # a missing program: every run is an error result, the campaign still ends
    out2 = tmp_path / "noexe"
    campaign.run_campaign(spec, out2, scheduler=scheduler, binary=tmp_path / "no-such-exe",
                          progress=False, plots=False)
    rows = campaign.read_results(out2)
    assert len(rows) == 6 and all(r["status"] == "error" for r in rows)
    assert all("no-such-exe" in r["reason"] for r in rows)


def test_cli_campaign_and_rerun(tmp_path, tuned, exe, repo_root, build_dir):
    """The command line end to end on its own LocalCluster (1 worker)."""
    import os  # noqa: PLC0415
    import subprocess  # noqa: PLC0415


    p = tmp_path / "cli.json"
    p.write_text(json.dumps({"scenario": str(tuned), "runs": 4, "seed": 2,
                             "overrides": {"sim.duration_days": 0.05},
                             "dispersions": {"srp.A2": {"dist": "normal", "sigma": 0.1}}}))
    env = {**os.environ, "CTF_BUILD": str(build_dir)}
    py = [sys.executable, "-m", "ctfsil", "campaign"]
    r = subprocess.run(py + [str(p), "--workers", "1", "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True, timeout=120, env=env, cwd=repo_root)
    assert r.returncode == 0, r.stderr
    assert "4 runs" in r.stdout and "success 4/4" in r.stdout
    r = subprocess.run(py + ["rerun", str(tmp_path / "o"), "3"], capture_output=True, text=True,
                       timeout=60, env=env, cwd=repo_root)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"scenario": str(tuned), "runs": 4, "seed": 2,
                               "dispersions": {"srp.A2": {"dist": "normal"}}}))
    r = subprocess.run(py + [str(bad)], capture_output=True, text=True, timeout=60, env=env,
                       cwd=repo_root)
    assert r.returncode == 2 and "key dispersions.srp.A2.sigma" in r.stderr, r.stderr
    shutil.rmtree(tmp_path / "o")


def test_lost_task_is_a_result(tmp_path, tuned, exe, scheduler):
    """A task that raises on the worker (as when a worker dies) is a `lost` result; the other
    runs of the campaign are still computed and recorded."""
    spec = _spec(tmp_path, tuned, {"runs": 4, "seed": 5, "overrides": {
        "sim.duration_days": 0.05}})

    def flaky(task):
        if task["run_id"] == 2:
            raise RuntimeError("worker lost (test)")
        return campaign.run_one(task)

    out = tmp_path / "lost"
    campaign.run_campaign(spec, out, scheduler=scheduler, binary=exe, progress=False,
                          plots=False, task_fn=flaky)
    st = {r["run_id"]: r for r in campaign.read_results(out)}
    assert [st[i]["status"] for i in range(4)] == ["ok", "ok", "lost", "ok"]
    assert "worker lost (test)" in st[2]["reason"]
    assert len((out / "results.jsonl").read_text().splitlines()) == 4
