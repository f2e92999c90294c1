"""Robustness of the SIL loop (docs/robustness.md): faults on the links, link outage, node
restarts, memory checks. Every run is in a private network namespace (ctfsil.sil).

- lockstep with 10 % drop + 5 % duplicate + 5 % reorder + 20 ms delay on both links ends in
  the same state as the clean run, bit for bit (the lockstep re-sends make it exact), with
  the re-sends counted by the plant and visible in the log;
- 5 % single-bit corruption on both links: every corrupted message is rejected by its
  receiver's CRC check (the counts equal the proxy's), and the run is still exact;
- paced at 250x with the state link cut for 50 periods (hold_steps = 5), both nodes at
  SCHED_FIFO priority: NOMINAL, then HOLD for exactly hold_steps steps, then SAFE (reason
  timeout, zero commands), then after the restore SAFE until recover_steps valid inputs,
  then NOMINAL, and nothing else; the plant applied exactly the SAFE steps' zero commands;
  all in the command log;
- the flight software, then the plant, killed mid-run and restarted: the run completes, the
  truth log has every step once in content, identical to the clean run's;
- valgrind memcheck of a short run of both nodes: no error, no definite leak (one LCM/GLib
  leak suppressed, tests/valgrind/lcm.supp);
- the flight node under an allocation counter (LD_PRELOAD): no allocation by the node's
  thread after start-up; the counter itself is shown to see one (self-test).

The "clean" reference of each comparison is an independent run without faults; the
equality asserted is the deterministic-lockstep property (docs/sil.md §3), not a recorded output.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import numpy as np
import pytest

from ctfsil import logio, sil
from ctfsil.codes import MODE_HOLD, MODE_NOMINAL, MODE_SAFE
from ctfsil.netns import Proc, run_processes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sil import (RT_PRIO,  # noqa: E402 - after the sys.path set-up
                      paced_run_meeting_precondition, stable_scenario)

E_INPUT_STALE, E_INPUT_TIMEOUT = 16, 17
CLEAN_STEPS = 1500
FAULT_STEPS = 150


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    d = tmp_path_factory.mktemp("clean")
    scn = stable_scenario(d / "stable.json", days=2.0)
    res = sil.run(scn, d / "run", steps=CLEAN_STEPS, timeout_s=300)
    assert res.status == "ok", (res.message, res.sim_stderr_tail)
    sil.require_complete_log(res)  # a logger loss fails as such, not as a wrong result
    return scn, res, logio.load_npz(res.npz)


def _content_by(log, channel: str, type_name: str, key: str,
                ignore: tuple[str, ...] = ()) -> dict[int, bytes]:
    """key -> the deterministic content of the channel's messages (logio.IGNORED_FIELDS and
    `ignore` zeroed); asserts that repeated keys (a restarted node re-publishing one step)
    carry the same content."""
    raw = logio.read_raw(log, [channel]).get(channel, ([], None))[0]
    if not raw:
        return {}
    arr = logio._zeroed(type_name, list(raw), logio.IGNORED_FIELDS + ignore)
    out: dict[int, bytes] = {}
    for row in arr:
        k, b = int(row[key]), row.tobytes()
        assert out.get(k, b) == b, f"two different {type_name} messages for step {k}"
        out[k] = b
    return out


def _truth_by_seq(log) -> dict[int, bytes]:
    """seq -> the truth message's deterministic content (wall_ns, crc zeroed)."""
    return _content_by(log, "CTF_TRUTH", "truth_t", "seq")


def _final_state(log) -> tuple[int, np.ndarray]:
    st = log.state
    i = np.nonzero(st["flags"] & 1)[0]
    assert i.size, "no END_OF_RUN state"
    return int(st["seq"][i[-1]]), st["x"][i[-1]]


def _clean_state_at(clean_log, k: int) -> np.ndarray:
    tr = clean_log.truth
    i = np.nonzero(tr["seq"] == k)[0]
    assert i.size == 1
    return tr["x"][i[0]]


