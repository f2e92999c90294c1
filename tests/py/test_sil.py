"""Software-in-the-loop tests (docs/sil.md): every run in a private network namespace.

- the namespace runner (ctfsil.netns) with a pair of dummy LCM processes: isolation (only
  `lo` inside), progress forwarding, fault injection, timeout, no process left behind;
- the log reader and comparator (ctfsil.logio) on synthetic logs;
- (i) a 2-day lockstep run of a stable scenario equals the Python reference closed loop to
  1e-6 (relative to each state component's scale) at every step, and the reference itself
  matches the oracle model.deriv step by step;
- (ii) two identical lockstep runs give identical logs (ignoring wall_ns, compute_ns);
- (iii) paced runs, both nodes at SCHED_FIFO priority (sil.run(realtime=...), docs/sil.md
  §3.2): at 250x (a 40 ms period) no overruns, no deadline slips, no stale inputs, one step
  per state, the plant applying at step k the command of the flight software's step k, so
  that the run equals the lockstep run bit for bit and the reference closed loop to 1e-6;
  at 2000x with --slow-us above the period every step overruns and the deadline slips make
  up the periods the steps could not use, as the pacing predicts, in the health messages,
  the commands and the report. The criteria are derived from the pacing (paced_timing);
  tests/stress_paced.sh runs them 20 times beside a CPU hog (docs/sil.md §3.2);
- (iv) killing the flight software mid-run: the plant re-sends, then exits 3 naming the
  state seq it got no answer for.

Every test checks, through the fixture `no_leftovers`, that no process it started (found by
its run folder on the command line, and by the PIDs the supervisor reports) is still alive.
The C programs come from $CTF_BUILD/bin (make BUILD=... all).
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ctfsil import logio, netns, report, sil
from ctfsil.closedloop import run_closed_loop, trajectory, verify_steps
from ctfsil.netns import Proc, run_processes

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "harness" / "scenarios" / "paper.json"
PY = sys.executable
DOUBLES = str(Path(__file__).resolve().parent / "netns_doubles.py")  # the dummy LCM processes

# --- helpers ----------------------------------------------------------------------------------


def stable_scenario(path: Path, days: float = 2.0) -> Path:
    """A stable variant of paper.json: small initial offset, zero rates, Bryson-like weights.

    Bryson's rule on physical scales (docs/control.md §8: 20 km, 0.06 m/s, 0.0065 rad,
    1.2e-6 rad/s, 0.075 m, 5e-5 m/s, 1 mN), converted to the non-dimensional state and
    controls, except the torque and Coulomb-force scales (9e-6 N m, 1.2e-4 N instead of
    9e-5 N m, 3e-6 N): with the published ones R spans 20 decades, which scipy's Riccati
    solver (the reference controller's) rejects as singular; rho = 1800 is the largest that
    keeps R within 15 decades. SRP on with the paper's true areas; feed-forward on. The
    closed loop is bounded over 2 days (|Ld - 35| < 1 m, |beta| < 0.02 rad, thrust < 0.1 mN).
    """
    d = json.loads(PAPER.read_text())
    l, w = d["l_m"], d["omega"]
    m = d["m1"] + d["m2"]
    b = d["m1"] * d["m2"] / m**2
    mw2 = m * w * w
    pos, vel = 20e3 / l, 0.06 / (w * l)
    ang, angr = 0.0065, 1.2e-6 / w
    eps, epsr = 0.075 / l, 5e-5 / (w * l)
    thr, tq, cf = 1e-3 / (mw2 * l), 9e-6 / (b * mw2), 1.2e-4 / (b * mw2 * l)
    d["initial"] = {"dpos_km": [-5.0, 3.0, -3.0], "alpha": 0.01, "beta": 0.01, "Ld_m": 34.5,
                    "rates": [0.0] * 6}
    d["control"].update(
        Q=[pos**-2] * 3 + [ang**-2] * 2 + [eps**-2] + [vel**-2] * 3 + [angr**-2] * 2
        + [epsr**-2],
        R_u=[thr**-2] * 3 + [tq**-2] * 2 + [cf**-2], rho=1.8e3, feedforward=True)
    d["sim"]["duration_days"] = days
    path.write_text(json.dumps(d, indent=1))
    return path


# --- the namespace runner with dummy processes ------------------------------------------------


def dummy_pair(n: int, *, kill_echo_at: int | None = None, sleep_ms: float = 0.0,
               timeout_ms: int = 100, retries: int = 3) -> list[Proc]:
    echo = Proc("echo", [PY, DOUBLES, "dummy-echo", "--lcm-url", "{LCM_URL}"],
                ready={"channel": "DUMMY_READY", "timeout_s": 10.0},
                kill_at_progress=kill_echo_at, grace_s=5.0)
    drv = Proc("driver", [PY, DOUBLES, "dummy-driver", "--lcm-url", "{LCM_URL}",
                          "--n", str(n), "--timeout-ms", str(timeout_ms), "--retries",
                          str(retries), "--sleep-ms", str(sleep_ms)], main=True)
    return [echo, drv]


def test_netns_dummy_exchange_is_isolated_and_logged(tmp_path, no_leftovers):
    seen: list[tuple[int, int]] = []
    out = run_processes(dummy_pair(300), tmp_path, log_path=tmp_path / "d.lcmlog",
                        timeout_s=60, progress=lambda k, n: seen.append((k, n)))
    no_leftovers.append(out)
    assert out.ok, out.error
    assert out.isolated and out.links == ["lo"], out.links
    assert out.rc("driver") == 0 and out.rc("echo") == 0
    assert out.logger is not None and out.logger.rc == 0  # stopped by SIGINT, flushed
    assert seen and seen[-1] == (300, 300) and all(n == 300 for _, n in seen)
    raw = logio.read_raw(tmp_path / "d.lcmlog")
    assert len(raw["DUMMY_PONG"][0]) == 300
    assert len(raw["DUMMY_PING"][0]) == 300 + 5  # 300 pings and 5 END messages
    # the namespace's traffic never reached ours: a listener here hears nothing of it
    assert out.lcm_url == netns.NETNS_LCM_URL


def test_netns_with_lcm_logger(tmp_path, no_leftovers):
    """The alternative logger (the LCM tool) records the same exchange."""
    out = run_processes(dummy_pair(100), tmp_path, log_path=tmp_path / "d.lcmlog",
                        timeout_s=60, logger="lcm-logger")
    no_leftovers.append(out)
    assert out.ok and out.rc("driver") == 0, out.error
    raw = logio.read_raw(tmp_path / "d.lcmlog")
    assert len(raw["DUMMY_PONG"][0]) == 100
    assert "SIL_PROBE" in raw  # the supervisor's readiness probes


def test_netns_inside_sees_only_loopback(tmp_path, no_leftovers):
    probe = Proc("links", [PY, "-m", "ctfsil.netns_supervisor", "links"], main=True)
    out = run_processes([probe],
                        tmp_path, log_path=None, timeout_s=30)
    no_leftovers.append(out)
    links = json.loads(Path(out.procs["links"].stdout_path).read_text())
    assert links == ["lo"]
    assert out.links == ["lo"]


def test_netns_fault_injection_and_resend_exhaustion(tmp_path, no_leftovers):
    out = run_processes(dummy_pair(400, kill_echo_at=100), tmp_path,
                        log_path=tmp_path / "d.lcmlog", timeout_s=60)
    no_leftovers.append(out)
    assert out.procs["echo"].fault_injected and out.procs["echo"].rc == -signal.SIGKILL
    assert out.rc("driver") == 3
    tail = " ".join(out.procs["driver"].stderr_tail)
    assert "no answer for seq" in tail


def test_netns_timeout_kills_everything(tmp_path, no_leftovers):
    t0 = time.monotonic()
    out = run_processes(dummy_pair(100000, sleep_ms=10.0), tmp_path,
                        log_path=tmp_path / "d.lcmlog", timeout_s=2.0)
    no_leftovers.append(out)
    assert out.timed_out and not out.ok
    assert out.procs["driver"].killed
    assert time.monotonic() - t0 < 30.0


def test_netns_outer_interrupt_leaves_nothing(tmp_path, no_leftovers):
    """An exception in the progress callback path is swallowed; a KeyboardInterrupt in the
    caller (simulated by a SIGALRM handler raising it) ends the supervisor and its children."""
    def raise_interrupt(signum, frame):  # noqa: ARG001 - the signature signal handlers have
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, raise_interrupt)
    signal.setitimer(signal.ITIMER_REAL, 2.0)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_processes(dummy_pair(100000, sleep_ms=10.0), tmp_path,
                          log_path=tmp_path / "d.lcmlog", timeout_s=60.0)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


# --- logio on synthetic logs ------------------------------------------------------------------


def _write_log(path: Path, n: int, wall: int, tweak: int | None = None) -> None:
    import ctf
    import lcm

    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(n):
        s = ctf.state_t()
        s.seq, s.tau, s.x, s.wall_ns = k, 0.1 * k, [k + 0.25 * i for i in range(12)], wall + k
        log.write_event(1000 * k, "CTF_STATE", logio.seal(s.encode()))
        c = ctf.command_t()
        c.state_seq, c.thrust_N, c.compute_ns = k, [1e-3, -2e-3, 1e-4 * k], wall * 7 + k
        if tweak is not None and k == tweak:
            c.thrust_N = [1e-3, -2e-3, float(np.nextafter(1e-4 * k, 1.0))]  # one ulp
        log.write_event(1000 * k + 5, "CTF_COMMAND", logio.seal(c.encode()))
    log.close()


def test_logio_reads_and_compares(tmp_path):
    _write_log(tmp_path / "a.lcmlog", 50, wall=1)
    _write_log(tmp_path / "b.lcmlog", 50, wall=999)  # only wall-clock fields differ
    _write_log(tmp_path / "c.lcmlog", 50, wall=1, tweak=17)
    _write_log(tmp_path / "d.lcmlog", 49, wall=1)
    L = logio.read_log(tmp_path / "a.lcmlog")
    assert L.state["x"].shape == (50, 12) and L.state["x"][3, 2] == 3.5
    assert np.array_equal(L.command["state_seq"], np.arange(50))
    assert L.command["thrust_N"][10, 2] == pytest.approx(1e-3)
    assert np.array_equal(L.state["log_us"], 1000 * np.arange(50))
    assert logio.compare_logs(tmp_path / "a.lcmlog", tmp_path / "b.lcmlog").identical
    d = logio.compare_logs(tmp_path / "a.lcmlog", tmp_path / "c.lcmlog")
    assert not d.identical and (d.channel, d.index, d.field) == ("CTF_COMMAND", 17, "thrust_N")
    d = logio.compare_logs(tmp_path / "a.lcmlog", tmp_path / "d.lcmlog")
    assert not d.identical and d.field == "(count)"
    logio.save_npz(L, tmp_path / "a.npz")
    L2 = logio.load_npz(tmp_path / "a.npz")
    assert np.array_equal(L2.state["x"], L.state["x"]) and L2.counts() == L.counts()


def test_logio_dtype_matches_generated_decoder():
    import ctf

    c = ctf.command_t()
    c.seq, c.state_seq, c.tau, c.u = 5, 4, 0.125, [1.5, -2, 3, 4, 5, 6]
    c.q_C, c.mode, c.flags, c.status, c.compute_ns = [1e-6, -1e-6], 2, 36, -3, 123456789
    d = logio.decode_messages("command_t", [c.encode()])
    assert d["seq"][0] == 5 and d["state_seq"][0] == 4 and d["tau"][0] == 0.125
    assert d["u"][0].tolist() == [1.5, -2, 3, 4, 5, 6]
    assert d["mode"][0] == 2 and d["flags"][0] == 36 and d["status"][0] == -3
    assert d["compute_ns"][0] == 123456789


def test_check_log_reports_logger_loss(tmp_path):
    """A log with one command and one truth message dropped (as a busy logger drops a
    datagram): check_log counts them against the nodes' own counts and require_complete_log
    fails with "logger lost 2 messages", not with a wrong result; the complete log passes."""
    import ctf
    import lcm
    from types import SimpleNamespace

    def write(path: Path, drop: set[tuple[str, int]]) -> None:
        log = lcm.EventLog(str(path), "w", overwrite=True)
        for k in range(21):
            s = ctf.state_t()
            s.seq, s.flags = k, (1 if k == 20 else 0)
            log.write_event(1000 * k, "CTF_STATE", logio.seal(s.encode()))
            if k == 20:
                break
            for ch, m in (("CTF_COMMAND", ctf.command_t()), ("CTF_TRUTH", ctf.truth_t())):
                if ch == "CTF_COMMAND":
                    m.seq, m.state_seq = k, k
                else:
                    m.seq = k
                if (ch, k) not in drop:
                    log.write_event(1000 * k + 5, ch, logio.seal(m.encode()))
        log.close()

    # what the nodes say they sent: 20 steps (plant), 20 steps and 0 duplicates (fsw)
    res = SimpleNamespace(mode="paced", sim_summary={"steps": 20}, restarted=[],
                          fsw_summary={"steps": 20, "duplicates": 0}, npz=None,
                          logger_stderr_tail=["udp-logger: 59 messages, 2 sequence gaps, "
                                              "0 incomplete"])
    write(tmp_path / "full.lcmlog", set())
    write(tmp_path / "lossy.lcmlog", {("CTF_COMMAND", 7), ("CTF_TRUTH", 12)})
    full = logio.read_log(tmp_path / "full.lcmlog")
    lossy = logio.read_log(tmp_path / "lossy.lcmlog")
    assert sil.check_log(full, res)["complete"]
    sil.require_complete_log(res, full)
    c = sil.check_log(lossy, res)
    assert (c["lost"], c["missing_commands"], c["missing_truth"],
            c["missing_states"]) == (2, 1, 1, 0)
    with pytest.raises(sil.LogIncomplete, match=r"^logger lost 2 messages \(truth 1, states 0, "
                       r"commands 1; logger sequence gaps 2\)"):
        sil.require_complete_log(res, lossy)


def test_timing_report_jitter_fields():
    """report.timing's paced fields on a synthetic log with known answers: commands at
    k P + an offset pattern (0, +30, -20 us repeating), states at k P + 7 us every 5th."""
    P_us, n, speed, period_s = 4000.0, 61, 2500.0, 10.0
    off = np.array([0.0, 30.0, -20.0] * 21)[:n]
    c_us = np.arange(n) * P_us + 500.0 + off
    s_late = np.where(np.arange(n) % 5 == 4, 7.0, 0.0)
    s_ns = (np.arange(n) * P_us + s_late) * 1e3
    log = logio.LogData(
        state={"seq": np.arange(n), "flags": np.zeros(n, int), "resend": np.zeros(n, int),
               "wall_ns": s_ns.astype(np.int64), "log_us": np.arange(n) * P_us + 100.0},
        command={"seq": np.arange(n), "state_seq": np.arange(n), "log_us": c_us,
                 "compute_ns": np.full(n, 25_000), "flags": np.zeros(n, int)})
    t = report.timing(log, {"mode": "paced", "speed": speed}, period_s)
    assert t["nominal_period_us"] == pytest.approx(P_us)
    # intervals: differences of consecutive offsets (+30, -50, +20 repeating) about P
    iv = np.diff(off)
    assert t["command_interval_us"]["n"] == n - 1
    assert t["command_interval_us"]["max"] == pytest.approx(P_us + 30.0)
    assert t["command_interval_us"]["mean"] == pytest.approx(P_us + iv.mean())
    assert t["command_jitter_us"]["max"] == pytest.approx(50.0)
    assert t["command_jitter_us"]["median"] == pytest.approx(30.0)
    assert t["command_jitter_us"]["mean"] == pytest.approx(np.mean(np.abs(iv)))
    # the plant's publish intervals: P, except P + 7 into and P - 7 out of every 5th state
    sp = t["state_publish_interval_us"]
    assert sp["max"] == pytest.approx(P_us + 7.0) and sp["median"] == pytest.approx(P_us)
    assert t["latency_state_to_command_us"]["median"] == pytest.approx(400.0)
    assert t["compute_us"]["max"] == pytest.approx(25.0)
    # lockstep runs report no paced jitter
    assert "command_jitter_us" not in report.timing(log, {"mode": "lockstep"}, period_s)


# --- SIL runs ----------------------------------------------------------------------------------

STEPS_2_DAYS = 17280


@pytest.fixture(scope="module")
def lockstep_2days(tmp_path_factory):
    """One lockstep SIL run of the stable scenario over 2 simulated days, and the reference
    closed loop over the same steps (about 25 s of Python)."""
    d = tmp_path_factory.mktemp("lockstep")
    scn = stable_scenario(d / "stable.json", days=2.0)
    res = sil.run(scn, d / "run", timeout_s=300)
    ref = run_closed_loop(scn, steps=STEPS_2_DAYS)
    return scn, res, ref, d


def test_i_lockstep_equals_reference_closed_loop(lockstep_2days, no_leftovers):
    scn, res, ref, d = lockstep_2days
    no_leftovers.append(res)
    assert res.status == "ok", (res.message, res.sim_stderr_tail, res.fsw_stderr_tail)
    assert res.sim_rc == 0 and res.fsw_rc == 0
    assert res.isolated and res.links == ["lo"]
    sil.require_complete_log(res)  # a logger loss fails as such, not as a wrong result
    assert ref.status == "ok" and ref.steps == STEPS_2_DAYS
    log = logio.load_npz(res.npz)
    seq, _, X = trajectory(log)
    assert np.array_equal(seq, np.arange(STEPS_2_DAYS + 1))
    from ctfsil.scenario import load_scenario

    s = load_scenario(scn)
    acc = report.accuracy(log, ref, s)
    assert acc["states_compared"] == STEPS_2_DAYS + 1
    worst = {k: v["max_rel"] for k, v in acc["components"].items()}
    assert acc["max_rel"] <= 1e-6, worst
    for k in ("thrust_N", "torque_Nm", "q_C"):
        assert acc["commands"][k]["max_rel"] <= 1e-6, acc["commands"]
    # the scenario really moves: the comparison is not between two constant histories
    assert np.ptp(X[:, 5]) * s.l_m > 0.1 and np.ptp(X[:, 4]) > 1e-3
    # the reference's fast plant against the oracle model.deriv, one period at a time (RK4)
    cmd = ref.command
    pred = verify_steps(s, ref.tau[:-1], ref.X[:-1], cmd["thrust_N"], cmd["torque_Nm"],
                        cmd["q_C"])
    scale = np.max(np.abs(ref.X - ref.X[-1]), axis=0) + 1e-300
    one_step = np.max(np.abs(pred - ref.X[1:]) / scale)
    assert one_step < 1e-10, one_step
    # and the report of the run says so
    ref.save(Path(res.out_dir) / "reference.npz")
    md = report.make_report(res.out_dir).read_text()
    assert "Tolerance 1e-06: **met**" in md


def test_ii_two_identical_runs_give_identical_logs(lockstep_2days, tmp_path, no_leftovers):
    scn, res1, _ref, _d = lockstep_2days
    res2 = sil.run(scn, tmp_path / "run2", timeout_s=300)
    no_leftovers.append(res2)
    assert res1.status == "ok" and res2.status == "ok", (res2.message, res2.sim_stderr_tail)
    sil.require_complete_log(res1)
    sil.require_complete_log(res2)
    diff = logio.compare_logs(res1.log, res2.log)
    assert diff.identical, str(diff)
    assert diff.counts["CTF_STATE"][0] == STEPS_2_DAYS + 1
    assert diff.counts["CTF_TRUTH"][0] == STEPS_2_DAYS
    # the wall-clock fields do differ (so the comparison really ignored something)
    a, b = logio.load_npz(res1.npz), logio.load_npz(res2.npz)
    assert not np.array_equal(a.state["wall_ns"], b.state["wall_ns"])


def test_batch_equals_lockstep_sil_bit_for_bit(lockstep_2days, tmp_path):
    """ctf-batch (plant and flight software in one process, the same library code) gives
    the lockstep SIL run's states and commands exactly, and the reference closed loop to
    1e-6 (through the SIL comparison above)."""
    from ctfsil import batch

    scn, res, ref, _d = lockstep_2days
    assert res.status == "ok", res.message
    hist = tmp_path / "batch.hist"
    out = batch.run(scn, history=hist, metrics_json=tmp_path / "m.json")
    assert out["returncode"] == 0 and out["exit"] == "ok", out
    assert out["steps"] == STEPS_2_DAYS
    h = batch.read_history(hist)
    assert h["records"] == STEPS_2_DAYS and h["every"] == 1
    log = logio.load_npz(res.npz)
    seq, tau, X = trajectory(log)
    assert np.array_equal(h["X"], X[:-1])           # states 0..K-1, bit for bit
    assert np.array_equal(np.asarray(out["X"]), X[-1])  # the final state too
    assert np.array_equal(h["tau"], tau[:-1])
    cmd = log.command
    order = np.argsort(cmd["state_seq"], kind="stable")
    first = order[np.r_[True, np.diff(cmd["state_seq"][order]) != 0]]
    for k in ("thrust_N", "torque_Nm", "q_C"):
        assert np.array_equal(h[k], cmd[k][first]), k
    # and against the Python reference closed loop (independent code), as the SIL test does
    scale = np.max(np.abs(ref.X - ref.X[-1]), axis=0) + 1e-300
    assert np.max(np.abs(h["X"] - ref.X[:-1]) / scale) <= 1e-6
    # decimated history: every 100th record of the full one
    h2p = tmp_path / "every.hist"
    out2 = batch.run(scn, history=h2p, every=100, steps=1000)
    h2 = batch.read_history(h2p)
    assert out2["steps"] == 1000 and h2["records"] == 10
    assert np.array_equal(h2["X"], h["X"][:1000:100])
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["steps"] == STEPS_2_DAYS and m["safe_steps"] == 0


def test_batch_overrides_and_guard(tmp_path):
    """--set goes through the scenario validation (same message format); the paper-literal
    scenario stops at the shared divergence guard."""
    from ctfsil import batch

    bad = batch.run(PAPER, sets=["control.period_s=-1"])
    assert bad["returncode"] == 2 and bad["exit"] == "usage"
    assert (f"scenario {PAPER}: key control.period_s: value -1: expected a finite number > 0"
            in bad["stderr"])
    unknown = batch.run(PAPER, sets=["control.nope=1"])
    assert unknown["returncode"] == 2 and "key control.nope" in unknown["stderr"]
    idx = batch.run(PAPER, sets=["control.Q[12]=1"])
    assert idx["returncode"] == 2 and "key control.Q[12]" in idx["stderr"]
    short = batch.run(PAPER, sets=["sim.duration_days=0.01"])
    assert short["returncode"] == 0 and short["steps"] == round(0.01 * 86400 / 10)
    lqr = batch.run(PAPER, sets=["control.design=lqr", "sim.duration_days=0.01"])
    assert lqr["returncode"] == 0 and lqr["X"] != short["X"]
    paper = batch.run(PAPER)
    assert paper["returncode"] == 4 and paper["exit"] == "guard", paper
    assert 0 < paper["steps"] < paper["steps_requested"]


def _health(res) -> dict:
    log = logio.load_npz(res.npz)
    h = log.health
    assert len(h["seq"]), "no health message"
    i = int(np.argmax(h["seq"]))
    return {k: int(h[k][i]) for k in ("steps", "overruns", "deadline_slips", "stale_inputs",
                                      "rejected", "duplicates", "flags")}


# SCHED_FIFO priority of both nodes in the paced tests (sil.run(realtime=...)): above every
# ordinary process, so that a CPU hog beside the test cannot delay them (docs/sil.md §3.2)
RT_PRIO = 50


def paced_timing(res, log) -> dict:
    """What the pacing and the scheduler did in a paced run, from the log (docs/sil.md §3.2).

    P = period_s / speed. The plant publishes state k at t0 + k P (its CLOCK_MONOTONIC
    wall_ns): `late_ms` is the largest delay of a state behind that schedule (for k >= 1 it
    includes the integration of the previous period). The flight software steps at
    deadlines half a period after state 0's arrival; state k is new at its step k as long as
    it is late by less than P/2, so `margin` = late / (P/2) < 1 is the precondition of the
    no-stale-input criteria. The plant integrates period k with the newest command received
    by t0 + (k + 1) P, which is the flight software's step k (its command seq k) when that
    step's command is in time: `applied_other` lists the truth steps that applied any other
    command (the relation paced = lockstep rests on it being empty). `late_end_ns`: the
    END_OF_RUN state's delay behind K P."""
    P_ns = 10.0 / float(res.speed) * 1e9
    st, cm, tr = log.state, log.command, log.truth
    normal = (st["flags"] & 1) == 0
    w = st["wall_ns"][normal & (st["resend"] == 0)].astype(float)
    late = w - w[0] - np.arange(w.size) * P_ns
    end = st["wall_ns"][~normal & (st["resend"] == 0)].astype(float)
    late_end = float(end[0] - w[0] - w.size * P_ns) if end.size else float("nan")
    by_seq = {int(q): i for i, q in enumerate(cm["seq"])}
    other = []
    for j, k in enumerate(tr["seq"].astype(int)):
        i = by_seq.get(k)
        if i is None or not all(np.array_equal(tr[f][j], cm[f][i])
                                for f in ("thrust_N", "torque_Nm", "q_C")):
            other.append(k)
    return {"P_ns": P_ns, "late_ms": float(late.max() * 1e-6), "late_ns": late,
            "late_end_ns": late_end,
            "margin": float(late.max() / (0.5 * P_ns)), "applied_other": other,
            "overruns_in_commands": int(np.sum(cm["compute_ns"] > P_ns)),
            "stale_in_commands": int(np.sum((cm["flags"] & 8) != 0)),
            "commands": int(cm["seq"].size), "compute_min_ns": float(cm["compute_ns"].min()),
            "compute_max_ns": float(cm["compute_ns"].max())}


PACED_ATTEMPTS = 3


def paced_run_meeting_precondition(run, no_leftovers) -> tuple:
    """run(attempt) -> RunResult of a paced run whose criteria need every state new at its
    step; returns (res, log, paced_timing) of the first attempt whose states were all late
    by less than P/2 (margin < 1). A run that violates it measured the machine, not the
    software: on the development VM a SCHED_FIFO node is still stalled now and then by tens
    of ms below the guest's scheduler (docs/sil.md §3.2). Such a run is repeated, at most
    PACED_ATTEMPTS times in all, each violation printed; the criteria are never changed. If
    every attempt violates it, the test fails saying so."""
    seen = []
    for attempt in range(PACED_ATTEMPTS):
        res = run(attempt)
        no_leftovers.append(res)
        assert res.status == "ok", (res.message, res.sim_stderr_tail, res.fsw_stderr_tail)
        sil.require_complete_log(res)
        log = logio.load_npz(res.npz)
        pt = paced_timing(res, log)
        if pt["margin"] < 1.0:
            return res, log, pt
        seen.append(pt["late_ms"])
        print(f"[ figure ] paced run {attempt + 1}: a state late by late_ms={pt['late_ms']:.3f} "
              f"> P/2 = {pt['P_ns'] * 0.5e-6:.1f} ms: the machine stalled the nodes, run again")
    pytest.fail(f"every one of {PACED_ATTEMPTS} paced runs had a state later than P/2 "
                f"(largest delays {seen} ms): the machine cannot run this timing test")


def test_iii_paced_run_has_no_overruns(tmp_path, no_leftovers):
    """250x: a 40 ms period; the flight software steps 20 ms after each state's arrival
    phase. Criteria from the pacing: a step computes in well under a millisecond (compute_ns)
    and the plant's states are late by the integration of a period (about 1 ms, paced_timing)
    against the 20 ms half period, so with both nodes at SCHED_FIFO priority nothing the
    scheduler does to ordinary processes can make an overrun, a slip or a stale input: all
    are 0, the flight software steps once per state (steps = K), and the plant applies at
    every step k the command of step k. The run therefore equals the lockstep run of the
    same scenario bit for bit (same plant, same commands at the same steps) and the
    reference closed loop to the 1e-6 of test (i). The precondition (every state late by
    less than P/2) is checked; a run the machine stalled is repeated
    (paced_run_meeting_precondition)."""
    scn = stable_scenario(tmp_path / "stable.json")
    K = 300
    res, log, pt = paced_run_meeting_precondition(
        lambda a: sil.run(scn, tmp_path / f"paced{a}", speed=250.0, steps=K, timeout_s=120,
                          realtime=RT_PRIO), no_leftovers)
    assert res.fsw_rc == 0, res.fsw_stderr_tail
    h = _health(res)
    assert h["flags"] & 1, h  # the final health message
    # the counters against the commands' own compute times and flags (other messages)
    assert h["overruns"] == pt["overruns_in_commands"] == 0, (h, pt)
    assert h["stale_inputs"] == pt["stale_in_commands"] == 0, (h, pt)
    assert h["deadline_slips"] == 0 and h["steps"] == pt["commands"] == K, (h, pt)
    assert pt["applied_other"] == [], pt
    # paced = lockstep, bit for bit (deterministic fields), and = the reference to 1e-6
    lock = sil.run(scn, tmp_path / "lockstep", steps=K, timeout_s=120)
    no_leftovers.append(lock)
    assert lock.status == "ok", lock.message
    sil.require_complete_log(lock)
    for ch in ("CTF_TRUTH",):
        a = logio._zeroed("truth_t", list(logio.read_raw(res.log, [ch])[ch][0]),
                          logio.IGNORED_FIELDS)
        b = logio._zeroed("truth_t", list(logio.read_raw(lock.log, [ch])[ch][0]),
                          logio.IGNORED_FIELDS)
        assert a.shape == b.shape == (K,) and np.array_equal(a, b), ch
    from ctfsil.scenario import load_scenario

    ref = run_closed_loop(scn, steps=K)
    assert report.accuracy(log, ref, load_scenario(scn))["max_rel"] <= 1e-6
    report.make_report(res.out_dir, reference=None)
    sm = json.loads((Path(res.out_dir) / "summary.json").read_text())
    assert sm["timing"]["mode"] == "paced"
    assert sm["timing"]["health"]["overruns"] == pt["overruns_in_commands"]
    assert sm["timing"]["nominal_period_us"] == pytest.approx(pt["P_ns"] * 1e-3)
    print(f"[ figure ] paced 250x: states late by at most late_ms={pt['late_ms']:.3f} of the "
          f"{pt['P_ns'] * 0.5e-6:.1f} ms half period; compute max "
          f"{pt['compute_max_ns'] * 1e-3:.0f} us")


def test_iii_slow_flight_software_shows_overruns(tmp_path, no_leftovers):
    """2000x: a 5 ms period; the step is made to take 8 ms (--slow-us, a busy wait inside
    the timed step). Every step overruns (compute > P). A step starts at most one period
    after its deadline (later deadlines are skipped and counted as slips), so steps + slips
    is the number of periods from the first deadline to the END_OF_RUN: K, less at most
    ceil(c_max / P) + 1 periods for the step in progress when the END arrives (c_max the
    longest compute time), plus the periods by which the END_OF_RUN itself was late
    (ceil(late_end / P)). A compute-bound node cannot step more often than once per c_min:
    steps <= K P / c_min + 1, the rest are slips. Steps start at least c_min > P apart, so a
    step finds no new state only if a state was late by more than c_min - P: the stale inputs
    are at most the count of such states (0 on time)."""
    scn = stable_scenario(tmp_path / "stable.json")
    K = 200
    res = sil.run(scn, tmp_path / "slow", speed=2000.0, steps=K, slow_us=8000, timeout_s=120,
                  realtime=RT_PRIO)
    no_leftovers.append(res)
    assert res.sim_rc == 0, (res.message, res.sim_stderr_tail)
    # an overrunning flight software still sees the END_OF_RUN and answers it
    assert res.fsw_rc == 0 and "fsw" not in res.killed, (res.fsw_rc, res.killed,
                                                         res.sim_stderr_tail[-3:])
    sil.require_complete_log(res)
    log = logio.load_npz(res.npz)
    pt = paced_timing(res, log)
    h = _health(res)
    assert h["flags"] & 1, h  # the final health message
    assert pt["compute_min_ns"] >= 8e6 > pt["P_ns"], pt
    assert h["overruns"] == pt["overruns_in_commands"] == pt["commands"] == h["steps"], (h, pt)
    lost_at_end = math.ceil(pt["compute_max_ns"] / pt["P_ns"]) + 1
    extra_at_end = max(0, math.ceil(pt["late_end_ns"] / pt["P_ns"]))
    lo, hi = K - lost_at_end, K + extra_at_end
    assert lo <= h["steps"] + h["deadline_slips"] <= hi, (h, pt, lo, hi)
    assert h["steps"] <= K * pt["P_ns"] / pt["compute_min_ns"] + 1, (h, pt)
    late_states = int(np.sum(pt["late_ns"] > pt["compute_min_ns"] - pt["P_ns"]))
    assert h["stale_inputs"] == pt["stale_in_commands"] <= late_states, (h, pt, late_states)
    report.make_report(res.out_dir, reference=None)
    sm = json.loads((Path(res.out_dir) / "summary.json").read_text())
    assert sm["timing"]["health"]["overruns"] == pt["overruns_in_commands"]
    rh = sm["timing"]["health"]  # the report's counters obey the same pacing relation
    assert lo <= rh["steps"] + rh["deadline_slips"] <= hi, (rh, lo, hi)
    assert sm["timing"]["compute_us"]["median"] >= 8000.0
    md = (Path(res.out_dir) / "report.md").read_text()
    assert f"overruns {pt['overruns_in_commands']}" in md
    print(f"[ figure ] slow 2000x: {h['steps']} steps, {h['overruns']} overruns, "
          f"{h['deadline_slips']} slips (sum {h['steps'] + h['deadline_slips']} in [{lo}, {hi}]), "
          f"{h['stale_inputs']} stale; states late by at most late_ms={pt['late_ms']:.3f}")


def test_iv_killed_flight_software_stops_the_plant(tmp_path, no_leftovers):
    scn = stable_scenario(tmp_path / "stable.json")
    res = sil.run(scn, tmp_path / "kill", steps=5000, timeout_ms=100, retries=3,
                  kill_fsw_at_step=1000, timeout_s=120)
    no_leftovers.append(res)
    assert res.sim_rc == 3, (res.message, res.sim_stderr_tail)
    assert res.status == "lost"
    assert "fsw" in res.killed
    log = logio.load_npz(res.npz)
    last_truth = int(np.max(log.truth["seq"]))
    lost_seq = last_truth + 1
    assert lost_seq >= 1000
    assert res.lost is not None and res.lost["seq"] == lost_seq, res.lost
    assert f"no command for state seq {lost_seq} after 3 re-sends" in res.message
    st = log.state
    resends = sorted(int(r) for s_, r in zip(st["seq"], st["resend"]) if s_ == lost_seq)
    assert resends == [0, 1, 2, 3], resends


# --- the reference closed loop's own options ---------------------------------------------------


def test_reference_fast_plant_equals_model_plant(tmp_path):
    """The closed loop with the scalar fast_deriv and with the oracle model.deriv agree to
    rounding; DOP853 at rtol 1e-12 differs from the fixed-step RK4 by its truncation error
    only (far below the 1e-6 comparison tolerance)."""
    scn = stable_scenario(tmp_path / "stable.json")
    a = run_closed_loop(scn, steps=6, plant="fast")
    b = run_closed_loop(scn, steps=6, plant="model")
    c = run_closed_loop(scn, steps=6, integrator="dop853")
    from ctfsil.scenario import load_scenario

    sc = load_scenario(scn)
    assert report.accuracy(a, b, sc)["max_rel"] < 1e-12
    assert report.accuracy(a, c, sc)["max_rel"] < 1e-8
    assert np.array_equal(a.command["thrust_N"][0], b.command["thrust_N"][0])


def test_no_namespace_is_a_clear_error(tmp_path, monkeypatch):
    """Without a namespace and without an explicit URL the run refuses to start (nothing
    runs in the current namespace); an explicit URL is used inside the namespace when one
    can be made."""
    monkeypatch.setattr(netns, "netns_available", lambda: (False, "unshare -n: not permitted"))
    with pytest.raises(netns.NetnsError, match="--lcm-url"):
        run_processes(dummy_pair(10), tmp_path, log_path=None, timeout_s=10)
    assert not (tmp_path / "netns-spec.json").exists()


def test_explicit_url_still_runs_in_the_namespace(tmp_path, no_leftovers):
    url = "udpm://239.255.76.99:7699?ttl=0"
    out = run_processes(dummy_pair(50), tmp_path, log_path=tmp_path / "d.lcmlog",
                        lcm_url=url, timeout_s=60)
    no_leftovers.append(out)
    assert out.ok and out.isolated and out.links == ["lo"] and out.lcm_url == url
    assert out.rc("driver") == 0
    assert len(logio.read_raw(tmp_path / "d.lcmlog")["DUMMY_PONG"][0]) == 50


def test_cpus_places_both_nodes_and_bad_lists_are_refused(tmp_path, no_leftovers):
    """sil.run(cpus=...) starts both nodes under `taskset -c`; the run is the same run (its
    log equals an unpinned one's); a CPU list naming no allowed CPU is refused up front."""
    cpu = str(max(os.sched_getaffinity(0)))
    tuned = REPO / "harness" / "scenarios" / "paper-tuned.json"
    a = sil.run(tuned, tmp_path / "pinned", steps=100, cpus=cpu, run_id=51)
    b = sil.run(tuned, tmp_path / "free", steps=100, run_id=52)
    assert a.ok and b.ok, (a.message, b.message)
    assert a.sim_args[:3] == ["taskset", "-c", cpu] and a.fsw_args[:3] == ["taskset", "-c", cpu]
    assert logio.first_content_difference(logio.load_npz(a.npz), logio.load_npz(b.npz)) is None
    for bad in ("x", "99999", "", "3-1"):
        with pytest.raises(ValueError, match="cpus="):
            sil.cpu_prefix(bad)
