"""`python -m ctfsil replay` (ctfsil.replay, docs/tools.md §4) and `ctf-fsw eval --full-input`.

- a short lockstep SIL run of paper-tuned.json replayed with its own table: every command and
  mode identical (exit 0), one step per recorded command;
- replayed with a table made from the same scenario with one Q entry changed: exit 1, and
  the step and field it names are the first that differ by an independent prediction: the
  Python reference controller (ctfsil.control) with the changed weights against the
  recorded commands, while the reference with the run's own weights agrees with them;
- the stream semantics of --full-input against ctf_app.h's transitions (no new state ->
  HOLD with the last command and FLAG_STALE_INPUT, then SAFE with E_INPUT_TIMEOUT; an old
  seq counts as no new state; resync accepts it);
- runs whose step stream is not one state per step replay identically too: a paced run
  with lost states (the node's stale steps in HOLD: as many steps without a new state as the
  node counted stale inputs) and a lockstep run with dropped, duplicated, reordered and
  corrupted messages (re-sends answered from the cache, corrupt states rejected);
- a run with the sensors flown (FLAG_MEASURED: the flight software's navigation filter
  estimates the state, docs/navigation.md) replays identically, and the measurement fields
  reach the filter: one range measurement changed by 1e-6 of itself changes the commands
  from its step on and not before (causality), and the same states without FLAG_MEASURED
  give SAFE with E_NAV_CONFIG (ctf_app.h). A flight software without the filter (a measured
  state SAFE with E_UNSUPPORTED) skips that second part, saying so;
- how steps follow from a log (re-sent commands, paced stale steps, resync) on a synthetic
  log; bad input (exit 2).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import lcm
import numpy as np
import pytest
from procs import procs_mentioning

import ctf
from ctfsil import codes, logio, replay, sil
from ctfsil import control as C
from ctfsil import scenario as S

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned.json"
STEPS = 40
C_RTOL = 1e-8  # the C flight software's agreement with the reference (test_controller_reference)
CHANGED_Q = (0, 4.0)  # Q[0] (the x position weight) times 4


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ctfsil", *args], capture_output=True,
                          text=True, timeout=300, cwd=REPO)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete short lockstep run (its folder); no process of it outlives the module."""
    out = tmp_path_factory.mktemp("replay") / "run"
    res = sil.run(SCENARIO, out, steps=STEPS)
    assert res.status == "ok", res.message
    sil.require_complete_log(res)
    yield out
    left = [p for p in procs_mentioning(str(out))]
    assert not left, f"processes left behind: {left}"


def _lcm_commands(log_path: Path) -> list[ctf.command_t]:
    """The recorded commands decoded by the generated LCM class (not by ctfsil.logio)."""
    ev = lcm.EventLog(str(log_path), "r")
    try:
        return [ctf.command_t.decode(e.data) for e in ev if e.channel == "CTF_COMMAND"]
    finally:
        ev.close()


def test_replay_of_an_unchanged_run_is_identical(recorded: Path) -> None:
    r = _cli("replay", str(recorded))
    assert r.returncode == 0, r.stdout + r.stderr
    n_cmd = len({c.seq for c in _lcm_commands(recorded / "run.lcmlog")})
    assert n_cmd == STEPS
    assert f"replay: {n_cmd} steps" in r.stdout and "identical" in r.stdout, r.stdout


def _changed_table(tmp_path: Path) -> tuple[Path, Path]:
    d = json.loads(SCENARIO.read_text())
    i, f = CHANGED_Q
    d["control"]["Q"][i] *= f
    scn = tmp_path / "changed.json"
    scn.write_text(json.dumps(d, indent=1))
    return scn, sil.make_table(scn, tmp_path / "changed.bin")


_DIFF_RE = re.compile(r"first difference at step (\d+) \(command seq (\d+), state seq (\d+), "
                      r"tau (\S+)\): (\w+)(?:\[(\d+)\])?: recorded (\S+), replayed (\S+) ")
# the reference row's columns (ReferenceController.step().row()) in replay.COMPARED order
_ROW_FIELDS = [("u", j) for j in range(6)] + [("thrust_N", j) for j in range(3)] + \
    [("torque_Nm", j) for j in range(2)] + [("coulomb_N", None)] + \
    [("q_C", j) for j in range(2)] + [("flags", None)]