def _assert_commands_finite(log) -> None:
    c = log.command
    for f in ("u", "thrust_N", "torque_Nm", "q_C", "coulomb_N"):
        assert np.all(np.isfinite(c[f])), f


def test_lockstep_with_lossy_links_is_exact(clean, tmp_path, no_leftovers):
    scn, cres, clog = clean
    link = {"drop": 0.10, "dup": 0.05, "reorder": 0.05, "delay_ms": 20.0}
    res = sil.run(scn, tmp_path / "lossy", steps=FAULT_STEPS, timeout_ms=100, retries=30,
                  timeout_s=300, faults={"seed": 11, "state": link, "command": link})
    no_leftovers.append(res)
    assert res.status == "ok", (res.message, res.sim_stderr_tail, res.fsw_stderr_tail)
    sil.require_complete_log(res)  # a logger loss fails as such, not as a wrong result
    log = logio.load_npz(res.npz)
    # same final state as the clean run, bit for bit
    k, x = _final_state(log)
    assert k == FAULT_STEPS
    assert np.array_equal(x, _clean_state_at(clog, FAULT_STEPS))
    # every step's truth (state and forces applied) equals the clean run's
    a, b = _truth_by_seq(res.log), _truth_by_seq(cres.log)
    assert sorted(a) == list(range(FAULT_STEPS))
    assert all(a[i] == b[i] for i in range(FAULT_STEPS))
    # the faults really happened, on both links
    for ch in ("CTF_STATE", "CTF_COMMAND"):
        f = res.faults[ch]
        assert f["dropped"] > 0 and f["duplicated"] > 0 and f["reordered"] > 0, res.faults
    # re-sends: counted by the plant, and each one is in the log (resend > 0)
    resends = res.sim_summary["resends"]
    assert resends > 0
    assert int(np.sum(log.state["resend"][(log.state["flags"] & 1) == 0] > 0)) == resends
    # the flight software answered re-sent states from its cache (same command bytes)
    h = log.health
    assert int(h["duplicates"][-1]) > 0
    assert int(np.max(h["mode"])) == MODE_NOMINAL and int(h["safe_steps"][-1]) == 0
    _assert_commands_finite(log)
    fs, fc = res.faults["CTF_STATE"], res.faults["CTF_COMMAND"]
    print(f"[ figure ] lossy lockstep, {FAULT_STEPS} steps: state link in {fs['in']} dropped "
          f"{fs['dropped']} duplicated {fs['duplicated']} reordered {fs['reordered']}; command "
          f"link in {fc['in']} dropped {fc['dropped']} duplicated {fc['duplicated']} reordered "
          f"{fc['reordered']}; plant re-sends {resends}; fsw duplicates answered "
          f"{int(h['duplicates'][-1])}; final state equal to the clean run bit for bit; "
          f"{res.wall_s:.1f} s wall")


def test_lockstep_corruption_is_detected_and_exact(clean, tmp_path, no_leftovers):
    scn, _cres, clog = clean
    link = {"corrupt": 0.05}
    res = sil.run(scn, tmp_path / "corrupt", steps=FAULT_STEPS, timeout_ms=50, retries=30,
                  timeout_s=300, faults={"seed": 5, "state": link, "command": link})
    no_leftovers.append(res)
    assert res.status == "ok", (res.message, res.sim_stderr_tail)
    log = logio.load_npz(res.npz)
    k, x = _final_state(log)
    assert k == FAULT_STEPS and np.array_equal(x, _clean_state_at(clog, FAULT_STEPS))
    n_state, n_cmd = res.faults["CTF_STATE"]["corrupted"], res.faults["CTF_COMMAND"]["corrupted"]
    assert n_state > 0 and n_cmd > 0, res.faults
    # a CRC-32C detects every single-bit error: each corrupted message is rejected
    assert int(log.health["rejected_corrupt"][-1]) == n_state
    assert res.sim_summary["undecodable"] == n_cmd
    assert int(np.max(log.command["mode"])) == MODE_NOMINAL
    _assert_commands_finite(log)
    print(f"[ figure ] corrupting lockstep, {FAULT_STEPS} steps: {n_state} states and {n_cmd} "
          f"commands corrupted, {int(log.health['rejected_corrupt'][-1])} and "
          f"{res.sim_summary['undecodable']} rejected by CRC; plant re-sends "
          f"{res.sim_summary['resends']}; final state equal to the clean run bit for bit")


