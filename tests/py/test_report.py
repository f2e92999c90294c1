"""The report's logic on synthetic data: the paper-claims criteria, timing, accuracy and the
report of a run folder by its status (ok, guard, lost, timeout, no run.json).

Each criterion is checked with a history that meets it and one that does not, so that a
criterion that always passes (or always fails) is caught. No C program is needed.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ctfsil import report
from ctfsil.report import CRITERIA, PERIOD_DAYS, evaluate_claims

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "harness" / "scenarios" / "paper.json"


def good_history(days: float = 54.6372, n: int = 5000) -> dict[str, np.ndarray]:
    """A history that meets every claim of docs/model.md §7."""
    t = np.linspace(0.0, days, n)
    decay = np.exp(-t / 4.0)
    fast = np.exp(-t / 1.5)  # thrust: < 0.1 mN from day 5 on
    return {
        "t_days": t,
        "pos_err_km": 290.0 * decay,  # < 1 km after ~23 days
        "alpha": 0.1 * decay,
        "beta": -0.1 * decay,
        "Ld_m": 35.0 - 10.0 * decay,
        "thrust_N": np.c_[1.2e-3 * fast, -0.8e-3 * fast, 0.5e-3 * fast] + 1e-6,
        "transverse_N": np.c_[20e-6 * fast, 10e-6 * fast] + 1e-6,  # 1.7 uN at day 5
        "coulomb_N": 2e-6 * (1 - decay) + 1e-7,  # up to 2.1 uN
        "q1_C": 1.8e-6 * np.exp(-((t - 1.0) / 2.0) ** 2) + 0.5e-6,  # peak 2.3 uC at day 1
    }


def verdicts(claims) -> dict[str, bool | None]:
    return {c.key: c.reproduced for c in claims}


def test_good_history_reproduces_every_claim():
    v = verdicts(evaluate_claims(good_history()))
    assert set(v) == set(CRITERIA)
    assert all(v.values()), v


@pytest.mark.parametrize("key, spoil", [
    ("position", lambda h: h["pos_err_km"].__setitem__(h["t_days"] > 40.0, 3.0)),
    ("attitude", lambda h: h["beta"].__setitem__(h["t_days"] > 30.0, 0.02)),
    ("attitude", lambda h: h["alpha"].__setitem__(h["t_days"] > 50.0, -0.011)),
    ("length", lambda h: h["Ld_m"].__setitem__(h["t_days"] > 28.0, 34.8)),
    ("thrust_max", lambda h: h["thrust_N"].__setitem__((0, 1), 1.6e-3)),
    ("thrust_late", lambda h: h["thrust_N"].__setitem__((h["t_days"] > 10.0, 2), 1.6e-3)),
    ("micro_forces", lambda h: h["coulomb_N"].__setitem__(h["t_days"] > 20.0, 150e-6)),
    ("micro_forces", lambda h: h["transverse_N"].__setitem__((h["t_days"] > 6.0, 0), -120e-6)),
    ("charge", lambda h: h["q1_C"].__setitem__(slice(None), h["q1_C"] * 100.0)),
    ("charge", lambda h: h["q1_C"].__setitem__(slice(None), h["q1_C"] * 0.1)),
])
def test_a_history_that_misses_one_criterion(key, spoil):
    h = good_history()
    spoil(h)
    v = verdicts(evaluate_claims(h))
    assert v[key] is False, v
    # both thrust criteria are 1.5 mN: a late excess is also an excess over the run
    also = {"thrust_max"} if key == "thrust_late" else set()
    assert all(ok for k, ok in v.items() if k != key and k not in also), v


def test_thresholds_are_the_documented_numbers():
    # just inside and just outside each numerical threshold
    h = good_history()
    late = h["t_days"] >= 30.0
    tol = CRITERIA["position"]["max_km"]
    h["pos_err_km"][late] = tol * 0.999
    assert verdicts(evaluate_claims(h))["position"] is True
    h["pos_err_km"][late] = tol * 1.001
    assert verdicts(evaluate_claims(h))["position"] is False
    h = good_history()
    h["Ld_m"][h["t_days"] >= PERIOD_DAYS] = 35.0 + 0.099
    assert verdicts(evaluate_claims(h))["length"] is True
    h["Ld_m"][h["t_days"] >= PERIOD_DAYS] = 35.0 - 0.101
    assert verdicts(evaluate_claims(h))["length"] is False
    h = good_history()
    h["thrust_N"][0, 0] = -1.4999e-3  # "less than 1.5 mN"
    assert verdicts(evaluate_claims(h))["thrust_max"] is True
    h["thrust_N"][0, 0] = -1.5e-3
    assert verdicts(evaluate_claims(h))["thrust_max"] is False
    # the attitude criterion starts at one period, not before
    h = good_history()
    h["alpha"][(h["t_days"] > 20.0) & (h["t_days"] < PERIOD_DAYS - 0.01)] = 0.5
    assert verdicts(evaluate_claims(h))["attitude"] is True


def test_target_length_comes_from_the_scenario():
    h = good_history()
    h["Ld_m"] = 30.0 - 5.0 * np.exp(-h["t_days"] / 4.0)
    assert verdicts(evaluate_claims(h))["length"] is False
    assert verdicts(evaluate_claims(h, target_Ld_m=30.0))["length"] is True


def test_a_stopped_run_reproduces_nothing_and_says_why():
    h = good_history()
    why = "divergence guard at step 130 (t = 0.015 days): thrust beyond the guard"
    claims = evaluate_claims(h, stopped=why)
    assert all(c.reproduced is False for c in claims)
    assert all(why in c.reason for c in claims)
    assert all(c.verdict == "NOT reproduced" for c in claims)


def test_a_run_of_unknown_outcome_reproduces_nothing():
    """No run.json: a claim the history meets is not evaluated, a missed one stays missed."""
    why = "no run.json in the run folder"
    claims = evaluate_claims(good_history(), unconfirmed=why)
    assert all(c.reproduced is None and why in c.reason for c in claims)
    h = good_history()
    h["q1_C"] *= 100.0
    v = verdicts(evaluate_claims(h, unconfirmed=why))
    assert v["charge"] is False
    assert all(ok is None for k, ok in v.items() if k != "charge"), v


def test_a_short_run_leaves_the_late_claims_unevaluated():
    h = good_history(days=2.0, n=500)
    v = verdicts(evaluate_claims(h, planned_days=54.6372))
    for k in ("position", "attitude", "length", "thrust_late", "micro_forces"):
        assert v[k] is None, (k, v)
    assert v["thrust_max"] is True and v["charge"] is True


# --- timing ---------------------------------------------------------------------------------


def fake_log(n: int = 200, resend_at: int = 50):
    """A lockstep log: state k at 1000 k us, command 80 us later, one re-send of resend_at."""
    seq = list(range(n)) + [resend_at, n]
    resend = [0] * n + [1, 0]
    flags = [0] * n + [0, 1]
    s_us = [1000 * k for k in range(n)] + [1000 * resend_at + 500, 1000 * n]
    order = np.argsort(np.array(s_us), kind="stable")
    st = {"seq": np.array(seq)[order], "resend": np.array(resend)[order],
          "flags": np.array(flags)[order], "log_us": np.array(s_us)[order],
          "wall_ns": np.array(s_us)[order] * 1000, "tau": np.zeros(n + 2),
          "x": np.zeros((n + 2, 12))}
    cm = {"seq": np.arange(n), "state_seq": np.arange(n), "log_us": 1000 * np.arange(n) + 80,
          "compute_ns": np.r_[np.full(n - 1, 30_000), 90_000], "flags": np.zeros(n, int)}
    he = {"seq": np.array([0, 1]), "steps": np.array([100, n]), "overruns": np.array([0, 0]),
          "deadline_slips": np.array([0, 0]), "stale_inputs": np.array([0, 0]),
          "rejected": np.array([0, 0]), "duplicates": np.array([0, 1]),
          "last_error": np.array([0, 0]), "mode": np.array([0, 0]), "flags": np.array([0, 1]),
          "log_us": np.array([0, 1000 * n])}
    return SimpleNamespace(state=st, command=cm, health=he, truth={})


def test_timing_from_a_log():
    log = fake_log()
    t = report.timing(log, {"mode": "lockstep", "sim_summary": {"wall_s": 0.2}}, 10.0)
    assert t["compute_us"]["median"] == pytest.approx(30.0)
    assert t["compute_us"]["max"] == pytest.approx(90.0)
    assert t["latency_state_to_command_us"]["median"] == pytest.approx(80.0)
    assert t["latency_state_to_command_us"]["n"] == 200
    assert t["plant_step_command_to_next_state_us"]["median"] == pytest.approx(920.0)
    assert t["round_trip_state_to_next_state_us"]["median"] == pytest.approx(1000.0)
    # 201 state messages: seqs 0..199 and one re-send of 50, which is not another step
    assert t["real_time_factor"] == pytest.approx(200 * 10.0 / 0.2)
    assert t["state_resends"] == 1 and t["states"] == 201 and t["end_of_run_messages"] == 1
    assert t["simulated_steps"] == 200
    assert t["health"]["duplicates"] == 1 and t["health"]["final"] is True


def resend_log():
    """Ten steps (seqs 0..9) of 5 s, 1 ms of wall time apart, then END_OF_RUN (seq 10) at
    10 ms; seq 3 re-sent twice, seq 7 once, and the first transmission of seq 4 missing
    from the log (only its re-send arrived): 13 state messages, 10 steps."""
    rows = [(k, 0, 0, k * 1_000_000) for k in range(10) if k != 4]
    rows += [(3, 1, 0, 3_400_000), (3, 2, 0, 3_800_000), (7, 1, 0, 7_500_000),
             (4, 1, 0, 4_500_000), (10, 0, 1, 10_000_000)]
    rows.sort(key=lambda r: r[3])
    seq, resend, flags, wall = (np.array(c) for c in zip(*rows))
    st = {"seq": seq, "resend": resend, "flags": flags, "wall_ns": wall,
          "log_us": wall // 1000, "tau": np.zeros(len(seq)), "x": np.zeros((len(seq), 12))}
    return SimpleNamespace(state=st, command={}, health={}, truth={})


def test_real_time_factor_counts_each_state_seq_once():
    """docs/sil.md (b): simulated time = distinct state seqs x dt; a re-send is no step."""
    t = report.timing(resend_log(), {"mode": "lockstep"}, 5.0)
    # no plant summary: wall time is the span of wall_ns, 0 .. 10 ms
    assert t["wall_s"] == pytest.approx(0.010)
    assert t["real_time_factor"] == pytest.approx(10 * 5.0 / 0.010)  # 5000, not 13 x 5 / 0.01
    assert t["simulated_s"] == pytest.approx(10 * 5.0)
    assert t["states"] == 13 and t["state_resends"] == 4 and t["end_of_run_messages"] == 1
    assert t["simulated_steps"] == 10
    # the plant's own wall time wins when it reported one
    t = report.timing(resend_log(), {"mode": "lockstep", "sim_summary": {"wall_s": 0.5}}, 5.0)
    assert t["real_time_factor"] == pytest.approx(10 * 5.0 / 0.5)


# --- accuracy -------------------------------------------------------------------------------


def test_accuracy_measures_the_largest_relative_difference():
    from ctfsil import model
    from ctfsil.scenario import load_scenario

    s = load_scenario(PAPER)
    p = model.PlantParams.from_scenario(s)
    Xr = model.target_state(p, s)
    n = 100
    rng = np.random.default_rng(0)
    dev = rng.normal(size=(n, 12)) * np.r_[1e-5, 1e-5, 1e-5, 0.1, 0.1, 1e-8, 1e-6, 1e-6, 1e-6,
                                             0.1, 0.1, 1e-8]
    Xa = Xr + dev
    Xb = Xa.copy()
    Xb[37, 3] += 3e-9 * np.max(np.abs(dev[:, 3]))  # 3e-9 of alpha's excursion at step 37

    def fake(X):
        return SimpleNamespace(state={"seq": np.arange(n), "tau": np.arange(n) * 1.0,
                                      "x": X, "resend": np.zeros(n, int)},
                               command={})

    acc = report.accuracy(fake(Xa), fake(Xb), s)
    assert acc["components"]["alpha"]["at_step"] == 37
    assert acc["components"]["alpha"]["max_rel"] == pytest.approx(3e-9, rel=1e-3)
    assert acc["within_tol"] and acc["max_rel"] == pytest.approx(3e-9, rel=1e-3)
    Xb[60, 5] += 2e-6 * np.max(np.abs(dev[:, 5]))
    acc = report.accuracy(fake(Xa), fake(Xb), s)
    assert not acc["within_tol"] and acc["first_step_over_tol"] == 60


def test_report_of_a_synthetic_run_folder(tmp_path):
    """A run folder whose 'log' is a short reference closed loop of the paper scenario: the
    report, figures and summary are written and the run that hit a guard is flagged."""
    from ctfsil import closedloop

    r = closedloop.run_closed_loop(PAPER, steps=40)
    r.save(tmp_path / "run.npz")
    (tmp_path / "run.json").write_text(json.dumps({
        "scenario": str(PAPER), "status": "guard", "mode": "lockstep",
        "guard": {"step": 40, "t_days": 40 * 10 / 86400, "reason": "thrust beyond the guard"},
        "message": "synthetic"}))
    md = report.make_report(tmp_path, reference=None)
    text = md.read_text()
    assert "NOT reproduced" in text and "thrust beyond the guard" in text
    assert "(d) Why the run diverged" in text
    sm = json.loads((tmp_path / "summary.json").read_text())
    assert all(c["reproduced"] is False for c in sm["claims"])
    assert sm["diagnostics"]["weights_at_X0"]["eps"] == pytest.approx(25.0 / 3.89e8)
    for f in ("fig04_srp.png", "fig05_trajectory.png", "fig06_position_error.png",
              "fig07_libration.png", "fig08_length.png", "fig09_thrust.png",
              "fig10_libration_control.png", "fig11_coulomb.png", "fig12_charge.png"):
        assert (tmp_path / f).stat().st_size > 1000, f


# --- the report of a run folder, by status ---------------------------------------------------


@pytest.fixture(scope="module")
def closed_loop_npz(tmp_path_factory) -> Path:
    """A 40-step reference closed loop of the paper scenario as a run's log (run.npz)."""
    from ctfsil import closedloop

    p = tmp_path_factory.mktemp("closed_loop") / "run.npz"
    closedloop.run_closed_loop(PAPER, steps=40).save(p)
    return p