def _rec_row(c: ctf.command_t) -> np.ndarray:
    return np.array([c.u[j] if f == "u" else getattr(c, f)[j] if j is not None else
                     getattr(c, f) for f, j in _ROW_FIELDS], dtype=float)


def test_replay_with_one_weight_changed_names_the_first_difference(recorded: Path,
                                                                   tmp_path: Path) -> None:
    scn, table = _changed_table(tmp_path)
    r = _cli("replay", str(recorded), "--table", str(table))
    assert r.returncode == 1, r.stdout + r.stderr
    m = _DIFF_RE.search(r.stdout)
    assert m, f"no first-difference line in {r.stdout!r}"
    step, field, comp = int(m.group(1)), m.group(5), m.group(6)
    got_rec, got_rep = float(m.group(7)), float(m.group(8))

    # independent prediction: the reference controller on the recorded states
    cmds = {c.seq: c for c in _lcm_commands(recorded / "run.lcmlog")}
    seqs = sorted(cmds)
    log = logio.read_log(recorded / "run.lcmlog")
    by_seq = {int(s): (float(t), np.asarray(x)) for s, t, x in
              zip(log.state["seq"], log.state["tau"], log.state["x"])}
    ref_run = C.ReferenceController(S.load_scenario(SCENARIO))
    ref_new = C.ReferenceController(S.load_scenario(scn))
    pred_step, pred_col = None, None
    for k, cs in enumerate(seqs):
        c = cmds[cs]
        tau, X = by_seq[c.state_seq]
        rec = _rec_row(c)
        # the predictor is valid: the run's own weights reproduce the recorded command
        p_run = ref_run.step(tau, X).row()
        err = np.abs(p_run - rec) / np.maximum(np.abs(rec), 1e-300)
        assert np.all(err[:14] <= C_RTOL) and p_run[14] == rec[14], (k, err)
        p_new = ref_new.step(tau, X).row()
        err_new = np.abs(p_new - rec) / np.maximum(np.abs(rec), 1e-300)
        off = np.flatnonzero(err_new[:14] > C_RTOL)
        if p_new[14] != rec[14]:  # the flags
            off = np.r_[off, 14]
        if off.size:
            pred_step, pred_col = k, int(off.min())
            pred_value = p_new[pred_col]
            break
    assert pred_step is not None, "the reference predicts no difference: the test cannot judge"
    f_pred, j_pred = _ROW_FIELDS[pred_col]
    assert (step, field) == (pred_step, f_pred), (m.group(0), pred_step, f_pred, j_pred)
    assert (int(comp) if comp is not None else None) == j_pred, (m.group(0), j_pred)
    c = cmds[seqs[step]]
    assert int(m.group(2)) == c.seq and int(m.group(3)) == c.state_seq
    assert got_rec == _rec_row(c)[pred_col]  # the recorded value, bit for bit
    assert abs(got_rep - pred_value) <= C_RTOL * abs(pred_value), (got_rep, pred_value)


def test_replay_of_a_paced_run_with_lost_states(tmp_path: Path) -> None:
    out = tmp_path / "paced"
    res = sil.run(SCENARIO, out, steps=200, speed=500.0,
                  faults={"seed": 3, "state": {"drop": 0.3}})
    try:
        assert res.status == "ok", res.message
        sil.require_complete_log(res)
        inputs, rec = replay.steps_from_log(logio.read_log(out / "run.lcmlog"))
        stale = int(np.sum(inputs["has_state"] == 0))
        # the replay's steps without a new state are the node's own stale inputs
        assert stale == res.fsw_summary["stale_inputs"] > 0, (stale, res.fsw_summary)
        assert len(rec["seq"]) == res.fsw_summary["steps"]
        assert np.any(rec["mode"] == codes.MODE_HOLD)
        r = _cli("replay", str(out))
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"replay: {len(rec['seq'])} steps" in r.stdout
    finally:
        left = procs_mentioning(str(out))
        assert not left, f"processes left behind: {left}"