def _runs(a: np.ndarray) -> list[tuple[int, int, int]]:
    """(value, first index, length) of each run of equal values."""
    out: list[tuple[int, int, int]] = []
    for i, v in enumerate(a.tolist()):
        if out and out[-1][0] == v:
            out[-1] = (v, out[-1][1], out[-1][2] + 1)
        else:
            out.append((v, i, 1))
    return out


def test_paced_state_outage_hold_safe_nominal(tmp_path, no_leftovers):
    """Criteria from the pacing (test_sil.paced_timing): at 250x a 40 ms period, the flight
    software steps 20 ms after each state's phase; the plant's states are late by about 1 ms
    (the integration of a period), by up to several ms when the virtual machine is loaded
    even at SCHED_FIFO priority (docs/sil.md §3.2), so that 1000x (a 5 ms half period) is
    not enough and 250x mostly is. With every state new at its step outside the cut (checked:
    margin < 1; a run stalled by the machine is repeated, test_sil.paced_run_meeting_
    precondition) the plant applies at step k the command of the flight software's step k, the
    mode history is exactly NOMINAL, HOLD (hold_steps), SAFE, NOMINAL, and the plant's
    zero-command steps are exactly the SAFE steps."""
    scn = stable_scenario(tmp_path / "stable.json")
    hold, recover, cut = 5, 10, (100, 150)
    speed = 250.0
    res, log, pt = paced_run_meeting_precondition(
        lambda a: sil.run(scn, tmp_path / f"cut{a}", speed=speed, steps=300, timeout_s=120,
                          faults={"seed": 3, "state": {"cut": list(cut)}}, realtime=RT_PRIO,
                          fsw_args=["--hold-steps", str(hold), "--recover-steps",
                                    str(recover)]), no_leftovers)
    assert res.fsw_rc == 0, (res.message, res.fsw_stderr_tail)
    assert res.faults["CTF_STATE"]["cut"] == cut[1] - cut[0]
    assert pt["applied_other"] == [], pt
    c = log.command
    assert np.array_equal(c["seq"], np.arange(c["seq"].size))  # command seq = step index
    _assert_commands_finite(log)
    runs = _runs(c["mode"].astype(int))
    assert [r[0] for r in runs] == [MODE_NOMINAL, MODE_HOLD, MODE_SAFE, MODE_NOMINAL], runs
    (_, i_hold, n_hold), (_, i_safe, n_safe), (_, i_nom, _) = runs[1:]
    # HOLD: exactly hold_steps steps, holding the last command computed (state cut[0] - 1),
    # starting at the first step without a new state
    assert n_hold == hold and i_hold == cut[0]
    assert np.all(c["state_seq"][i_hold:i_safe] == cut[0] - 1)
    assert np.all(c["reason"][i_hold:i_safe] == E_INPUT_STALE)
    last = i_hold - 1
    for f in ("thrust_N", "torque_Nm", "q_C"):
        assert np.array_equal(c[f][i_hold:i_safe], np.repeat(c[f][last:last + 1], hold, 0)), f
    # SAFE: zero commands, reason timeout, through the outage and the recovery
    assert np.all(c["reason"][i_safe:i_nom] == E_INPUT_TIMEOUT)
    for f in ("thrust_N", "torque_Nm", "q_C", "u"):
        assert not np.any(c[f][i_safe:i_nom]), f
    # back to NOMINAL on the recover_steps-th valid state after the restore: every state is
    # new at its step, so that is state cut[1] + recover - 1, and the recover - 1 SAFE
    # commands before it answer the consecutive states from cut[1]
    first_nominal_seq = int(c["state_seq"][i_nom])
    assert first_nominal_seq == cut[1] + recover - 1
    tail = c["state_seq"][i_nom - (recover - 1):i_nom + 1].astype(int)
    assert np.array_equal(tail, np.arange(cut[1], first_nominal_seq + 1)), tail
    # the plant applied the SAFE commands: zero thrust, torque and charges at exactly the
    # SAFE steps (it applies step k's command at step k: applied_other is empty)
    tr = log.truth
    zero = ~np.any(tr["thrust_N"], axis=1) & ~np.any(tr["torque_Nm"], axis=1) & \
        ~np.any(tr["q_C"], axis=1)
    zruns = [r for r in _runs(zero.astype(int)) if r[0] == 1]
    assert zruns == [(1, i_safe, n_safe)], (zruns, i_safe, n_safe)
    # health: the same story in the counters
    h = log.health
    assert int(h["hold_steps"][-1]) == hold
    assert int(h["transitions"][-1]) == len(runs) - 1
    assert int(h["safe_steps"][-1]) == n_safe and int(h["mode"][-1]) == MODE_NOMINAL
    # stale inputs: the steps without a new state, i.e. the cut's steps up to the restore
    assert int(h["stale_inputs"][-1]) == pt["stale_in_commands"]
    print(f"[ figure ] paced {speed:g}x, states {cut[0]}..{cut[1] - 1} cut: HOLD {n_hold} steps "
          f"(from command {i_hold}), SAFE {n_safe} steps (from command {i_safe}), NOMINAL again "
          f"on state {first_nominal_seq} (= cut end + {first_nominal_seq - cut[1]}); plant "
          f"held zero commands for {zruns[0][2]} periods (truth {zruns[0][1]}..); states late "
          f"by at most late_ms={pt['late_ms']:.3f} of the {pt['P_ns'] * 0.5e-6:.1f} ms half period")