@pytest.fixture
def run_folder(tmp_path, closed_loop_npz, monkeypatch):
    """run_folder(run_json or None) -> a run folder with the closed loop as run.npz and that
    run.json (none for None). The figures are not drawn (test_report_of_a_synthetic_run_folder
    draws them)."""
    monkeypatch.setattr(report, "figures", lambda *a, **k: [])

    def make(run: dict | None) -> Path:
        shutil.copy(closed_loop_npz, tmp_path / "run.npz")
        if run is not None:
            (tmp_path / "run.json").write_text(json.dumps({"scenario": str(PAPER), **run}))
        return tmp_path

    return make


def summary_of(rd: Path) -> dict:
    return json.loads((rd / "summary.json").read_text())


def szebehely_lambda(nu: float) -> float:
    """The unstable eigenvalue of the CRTBP at L2 (Szebehely), per unit tau."""
    from ctfsil import design

    x = design.control.x_l2(nu)
    c2 = (1 - nu) / (1 + x) ** 3 + nu / x**3
    return math.sqrt((c2 - 2 + math.sqrt(9 * c2 * c2 - 8 * c2)) / 2)


def test_a_missing_run_json_is_status_unknown_not_ok(run_folder):
    rd = run_folder(None)
    text = report.make_report(rd, reference=None, scenario=PAPER).read_text()
    sm = summary_of(rd)
    assert sm["status"] == "unknown" and "no run.json" in sm["message"]
    assert "status: **unknown**" in text and "**ok**" not in text
    assert not any(c["reproduced"] for c in sm["claims"])
    assert not any(c["verdict"] == "reproduced" for c in sm["claims"])


