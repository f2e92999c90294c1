"""Monte Carlo campaigns (ctfsil.campaign, docs/montecarlo.md) on a Dask LocalCluster.

Independent facts checked: a campaign run's metrics equal the Python reference closed loop
(ctfsil.closedloop) over 600 steps; the batch impulse and maxima of a command saturated at
known limits are their closed forms (3 x limit x dt x steps), also for a guard stop; the
summary statistics and success count of hand-made records with known answers (1..100:
mean, population std, percentiles 1 + 0.99 p; criteria edges, NaN and non-ok runs); the
statistics of a real campaign against its raw per-run records with order statistics
computed in the test; timeout, invalid and error statuses of stand-in programs; the seed
reproduces the draws and another seed does not; the draws follow the requested
distributions (Kolmogorov-Smirnov against the closed-form CDFs, chi-square for a choice);
a run re-run alone matches its recorded metrics bit for bit (and a changed record is
detected); failures (bad value, guard stop, missing program, lost task) are results, not
crashes; mode-change counts against a hand-made mode column; file errors name file, key,
value. Determinism and plumbing (not independent): a zero-dispersion campaign gives 50
identical results equal to a direct `ctf-batch run`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np
import pytest
from scipy import stats

from conftest import Program
from ctfsil import batch, campaign, design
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
        campaign.close_cluster(client, cluster)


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
    # every count is a metric of the results table (none computed and then dropped)
    assert set(c) <= set(campaign.metric_names())


# --- statistics and success on hand-made records (no runs) --------------------------------------


def _percentile(values, q: float) -> float:
    """The q-th percentile by linear interpolation between order statistics (rank
    q/100 (n - 1) of the sorted values, 0-based), written out here."""
    v = sorted(values)
    r = q / 100.0 * (len(v) - 1)
    lo = math.floor(r)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (r - lo) * (v[hi] - v[lo])


def _rec(rid: int, status: str, pos: float, ld: float) -> dict:
    return {"run_id": rid, "status": status, "final_pos_err_m": pos, "final_ld_err_m": ld}


def _hand_records() -> list[dict]:
    """106 records with known statistics. Runs that ran (ok or guard) carry the values
    1..100 of final_pos_err_m in a shuffled order: v = 1..95 ok, 96..100 guard; one more ok run
    has a NaN value (not counted); five runs did not run (NaN metrics): 2 invalid, 1 timeout,
    1 error, 1 lost. final_ld_err_m is 0.1 for even v (on the abs_max 0.1 criterion: met) and
    -0.1000001 for odd v (missed)."""
    order = np.random.default_rng(4).permutation(np.arange(1, 101))
    recs = [_rec(0, "ok" if v <= 95 else "guard", float(v), 0.1 if v % 2 == 0 else -0.1000001)
            for v in order]
    nan = float("nan")
    recs.append(_rec(0, "ok", nan, 0.0))
    recs += [_rec(0, st, nan, nan) for st in ("invalid", "invalid", "timeout", "error", "lost")]
    for i, r in enumerate(recs):
        r["run_id"] = i
    return recs


def test_summary_statistics_and_success_of_hand_made_records(tmp_path, tuned):
    spec = _spec(tmp_path, tuned, {
        "runs": 1, "seed": 1, "metrics": ["final_pos_err_m", "final_ld_err_m"],
        "success": {"final_pos_err_m": {"min": 3, "max": 50},
                    "final_ld_err_m": {"abs_max": 0.1}}})
    sm = campaign.summarize(_hand_records(), spec)
    assert sm["runs"] == 106
    assert sm["status_counts"] == {"ok": 96, "guard": 5, "invalid": 2, "timeout": 1,
                                   "error": 1, "lost": 1}
    # success: status ok, 3 <= v <= 50 (both ends included) and |ld| <= 0.1: the even v of
    # 4..50, 24 runs; the guard runs (96..100), the NaN-metric run and v = 2 do not count
    assert sm["success"] == 24 and sm["success_rate"] == 24 / 106
    # 1..100: mean 50.5, population std sqrt((100^2 - 1) / 12); the p-th percentile
    # (linear interpolation at rank 0.99 p, between order statistics) is 1 + 0.99 p
    st = sm["metrics"]["final_pos_err_m"]
    assert st["n"] == 100 and st["min"] == 1.0 and st["max"] == 100.0
    assert st["mean"] == pytest.approx(50.5, rel=1e-15)
    assert st["std"] == pytest.approx(math.sqrt(9999.0 / 12.0), rel=1e-14)
    for q in campaign.PCTS:
        assert st[f"p{q}"] == pytest.approx(1.0 + 0.99 * q, rel=1e-14), q
        assert _percentile(range(1, 101), q) == pytest.approx(1.0 + 0.99 * q, rel=1e-14)
    # the other metric: 50 even values at 0.1 and 50 odd ones at -0.1000001, plus the 0.0 of
    # the ok run whose position is NaN (finite values count per metric)
    sl = sm["metrics"]["final_ld_err_m"]
    assert sl["n"] == 101 and sl["max"] == 0.1 and sl["min"] == -0.1000001
    assert sl["mean"] == pytest.approx((50 * 0.1 - 50 * 0.1000001) / 101, rel=1e-9)
    # a metric without a finite value anywhere
    spec2 = _spec(tmp_path, tuned, {"runs": 1, "seed": 1, "metrics": ["impulse_Ns"]}, "d.json")
    assert campaign.summarize(_hand_records(), spec2)["metrics"]["impulse_Ns"] == {"n": 0}
    assert math.isnan(campaign.summarize([], spec2)["success_rate"])


@pytest.mark.parametrize("crit, value, ok", [
    ({"max": 1.0}, 1.0, True), ({"max": 1.0}, math.nextafter(1.0, 2.0), False),
    ({"min": -1.0}, -1.0, True), ({"min": -1.0}, math.nextafter(-1.0, -2.0), False),
    ({"abs_max": 2.0}, -2.0, True), ({"abs_max": 2.0}, -2.0000001, False),
    ({"min": 0.0, "max": 1.0}, 0.5, True), ({"min": 0.0, "max": 1.0}, 1.5, False),
    ({"max": 1.0}, float("nan"), False), ({"min": 0.0}, float("inf"), False),
    ({"max": 1.0}, None, False),
])
def test_success_criteria_edges(tmp_path, tuned, crit, value, ok):
    spec = _spec(tmp_path, tuned, {"runs": 1, "seed": 1, "success": {"final_pos_err_m": crit}})
    assert campaign.is_success({"status": "ok", "final_pos_err_m": value}, spec) is ok
    # whatever the metric, only an ok run is a success
    for st in ("guard", "invalid", "timeout", "error", "lost"):
        assert campaign.is_success({"status": st, "final_pos_err_m": 0.5}, spec) is False
    assert campaign.is_success({"final_pos_err_m": 0.5}, spec) is False


# --- the statuses of one run (run_one), with stand-in programs ----------------------------------


def _stand_in(tmp: Path, name: str, body: str) -> Path:
    p = tmp / name
    p.write_text("#!/bin/sh\n" + body + "\n")
    p.chmod(p.stat().st_mode | stat.S_IXUSR)
    return p


def _task(spec: campaign.Spec, exe: Path, timeout_s: float = 30.0) -> dict:
    return {"run_id": 7, "scenario": spec.scenario, "sets": campaign.set_args(spec, {}),
            "applied": {}, "binary": str(exe), "history_every": 0, "timeout_s": timeout_s,
            "spec_obj": spec}


def test_run_one_statuses_of_stand_in_programs(tmp_path, tuned):
    """timeout, invalid (exit 2 or exit "usage"), error (another exit status, or an exit 0
    without the history it promised): each a record with NaN metrics, never an exception."""
    spec = _spec(tmp_path, tuned, {"runs": 1, "seed": 1})
    cases = [
        ("sleeper", "exec sleep 30", 0.5, "timeout", None, "no end within 0.5 s"),
        ("usage", 'echo \'{"exit": "usage", "reason": "bad key x"}\'; exit 2', 30.0,
         "invalid", 2, "bad key x"),
        ("badarg", "echo 'ctf-batch run: bad option' >&2; exit 2", 30.0, "invalid", 2,
         "bad option"),
        ("usage0", 'echo \'{"exit": "usage", "reason": "table y"}\'; exit 0', 30.0,
         "invalid", 0, "table y"),
        ("crash", "echo boom >&2; exit 5", 30.0, "error", 5, "boom"),
        ("liar", 'echo \'{"exit": "ok", "reason": ""}\'; exit 0', 30.0, "error", 0,
         "h.bin"),
    ]
    for name, body, tmo, status, code, why in cases:
        t0 = time.monotonic()
        rec = campaign.run_one(_task(spec, _stand_in(tmp_path, name, body), tmo))
        assert rec["status"] == status, (name, rec)
        assert rec["exit_status"] == code and why in rec["reason"], (name, rec)
        assert rec["run_id"] == 7 and math.isnan(rec["final_pos_err_m"]), name
        assert not campaign.is_success(rec, spec)
        if status == "timeout":
            assert time.monotonic() - t0 < 10.0  # the sleeper was ended, not waited for


# --- the batch metrics (ctf-batch --metrics-json) in closed form ---------------------------------


def _metrics(exe: Path, tuned: Path, tmp: Path, sets: list[str], steps: int,
             extra: Sequence[str] = ()) -> tuple[dict, dict, dict]:
    m, hp = tmp / "m.json", tmp / "h.bin"
    r = batch.run(tuned, sets=sets, metrics_json=m, history=hp, steps=steps, extra=extra)
    return r, json.loads(m.read_text()), batch.read_history(hp)


@pytest.mark.parametrize("guard", [False, True], ids=["end", "guard-stop"])
def test_batch_impulse_and_maxima_of_a_saturated_command(tmp_path, tuned, exe, guard):
    """Every command saturated at limits far below what the controller asks for (10 uN per
    axis, 0.1 uN m, 10 nC): |T_i| = 1e-5 N on each axis at every step, so the impulse is
    3 x 1e-5 N x 10 s x steps, the maxima are the limits and every step is limited. A run
    stopped by a guard counts the steps whose command was applied (its history's records)."""
    lim, tq, qc, n = 1e-5, 1e-7, 1e-8, 300
    sets = [f"limits.thrust_N={lim}", f"limits.torque_Nm={tq}", f"limits.charge_C={qc}"]
    extra = ["--guard-ld-m", "24.99", "1000"] if guard else []
    r, m, h = _metrics(exe, tuned, tmp_path, sets, n, extra)
    if guard:
        assert r["returncode"] == 4 and m["exit"] == "guard" and 1 < m["steps"] < n, m
    else:
        assert r["returncode"] == 0 and m["steps"] == n, m
    k = m["steps"]
    assert len(h["t_s"]) == k
    # the premise, from the recorded commands: every command at its limit
    assert np.all(np.abs(h["thrust_N"]) == lim) and np.all(np.abs(h["torque_Nm"]) == tq)
    assert np.all(np.abs(h["q_C"]) == qc)
    assert m["impulse_Ns"] == pytest.approx(3 * lim * 10.0 * k, rel=1e-12)
    assert (m["max_thrust_N"], m["max_torque_Nm"], m["max_charge_C"]) == (lim, tq, qc)
    assert m["limited_steps"] == k and m["safe_steps"] == 0
    assert m["t_s"] == 10.0 * k


def test_campaign_run_equals_the_reference_closed_loop(tmp_path, tuned, exe):
    """One campaign run (run_one: ctf-batch, the C plant and flight software, and the
    report's metrics of its history) against the Python reference closed loop
    (ctfsil.closedloop: the reference controller and plant) over 600 steps from X0, where the
    thrust saturates at 10 mN: the final errors from the reference's final state, the maxima
    and the impulse sum |T_i| dt from its commands, within 1e-6 of each scale (docs/sil.md's
    SIL-against-reference tolerance)."""
    from ctfsil import codes, model  # noqa: PLC0415 - the test needs it only here
    from ctfsil.closedloop import run_closed_loop  # noqa: PLC0415 - the test needs it only here
    from ctfsil.scenario import load_scenario  # noqa: PLC0415 - the test needs it only here

    n = 600
    spec = _spec(tmp_path, tuned, {"runs": 1, "seed": 1})
    spec.overrides["sim.duration_days"] = n * 10.0 / 86400.0
    rec = campaign.run_one(_task(spec, exe))
    assert rec["status"] == "ok" and rec["steps"] == n, rec["reason"]
    s = campaign.scenario_of(spec, {})
    sp = tmp_path / "ref.json"
    sp.write_text(json.dumps(design.apply_overrides(spec.base_doc(), spec.overrides)))
    ref = run_closed_loop(load_scenario(sp), steps=n)
    assert ref.status == "ok"
    p = model.PlantParams.from_scenario(s)
    X = ref.X[-1]
    pos = math.hypot((X[0] - p.x_l2) * p.l, X[1] * p.l, X[2] * p.l)
    T, tq, q = (np.abs(ref.command[k]) for k in ("thrust_N", "torque_Nm", "q_C"))
    assert rec["final_pos_err_m"] == pytest.approx(pos, rel=1e-6)
    assert rec["final_ld_err_m"] == pytest.approx(X[5] * p.l - s.target.Ld_m, abs=1e-5)
    assert rec["final_alpha_rad"] == pytest.approx(X[3], rel=1e-6)
    assert rec["final_beta_rad"] == pytest.approx(X[4], rel=1e-6)
    assert rec["final_angle_rad"] == pytest.approx(max(abs(X[3]), abs(X[4])), rel=1e-6)
    assert rec["impulse_Ns"] == pytest.approx(T.sum() * s.control.period_s, rel=1e-6)
    assert rec["max_thrust_N"] == pytest.approx(T.max(), rel=1e-6)
    assert rec["max_torque_Nm"] == pytest.approx(tq.max(), rel=1e-6)
    assert rec["max_charge_C"] == pytest.approx(q.max(), rel=1e-6)
    assert rec["limited_steps"] == np.count_nonzero(ref.command["flags"] & codes.FLAG_LIMITS)
    assert rec["safe_steps"] == 0 and rec["mode_changes"] == 0
    # the report's metrics of the run's history against the reference's commands
    assert rec["thrust_peak_mN"] == pytest.approx(T.max() * 1e3, rel=1e-6)
    assert rec["charge_peak_uC"] == pytest.approx(q[:, 0].max() * 1e6, rel=1e-6)
    assert rec["t_end_days"] == pytest.approx((n - 1) * 10.0 / 86400.0, rel=1e-12)
    # every number of the record is a metric of the results table (none is dropped)
    kept = set(campaign.metric_names()) | {"run_id", "exit_status", "worker_pid"}
    assert {k for k, v in rec.items() if isinstance(v, (int, float))} <= kept


# --- campaigns on Dask ---------------------------------------------------------------------------


def _direct(exe: Path, scenario: Path, tmp: Path, sets: list[str]) -> dict:
    """A direct ctf-batch run (not through ctfsil.campaign): its --metrics-json."""
    m = tmp / "direct.json"
    r = batch.run(scenario, sets=sets, metrics_json=m)
    assert r["returncode"] == 0, r
    return json.loads(m.read_text())


def test_zero_dispersion_is_deterministic_and_passes_the_scenario_through(tmp_path, tuned,
                                                                          tuned_dict, exe,
                                                                          scheduler):
    """Determinism and plumbing, not physics: 50 runs of the same values give 50 identical
    records, equal to a direct `ctf-batch run` (the same program, called without the campaign
    code), so the campaign passes the scenario and overrides through unchanged. The numbers
    themselves are checked against the Python reference closed loop in
    test_campaign_run_equals_the_reference_closed_loop."""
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
    t0 = time.monotonic()
    campaign.run_campaign(spec, out, scheduler=scheduler, binary=exe, progress=False)
    info_wall = time.monotonic() - t0
    rows = sorted(campaign.read_results(out), key=lambda r: r["run_id"])
    assert [r["run_id"] for r in rows] == list(range(50))
    assert all(r["status"] == "ok" for r in rows), [r["reason"] for r in rows]
    # every applied value is recorded: exactly the draws of the seed
    d = campaign.draw(spec)
    assert [json.loads(r["applied_json"]) for r in rows] == d
    assert [r["p.srp.A1"] for r in rows] == [x["srp.A1"] for x in d]
    # the dispersion reaches the plant: different initial offsets give different final errors
    assert len({r["final_pos_err_m"] for r in rows}) == 50
    # plumbing: the recorded --set lists reproduce the records in a direct ctf-batch run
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
    # the wall time against the test's own clock, and the work done: 2 one-thread workers
    # cannot do more than 2 x wall of run time, and each run lies inside the campaign's wall
    assert 0.0 < cj["wall_s"] <= info_wall
    assert cj["throughput_runs_per_s"] * cj["wall_s"] == pytest.approx(50, rel=1e-12)
    raw = [json.loads(ln) for ln in (out / "results.jsonl").read_text().splitlines()]
    assert len(raw) == 50
    run_walls = np.array([r["wall_s"] for r in raw])
    assert np.all(run_walls <= cj["wall_s"]) and run_walls.sum() <= 2.0 * cj["wall_s"]
    # the statistics against the raw per-run records (results.jsonl, one line per run as it
    # arrived), with the order statistics computed here
    sj = json.loads((out / "summary.json").read_text())
    succ = sum(1 for r in raw if r["status"] == "ok" and abs(r["final_ld_err_m"]) <= 1.0)
    assert 0 < succ < 50  # both outcomes occur: the count can be wrong both ways
    assert sj["success"] == succ and sj["success_rate"] == succ / 50
    fe = [r["final_pos_err_m"] for r in raw]
    st = sj["metrics"]["final_pos_err_m"]
    for q in (1, 5, 50, 95, 99):
        assert st[f"p{q}"] == pytest.approx(_percentile(fe, q), rel=1e-12), q
    assert st["n"] == 50 and st["min"] == min(fe) and st["max"] == max(fe)
    assert st["mean"] == pytest.approx(math.fsum(fe) / 50, rel=1e-12)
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
    import pyarrow as pa  # noqa: PLC0415 - pyarrow is optional (results.csv without it)
    import pyarrow.parquet as pq  # noqa: PLC0415 - pyarrow is optional (results.csv without it)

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