@pytest.mark.parametrize("node", ["fsw", "sim"])
def test_restart_mid_run_loses_nothing(clean, tmp_path, no_leftovers, node):
    scn, cres, clog = clean
    kw = {f"restart_{node}_at_step": 500}
    res = sil.run(scn, tmp_path / node, steps=CLEAN_STEPS, timeout_ms=200, retries=30,
                  timeout_s=300, **kw)
    no_leftovers.append(res)
    assert res.status == "ok", (res.message, res.sim_stderr_tail, res.fsw_stderr_tail)
    assert res.restarted == [node] and node in res.killed
    sil.require_complete_log(res)  # a logger loss fails as such, not as a wrong result
    log = logio.load_npz(res.npz)
    a, b = _truth_by_seq(res.log), _truth_by_seq(cres.log)
    assert sorted(a) == list(range(CLEAN_STEPS))  # no gap
    assert all(a[i] == b[i] for i in range(CLEAN_STEPS))  # and the same run
    k, x = _final_state(log)
    assert k == CLEAN_STEPS and np.array_equal(x, _final_state(clog)[1])
    # the restarted flight software numbers its commands from the state it re-synced on
    c = log.command
    assert np.array_equal(c["seq"], c["state_seq"])
    at = ""
    if node == "sim":
        err = Path(res.out_dir, "sim.2.stderr").read_text()
        m = re.search(r"resuming at step (\d+)", err)
        assert m, err
        at = f", resumed at step {m.group(1)}"
        if "rebuilt from its state and command" in err:  # killed between state k and truth k-1
            at += f" (truth {int(m.group(1)) - 1} rebuilt)"
    print(f"[ figure ] {node} killed at progress 500 and restarted{at}: {CLEAN_STEPS} steps, "
          f"truth identical to the clean run, log complete, plant re-sends "
          f"{res.sim_summary['resends']}, {res.wall_s:.1f} s wall")