def test_a_run_json_without_status_is_status_unknown(run_folder):
    rd = run_folder({"mode": "lockstep", "message": "normal end"})
    report.make_report(rd, reference=None)
    sm = summary_of(rd)
    assert sm["status"] == "unknown" and "run.json has no status" in sm["message"]
    assert not any(c["reproduced"] for c in sm["claims"])


@pytest.mark.parametrize("status, message", [
    ("lost", "ctf-sim: no command for state seq 17 after 5 re-sends"),
    ("timeout", "the run took longer than 60 s"),
])
def test_a_lost_or_timed_out_run_reproduces_nothing_and_says_why(run_folder, status, message):
    rd = run_folder({"status": status, "mode": "lockstep", "message": message})
    text = report.make_report(rd, reference=None).read_text()
    sm = summary_of(rd)
    assert sm["status"] == status and f"status: **{status}**" in text
    assert all(c["reproduced"] is False for c in sm["claims"])
    assert all(f"run status {status}: {message}" in c["reason"] for c in sm["claims"])
    assert sm["diagnostics"] is None and "(d) Why the run diverged" not in text


def test_a_guard_stopped_run_with_a_thrust_bound(run_folder):
    """The paper's start needs more than 1.5 mN with any controller (docs/design.md §4): the
    report of its guard-stopped run renders, says it stopped, and gives the bound."""
    from ctfsil.scenario import load_scenario

    s = load_scenario(PAPER)
    why = "thrust beyond the guard"
    rd = run_folder({"status": "guard", "mode": "lockstep", "message": "synthetic",
                     "guard": {"step": 40, "t_days": 40 * 10 / 86400, "reason": why}})
    text = report.make_report(rd, reference=None).read_text()
    sm = summary_of(rd)
    assert "status: **guard**" in text
    assert all(c["reproduced"] is False for c in sm["claims"])
    assert all(c["reason"].startswith("run stopped early: divergence guard at step 40")
               and why in c["reason"] for c in sm["claims"])
    b = sm["thrust_bound"]
    assert sm["thrust_bound_unavailable"] is None
    lam = szebehely_lambda(s.nu)
    assert b["lam"] == pytest.approx(lam, rel=1e-7)
    assert b["doubling_days"] == pytest.approx(math.log(2.0) / (lam * s.omega) / 86400.0,
                                               rel=1e-7)
    assert b["per_axis_N"] == pytest.approx(38.4e-3, rel=2e-3)  # docs/design.md §5
    c = {x["key"]: x for x in sm["claims"]}["thrust_max"]
    assert c["verdict"] == "not physically possible" and "38.4 mN" in c["impossible"]
    assert "any controller needs >= 38.4 mN per axis at t = 0" in text
    assert "(d) Why the run diverged" in text
    assert sm["period_days"] == pytest.approx(2.0 * math.pi / s.omega / 86400.0, rel=1e-15)