def test_replay_of_a_lockstep_run_with_faults(tmp_path: Path) -> None:
    out = tmp_path / "faults"
    res = sil.run(SCENARIO, out, steps=200, timeout_ms=100,
                  faults={"seed": 5, "state": {"drop": 0.1, "dup": 0.1, "reorder": 0.1,
                                               "corrupt": 0.05},
                          "command": {"drop": 0.1, "dup": 0.1}})
    try:
        assert res.status == "ok", res.message
        sil.require_complete_log(res)
        fs = res.fsw_summary
        assert fs["duplicates"] > 0 and fs["rejected"] > 0, fs  # the faults were exercised
        r = _cli("replay", str(out))
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"replay: {fs['steps']} steps" in r.stdout and "identical" in r.stdout
    finally:
        left = procs_mentioning(str(out))
        assert not left, f"processes left behind: {left}"


NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"


@pytest.fixture(scope="module")
def measured_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short lockstep run with the sensors flown: paper-tuned-nav.json when it exists,
    else the default design with a `sensors` section of its defaults (only the seed)."""
    tmp = tmp_path_factory.mktemp("measured")
    if NAV_SCENARIO.is_file():
        scn = NAV_SCENARIO
    else:
        d = json.loads(SCENARIO.read_text())
        d["sensors"] = {"seed": 1}
        scn = tmp / "measured.json"
        scn.write_text(json.dumps(d, indent=1))
    out = tmp / "run"
    out.mkdir()
    r = subprocess.run([str(sil.binary("ctf-gen")), "--scenario", str(scn), "--out",
                        str(out / "table.bin")], capture_output=True, text=True, timeout=120)
    if r.returncode == 2 and "key sensors" in r.stderr and "no such key" in r.stderr:
        pytest.skip("this build's scenario loader has no sensors section (docs/navigation.md "
                    "§2): no measured run to replay")
    assert r.returncode == 0, r.stderr
    res = sil.run(scn, out, steps=300, table=out / "table.bin")
    assert res.status == "ok", res.message
    sil.require_complete_log(res)
    yield out
    left = procs_mentioning(str(out))
    assert not left, f"processes left behind: {left}"


def test_replay_of_a_measured_run_is_identical(measured_run: Path) -> None:
    inputs, _rec = replay.steps_from_log(logio.read_log(measured_run / "run.lcmlog"))
    assert np.all(inputs["measured"] == 1) and np.any(inputs["valid"] != 0)
    r = _cli("replay", str(measured_run))
    assert r.returncode == 0, r.stdout + r.stderr


def test_replay_carries_the_measurements_to_the_filter(measured_run: Path) -> None:
    inputs, rec = replay.steps_from_log(logio.read_log(measured_run / "run.lcmlog"))
    reasons = {codes.status_name(int(x)) for x in rec["reason"]}
    if reasons == {"E_UNSUPPORTED"} and np.all(rec["mode"] == codes.MODE_SAFE):
        pytest.skip("this flight software flies no navigation filter yet (a measured state "
                    "is SAFE, E_UNSUPPORTED, ctf_app.c): nothing reads the measurements")
    assert np.all(rec["mode"] == codes.MODE_NOMINAL), reasons
    table = measured_run / "table.bin"
    # one range measurement changed by 1e-6 of itself: the commands change from its step on
    k = int(np.flatnonzero(inputs["valid"] & replay.VALID_RANGE)[100])
    changed = {n: np.array(v, copy=True) for n, v in inputs.items()}
    changed["range_eps"][k] *= 1.0 + 1e-6
    d = replay.first_difference(rec, replay.run_eval(table, changed))
    assert d is not None and d.step == k, d
    # the same states as perfect states: the table flies the filter, so SAFE, NAV_CONFIG
    perfect = {n: np.array(v, copy=True) for n, v in inputs.items()}
    perfect["measured"][:] = 0
    o = replay.run_eval(table, perfect)
    assert np.all(o[:, 15].astype(int) == codes.MODE_SAFE)
    assert codes.status_name(int(o[0, 16])) == "E_NAV_CONFIG"


# --- ctf-fsw eval --full-input: the stream semantics of ctf_app.h ------------------------------


def _full_line(seq: int, has_state: int, resync: int, tau: float, X: np.ndarray,
               measured: int = 0, valid: int = 0) -> str:
    meas = [valid, 0.0, *[0.0] * 6, 0.0, 0.0, 0.0, 0.0, 0.0]
    return " ".join([str(seq), str(has_state), str(resync), str(measured), repr(float(tau)),
                     *map(repr, map(float, X)), str(meas[0]), *map(repr, meas[1:])]) + "\n"


def _eval_full(table: Path, text: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(sil.binary("ctf-fsw")), "eval", "--table", str(table),
                           "--full-input", *args], input=text, capture_output=True, text=True,
                          timeout=60)


def test_full_input_stream_semantics(recorded: Path) -> None:
    log = logio.read_log(recorded / "run.lcmlog")
    tau, X = log.state["tau"], log.state["x"]
    table = recorded / "table.bin"
    hold = 2
    lines = [_full_line(0, 1, 0, tau[0], X[0])]
    lines += [_full_line(0, 0, 0, tau[0], X[0])] * (hold + 1)  # no new state
    lines += [_full_line(0, 1, 0, tau[0], X[0])]               # an old seq: no new state either
    lines += [_full_line(0, 1, 1, tau[0], X[0])]               # resync: accepted
    r = _eval_full(table, "".join(lines), "--hold-steps", str(hold), "--recover-steps", "1")
    assert r.returncode == 0, r.stderr
    out = np.array([[float(v) for v in ln.split()] for ln in r.stdout.splitlines()])
    assert out.shape == (len(lines), replay.NOUT)
    mode, flags, reason, status = (out[:, 15].astype(int), out[:, 14].astype(int),
                                   out[:, 16].astype(int), out[:, 17].astype(int))
    assert mode[0] == codes.MODE_NOMINAL and reason[0] == 0 and status[0] == 0
    # HOLD: the last valid command, FLAG_STALE_INPUT, for hold_steps steps
    for k in (1, 2):
        assert mode[k] == codes.MODE_HOLD and flags[k] & codes.FLAG_STALE_INPUT
        assert np.array_equal(out[k, :14], out[0, :14])
    # then SAFE (the safe command) with E_INPUT_TIMEOUT
    assert mode[3] == codes.MODE_SAFE and codes.status_name(reason[3]) == "E_INPUT_TIMEOUT"
    assert flags[3] & codes.FLAG_SAFE and np.all(out[3, :14] == 0.0)
    assert codes.status_name(status[3]) == "E_INPUT_TIMEOUT"
    # an old seq is no new state (still SAFE), resync accepts the same state (recover 1)
    assert mode[4] == codes.MODE_SAFE
    assert codes.status_name(reason[4]) in ("E_INPUT_TIMEOUT", "E_INPUT_SEQUENCE")
    assert mode[5] == codes.MODE_NOMINAL and reason[5] == 0
    np.testing.assert_array_equal(out[5, :14], out[0, :14])


@pytest.mark.parametrize("line, message", [
    ("0 1 0 0 1", "expected 30 numbers, got 5"),
    ("0 2 0 0" + " 0.5" * 13 + " 0" * 13, "field 2: 2: expected an integer in [0, 1]"),
    ("0.5 1 0 0" + " 0.5" * 13 + " 0" * 13, "field 1: not an integer: '0.5'"),
    ("0 1 0 0" + " 0.5" * 13 + " 8" + " 0" * 12, "field 18: 8: expected an integer in [0, 7]"),
    ("0 1 0 0" + " 0.5" * 13 + " 0" * 14, "expected 30 numbers, got more"),
])
def test_full_input_malformed_line(recorded: Path, line: str, message: str) -> None:
    r = _eval_full(recorded / "table.bin", line + "\n")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip() == f"ctf-fsw: stdin line 1: {message}", r.stderr


def test_full_input_carries_the_measurement_fields(recorded: Path) -> None:
    """A measured line (every VALID_* bit) is accepted and answered: the input reaches the
    flight entry point with its measurement fields (what the filter will read)."""
    log = logio.read_log(recorded / "run.lcmlog")
    line = _full_line(0, 1, 0, log.state["tau"][0], log.state["x"][0], measured=1, valid=7)
    r = _eval_full(recorded / "table.bin", line)
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.split()) == replay.NOUT


# --- the steps of a log ------------------------------------------------------------------------


def _synthetic_log() -> logio.LogData:
    """States 0..3 (state 2 sent twice, state 3 with FLAG_RESYNC, then END_OF_RUN) and the
    commands of a paced node: step 0 on state 0, step 1 on state 1, step 2 stale (state 1
    again), step 3 on state 3, step 3 re-published."""
    n = 6
    st = {k: np.zeros((n, 12) if k == "x" else (n, 6) if k == "od" else
                      (n, 2) if k == "angles" else n)
          for k in ("seq", "flags", "tau", "x", "valid", "od_tau", "od", "range_tau",
                    "range_eps", "angles_tau", "angles")}
    st["seq"] = np.array([0, 1, 2, 2, 3, 4])
    st["flags"] = np.array([0, 0, 0, 0, replay.FLAG_RESYNC | replay.FLAG_MEASURED,
                            replay.FLAG_END_OF_RUN])
    st["tau"] = st["seq"] * 0.1
    st["x"] = st["seq"][:, None] + np.arange(12)[None, :] * 0.01
    st["valid"] = np.array([0, 5, 0, 0, 7 | 8, 0])  # state 1's bits without FLAG_MEASURED
    st["range_eps"] = np.array([0, 1.0, 0, 0, 3e-8, 0])
    cm = {"seq": np.array([0, 1, 2, 3, 3]), "state_seq": np.array([0, 1, 1, 3, 3]),
          "tau": np.array([0.0, 0.1, 0.1, 0.3, 0.3])}
    return logio.LogData(state=st, command=cm)


def test_steps_from_log_stale_resend_resync() -> None:
    inputs, rec = replay.steps_from_log(_synthetic_log())
    assert rec["seq"].tolist() == [0, 1, 2, 3]  # the re-published command is not a step
    assert inputs["seq"].tolist() == [0, 1, 1, 3]
    assert inputs["has_state"].tolist() == [1, 1, 0, 1]  # the paced stale step
    assert inputs["resync"].tolist() == [0, 0, 0, 1]
    assert inputs["measured"].tolist() == [0, 0, 0, 1]
    # the measurement fields only with FLAG_MEASURED, valid masked to the three groups
    assert inputs["valid"].tolist() == [0, 0, 0, 7]
    assert inputs["range_eps"].tolist() == [0.0, 0.0, 0.0, 3e-8]
    np.testing.assert_array_equal(inputs["x"][2], inputs["x"][1])


def test_steps_from_log_rejects_gaps() -> None:
    log = _synthetic_log()
    log.command = {k: v[[0, 1, 3]] for k, v in log.command.items()}  # command seq 2 lost
    with pytest.raises(replay.ReplayError, match="command seq 1 is followed by 3"):
        replay.steps_from_log(log)
    log = _synthetic_log()
    keep = log.state["seq"] != 1  # state 1 lost
    log.state = {k: v[keep] for k, v in log.state.items()}
    with pytest.raises(replay.ReplayError, match="lacks state seq 1, which command seq 1"):
        replay.steps_from_log(log)


def _main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    """replay.main in this process (the CLI's handler): (exit status, stderr)."""
    ap = argparse.ArgumentParser()
    replay.add_arguments(ap)
    rc = replay.main(ap.parse_args(list(args)))
    return rc, capsys.readouterr().err


def test_replay_bad_input(recorded: Path, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    r = _cli("replay", str(tmp_path / "nothing"))  # the command line's exit status
    assert r.returncode == 2 and "not a run folder" in r.stderr, r.stderr
    rc, err = _main(capsys, str(tmp_path))
    assert rc == 2 and "run.lcmlog: no such log" in err, err
    bad = tmp_path / "bad.bin"
    bad.write_bytes((recorded / "table.bin").read_bytes()[:100])
    rc, err = _main(capsys, str(recorded), "--table", str(bad))
    assert rc == 2 and "ctf-fsw eval failed with status 2" in err, err
    # a log that lost one command: refused (not reported as a difference)
    d = tmp_path / "lossy"
    d.mkdir()
    (d / "table.bin").write_bytes((recorded / "table.bin").read_bytes())
    src = lcm.EventLog(str(recorded / "run.lcmlog"), "r")
    dst = lcm.EventLog(str(d / "run.lcmlog"), "w", overwrite=True)
    n_cmd = 0
    for e in src:
        if e.channel == "CTF_COMMAND":
            n_cmd += 1
            if n_cmd == 5:
                continue
        dst.write_event(e.timestamp, e.channel, e.data)
    src.close()
    dst.close()
    rc, err = _main(capsys, str(d))
    assert rc == 2 and "command seq 3 is followed by 5" in err, err
    # a run whose flight software was restarted
    meta = json.loads((recorded / "run.json").read_text())
    meta["restarted"] = ["fsw"]
    (d / "run.json").write_text(json.dumps(meta))
    rc, err = _main(capsys, str(d))
    assert rc == 2 and "flight software was restarted" in err, err