def test_valgrind_memcheck_short_run(tmp_path, no_leftovers):
    if shutil.which("valgrind") is None:
        pytest.fail("valgrind is not installed (make deps installs it)")
    scn = stable_scenario(tmp_path / "stable.json")
    res = sil.run(scn, tmp_path / "vg", steps=40, timeout_ms=3000, timeout_s=300,
                  fsw_ready_s=30.0, valgrind=True)
    no_leftovers.append(res)
    for node in ("sim", "fsw"):
        text = Path(res.out_dir, f"valgrind-{node}.log").read_text()
        assert "ERROR SUMMARY: 0 errors" in text, text[-3000:]
        m = re.search(r"definitely lost: ([\d,]+) bytes", text)
        assert m is None or m.group(1) == "0", text[-3000:]
        heap = re.search(r"total heap usage: (.*)", text)
        print(f"[ figure ] valgrind {node}: ERROR SUMMARY: 0 errors; definitely lost "
              f"{m.group(1) if m else '0'} bytes (after tests/valgrind/lcm.supp); "
              f"{heap.group(1) if heap else ''}")
    assert res.sim_rc == 0 and res.fsw_rc == 0, (res.sim_stderr_tail, res.fsw_stderr_tail)
    sil.require_complete_log(res)


def _alloc_report(path: Path) -> dict[str, int]:
    return {k: int(v) for k, v in (ln.split() for ln in path.read_text().splitlines())}


def test_flight_node_allocates_nothing_after_startup(tmp_path, no_leftovers):
    shim = sil.build_dir() / "tests" / "ctf_alloc_count.so"
    selftest = sil.build_dir() / "tests" / "ctf_alloc_selftest"
    assert shim.exists() and selftest.exists(), "make BUILD=... pytest builds them"
    # the counter sees allocations in the window (and none when there are none)
    for n in (0, 3):
        rep = tmp_path / f"self{n}.txt"
        r = subprocess.run([str(selftest), str(n)], env={**os.environ, "LD_PRELOAD": str(shim),
                                                         "CTF_ALLOC_REPORT": str(rep)},
                           capture_output=True, timeout=30)
        assert r.returncode == 0, r.stderr
        assert _alloc_report(rep)["main_steady"] == n
    scn = stable_scenario(tmp_path / "stable.json")
    steps = 600
    rep = tmp_path / "fsw-alloc.txt"
    res = sil.run(scn, tmp_path / "alloc", steps=steps, timeout_s=120,
                  env={"LD_PRELOAD": str(shim), "CTF_ALLOC_REPORT": str(rep)})
    no_leftovers.append(res)
    assert res.status == "ok" and res.fsw_rc == 0, res.fsw_stderr_tail
    a = _alloc_report(rep)
    assert a["handle_calls"] > steps and a["startup_allocs"] > 0
    assert a["main_steady"] == 0, a
    # LCM's receive thread allocates once per new channel name, not per message
    assert a["other_steady"] < 64, a
    print(f"[ figure ] ctf-fsw allocations: start-up {a['startup_allocs']}, after start-up "
          f"{a['main_steady']} by the node's thread and {a['other_steady']} by LCM's receive "
          f"thread over {steps} steps")


NAV_SCENARIO = sil.REPO / "harness" / "scenarios" / "paper-tuned-nav.json"


def _nav_by_state_seq(log) -> dict[int, bytes]:
    """state_seq -> the nav_t message's deterministic content (its own seq zeroed too)."""
    return _content_by(log, "CTF_NAV", "nav_t", "state_seq", ("seq",))


@pytest.fixture(scope="module")
def clean_nav(tmp_path_factory):
    d = tmp_path_factory.mktemp("clean_nav")
    res = sil.run(NAV_SCENARIO, d / "run", steps=CLEAN_STEPS, timeout_s=300)
    assert res.status == "ok", (res.message, res.sim_stderr_tail)
    sil.require_complete_log(res)
    return NAV_SCENARIO, res, logio.load_npz(res.npz)


def _state_content(log, k: int) -> bytes:
    """The first transmission of state k, its deterministic content (flags and resend,
    which say how it was sent, zeroed with the wall clock, run_id and crc)."""
    raw = logio.read_raw(log, ["CTF_STATE"])["CTF_STATE"][0]
    arr = logio._zeroed("state_t", list(raw), logio.IGNORED_FIELDS)
    rows = arr[(arr["seq"] == k) & (arr["resend"] == 0)]
    assert rows.size == 1, f"{rows.size} first transmissions of state {k}"
    row = rows[0].copy()
    row["flags"] = 0
    return row.tobytes()