def test_an_unavailable_thrust_bound_is_reported_with_its_reason(run_folder, monkeypatch):
    import scipy.linalg as sla

    from ctfsil import design

    def no_bound(s):  # a Riccati equation without a stabilising solution (B = 0, A = 1)
        return sla.solve_continuous_are(np.eye(1), np.zeros((1, 1)), np.eye(1), np.eye(1))

    monkeypatch.setattr(design, "thrust_lower_bound", no_bound)
    rd = run_folder({"status": "ok", "mode": "lockstep", "message": "normal end"})
    text = report.make_report(rd, reference=None).read_text()
    sm = summary_of(rd)
    assert sm["thrust_bound"] is None
    assert sm["thrust_bound_unavailable"].startswith("LinAlgError: ")
    assert "thrust bound (docs/design.md §4): not available (LinAlgError: " in text
    c = {x["key"]: x for x in sm["claims"]}["thrust_max"]
    assert "needs >=" not in c["ours"] and c["impossible"] == ""


def test_an_unexpected_error_of_the_thrust_bound_is_not_swallowed(run_folder, monkeypatch):
    from ctfsil import design

    def broken(s):
        raise RuntimeError("a bug in the bound")

    monkeypatch.setattr(design, "thrust_lower_bound", broken)
    rd = run_folder({"status": "ok", "mode": "lockstep", "message": "normal end"})
    with pytest.raises(RuntimeError, match="a bug in the bound"):
        report.make_report(rd, reference=None)