def test_restart_of_the_plant_with_the_filter_loses_nothing(clean_nav, tmp_path, no_leftovers):
    """The same restart with measured states and the onboard filter (paper-tuned-nav.json):
    the state messages hold no state, so the plant resumes from the last logged truth,
    rolled forward over the steps after it with the logged commands; the flight software's
    filter therefore never meets a step twice, and the run equals an uninterrupted one: every
    truth (the last one is the final state's step) and every nav_t identical."""
    _scn, clean, _clog = clean_nav
    res = sil.run(NAV_SCENARIO, tmp_path / "restart", steps=CLEAN_STEPS, timeout_ms=200,
                  retries=30, timeout_s=300, restart_sim_at_step=500)
    no_leftovers.append(res)
    assert res.status == "ok", (res.message, res.sim_stderr_tail, res.fsw_stderr_tail)
    assert res.restarted == ["sim"] and "sim" in res.killed
    sil.require_complete_log(res)
    err = Path(res.out_dir, "sim.2.stderr").read_text()
    m = re.search(r"resuming at step (\d+)", err)
    assert m and "may meet a step it has passed" not in err, err
    a, b = _truth_by_seq(res.log), _truth_by_seq(clean.log)
    assert sorted(a) == list(range(CLEAN_STEPS))
    diff = [i for i in range(CLEAN_STEPS) if a[i] != b[i]]
    assert not diff, f"truth differs from the clean run from step {diff[0]} on ({len(diff)})"
    na, nb = _nav_by_state_seq(res.log), _nav_by_state_seq(clean.log)
    assert sorted(na) == sorted(nb) == list(range(CLEAN_STEPS))
    diff = [i for i in range(CLEAN_STEPS) if na[i] != nb[i]]
    assert not diff, f"nav_t differs from the clean run from step {diff[0]} on ({len(diff)})"
    print(f"[ figure ] plant with sensors killed at progress 500, resumed at step "
          f"{m.group(1)}: {CLEAN_STEPS} steps, truth and nav_t identical to the clean run")


def _write_killed_plant_log(src: Path, dst: Path, k: int, truth_before: bool) -> None:
    """The run log as a plant killed right after sending state k would have left it: states
    up to k (first transmissions and re-sends), the commands answering states before k, truth
    up to k-2, and truth k-1 only if `truth_before` (the plant publishes truth k-1 after
    state k, so the kill can fall between the two)."""
    import lcm

    last_truth = k - 1 if truth_before else k - 2
    keep = {"CTF_STATE": ("state_t", "seq", k), "CTF_COMMAND": ("command_t", "state_seq", k - 1),
            "CTF_TRUTH": ("truth_t", "seq", last_truth)}
    rd, wr = lcm.EventLog(str(src), "r"), lcm.EventLog(str(dst), "w", overwrite=True)
    try:
        for ev in rd:
            if ev.channel not in keep:
                continue
            typ, field, upto = keep[ev.channel]
            row = np.frombuffer(ev.data, dtype=logio.message_dtype(typ))[0]
            if int(row[field]) <= upto and not (typ == "state_t" and row["flags"] & 1):
                wr.write_event(ev.timestamp, ev.channel, ev.data)
    finally:
        rd.close()
        wr.close()


@pytest.mark.parametrize("truth_before", [False, True])
@pytest.mark.parametrize("run", ["clean", "clean_nav"])
def test_resume_sends_the_truth_a_killed_plant_did_not(request, tmp_path, no_leftovers,
                                                       run, truth_before):
    """A plant killed between state k and truth k-1 (the order it sends them in) leaves the
    log without truth k-1; the resumed plant rebuilds it from state k-1 and the command that
    answered it, and sends it after state k, as the killed plant would have. On the perfect
    state (`clean`) state k-1 is logged; with sensors (`clean_nav`) it is rolled forward two
    steps from truth k-2 with the logged commands. The references are the clean run's own
    truth k-1 and state k (with sensors: its measurements). With truth k-1 in the log
    nothing is re-sent; that plant is started without --run-id and continues the log's run.
    The plant runs alone (steps = k+1, no flight software): it re-sends state k, gets no
    command and stops with EXIT_LOST, which is all this needs."""
    scn, cres, clog = request.getfixturevalue(run)
    k = 500
    killed = tmp_path / "killed.lcmlog"
    _write_killed_plant_log(Path(cres.out_dir) / "run.lcmlog", killed, k, truth_before)
    # with truth k-1 logged the plant is started without --run-id: it continues the log's run
    run_id = [] if truth_before else ["--run-id", str(cres.run_id)]
    sim = Proc("sim", [str(sil.binary("ctf-sim")), "run", "--scenario", str(scn), "--lcm-url",
                       "{LCM_URL}", "--truth-url", "{TRUTH_URL}", *run_id,
                       "--resume-log", str(killed), "--steps", str(k + 1), "--retries", "0",
                       "--timeout-ms", "20"], main=True)
    o = run_processes([sim], tmp_path, log_path=tmp_path / "resumed.lcmlog", timeout_s=60)
    no_leftovers.append(o)
    assert o.ok and o.rc("sim") == 3, o.procs["sim"].stderr_tail  # CTF_SIM_EXIT_LOST
    err = Path(o.procs["sim"].stderr_path).read_text()
    assert f"resuming at step {k} from" in err, err
    assert truth_before == (f"continuing run {cres.run_id}" in err), err
    out = logio.read_log(tmp_path / "resumed.lcmlog", run_id=cres.run_id)
    assert out.state["seq"].tolist() == [k] and out.state["flags"][0] & 2  # RESYNC
    assert _state_content(tmp_path / "resumed.lcmlog", k) == \
        _state_content(Path(cres.out_dir) / "run.lcmlog", k)
    resent = _truth_by_seq(tmp_path / "resumed.lcmlog")
    if truth_before:
        assert resent == {} and "rebuilt" not in err, err
    else:
        assert f"truth {k - 1} is not in" in err and "rebuilt" in err, err
        assert list(resent) == [k - 1]
        assert resent[k - 1] == _truth_by_seq(Path(cres.out_dir) / "run.lcmlog")[k - 1]


def drive_fsw_node(tmp_path: Path, table: Path, spec: list, no_leftovers: list,
                   fsw_args: Sequence[str] = ()) -> dict:
    """Runs the real `ctf-fsw run` node (lockstep) in a private namespace, fed the state
    messages of `spec` (robust_driver.py's case list) by the stand-in plant; asserts that
    both exit 0 (the node answered END_OF_RUN) and returns the driver's record."""
    (tmp_path / "cases.json").write_text(json.dumps(spec))
    out = tmp_path / "result.json"
    fsw = Proc("fsw", [str(sil.binary("ctf-fsw")), "run", "--table", str(table), "--lcm-url",
                       "{LCM_URL}", *fsw_args],
               ready={"channel": "CTF_HEALTH", "timeout_s": 2.0}, grace_s=10.0)
    drv = Proc("driver", [sys.executable, str(Path(__file__).with_name("robust_driver.py")),
                          "--lcm-url", "{LCM_URL}", "--cases", str(tmp_path / "cases.json"),
                          "--out", str(out)], main=True)
    o = run_processes([fsw, drv], tmp_path, log_path=tmp_path / "node.lcmlog", timeout_s=120)
    no_leftovers.append(o)
    assert o.ok and o.rc("driver") == 0, (o.error, o.procs["driver"].stderr_tail)
    assert o.rc("fsw") == 0, o.procs["fsw"].stderr_tail  # no crash, END answered
    return json.loads(out.read_text())


def test_flight_node_bad_states_over_lcm(tmp_path, no_leftovers):
    """The real ctf-fsw node (lockstep) fed good and bad states by a stand-in plant
    (robust_driver.py): bad physics gives SAFE with its reason, old or repeated seqs and a
    time going back give no new command (lockstep drops an older seq; a repeated one is
    answered from the cache), malformed messages are dropped and counted; every command
    finite; the node answers END_OF_RUN and exits 0."""
    from ctfsil.model import PlantParams, initial_state
    from ctfsil.scenario import load_scenario

    scn = stable_scenario(tmp_path / "stable.json")
    s = load_scenario(scn)
    x0 = [float(v) for v in initial_state(PlantParams.from_scenario(s), s)]
    table = sil.make_table(scn, tmp_path / "table.bin")

    def X(**kw):
        x = list(x0)
        for k, v in kw.items():
            x[{"x": 0, "beta": 4, "eps": 5, "xd": 6, "epsd": 11}[k]] = v
        return x

    E_NONFINITE, E_DOMAIN = 3, 4
    cases = [  # name, seq, tau, x, raw, expected (answered, mode, reason)
        ("good0", 0, 0.001, X(), None, (True, MODE_NOMINAL, 0)),
        ("good1", 1, 0.002, X(), None, (True, MODE_NOMINAL, 0)),
        ("truncated", 2, 0.003, X(), "truncate", (False,)),
        ("one byte more", 2, 0.003, X(), "extra", (False,)),
        ("bit flip", 2, 0.003, X(), "flip", (False,)),
        ("no crc", 2, 0.003, X(), "nocrc", (False,)),
        ("foreign fingerprint", 2, 0.003, X(), "fingerprint", (False,)),
        ("old seq", 0, 0.004, X(), None, (False,)),
        ("good2", 2, 0.003, X(), None, (True, MODE_NOMINAL, 0)),
        ("time back", 3, 0.001, X(), None, (True, MODE_HOLD, 19)),
        ("negative tau", 4, -1.0, X(), None, (True, MODE_HOLD, 19)),
        ("nan eps", 5, 0.005, X(eps="nan"), None, (True, MODE_SAFE, E_NONFINITE)),
        ("inf xdot", 6, 0.006, X(xd="inf"), None, (True, MODE_SAFE, E_NONFINITE)),
        ("eps zero", 7, 0.007, X(eps=0.0), None, (True, MODE_SAFE, E_DOMAIN)),
        ("eps negative", 8, 0.008, X(eps=-1e-9), None, (True, MODE_SAFE, E_DOMAIN)),
        ("beta pi/2", 9, 0.009, X(beta=math.pi / 2), None, (True, MODE_SAFE, E_DOMAIN)),
        ("x zero", 10, 0.010, X(x=0.0), None, (True, MODE_SAFE, E_DOMAIN)),
    ]
    # then valid states: SAFE (reason kept) until recover_steps = 3 in a row, then NOMINAL
    for i in range(3):
        exp = (True, MODE_SAFE, E_DOMAIN) if i < 2 else (True, MODE_NOMINAL, 0)
        cases.append((f"recover{i}", 11 + i, 0.011 + 0.001 * i, X(), None, exp))
    spec = [{"name": n, "seq": q, "tau": t, "x": x, "raw": r} for n, q, t, x, r, _ in cases]
    doc = drive_fsw_node(tmp_path, table, spec, no_leftovers, fsw_args=["--recover-steps", "3"])
    for (name, *_rest, exp), got in zip(cases, doc["cases"]):
        assert got["name"] == name
        assert got["answered"] == exp[0], got
        if exp[0]:
            assert (got["mode"], got["reason"]) == exp[1:], got
            assert got["finite"], got
            if got["mode"] == MODE_SAFE:
                assert not any(got["thrust"]) and not any(got["q"]), got
    h = doc["health"]
    assert h is not None, "no final health"
    assert h["rejected_corrupt"] == 5 and h["rejected_sequence"] == 1, h
    assert h["rejected_time"] == 2 and h["rejected_state"] == 6, h
    print(f"[ figure ] ctf-fsw node, {len(cases)} crafted states: every expectation met; "
          f"health rejected {h['rejected']} (corrupt {h['rejected_corrupt']}, sequence "
          f"{h['rejected_sequence']}, time {h['rejected_time']}, state {h['rejected_state']}), "
          f"hold {h['hold_steps']}, safe {h['safe_steps']}, exit 0")
