"""Messages of another run on the bus (docs/sil.md §2.3): valid state messages of an earlier
run, replayed before and during a lockstep run as a stale process or a log player would, do
not change the run: it ends bit-identical to a clean run of the same scenario, and both nodes
count what they ignored."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np
import pytest

from ctfsil import logio, sil
from ctfsil.netns import Proc

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[1] / "harness" / "scenarios" / "paper-tuned.json"
STEPS = 300


def _stale_file(run_log: str, out: Path, n: int = 20) -> Path:
    """The first n first-transmission state messages of an earlier run, for the player."""
    raw, _ = logio.read_raw(run_log, ["CTF_STATE"])["CTF_STATE"]
    st = logio.decode_messages("state_t", raw)
    first = [raw[i] for i in np.nonzero(st["resend"] == 0)[0][:n]]
    assert len(first) == n and logio.decode_messages("state_t", first)["flags"][0] & 8
    out.write_bytes(b"".join(struct.pack(">I", len(m)) + m for m in first))
    return out


def _player(msgs: Path, duration_s: float, delay_s: float) -> Proc:
    return Proc("player", [sys.executable, str(HERE / "stale_player.py"), "--lcm-url",
                           "{LCM_URL}", "--channel", "CTF_STATE", "--msgs", str(msgs),
                           "--rate", "40", "--duration-s", str(duration_s)],
                ready={"delay_s": delay_s}, grace_s=duration_s + 5.0)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    res = sil.run(SCENARIO, out, steps=STEPS, run_id=1111)
    assert res.ok, res.message
    return res, logio.load_npz(res.npz)


def test_stale_states_before_and_during_a_run_change_nothing(clean, tmp_path, no_leftovers):
    res_a, log_a = clean
    msgs = _stale_file(res_a.log, tmp_path / "stale.bin")
    # the player starts 0.6 s before the nodes (24 stale states, START included, already on
    # the bus) and goes on through the run
    res = sil.run(SCENARIO, tmp_path / "b", steps=STEPS, run_id=2222,
                  extra=[_player(msgs, duration_s=8.0, delay_s=0.6)])
    assert res.ok, res.message
    log_b = logio.load_npz(res.npz)
    assert res.other_run["CTF_STATE"] >= 20, res.other_run  # the logger heard the stale run
    assert res.fsw_summary["other_run"] >= 20, res.fsw_summary  # the node ignored it
    assert res.fsw_summary["run_switches"] == 0
    for ch in ("CTF_STATE", "CTF_COMMAND", "CTF_TRUTH"):
        a, b = logio.payload(log_a, ch), logio.payload(log_b, ch)
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(a[k], b[k]), f"{ch}.{k} differs from the clean run"
    assert set(np.unique(log_b.state["run_id"])) == {2222}
    assert set(np.unique(log_b.command["run_id"])) == {2222}


def test_unlocked_node_takes_the_new_run_on_its_start(clean, tmp_path, no_leftovers):
    """Without --run-id the flight node locks onto the first run it hears (here the stale
    one, replayed before the nodes start and then silent) and takes the new run on its START
    state: the run completes, identical to the clean one."""
    res_a, log_a = clean
    msgs = _stale_file(res_a.log, tmp_path / "stale.bin")
    res = sil.run(SCENARIO, tmp_path / "c", steps=STEPS, run_id=3333, lock_fsw=False,
                  extra=[_player(msgs, duration_s=0.5, delay_s=0.3)])
    assert res.ok, res.message
    log_c = logio.load_npz(res.npz)
    assert res.fsw_summary["run_switches"] == 1, res.fsw_summary
    for ch in ("CTF_STATE", "CTF_TRUTH"):
        a, c = logio.payload(log_a, ch), logio.payload(log_c, ch)
        for k in a:
            assert np.array_equal(a[k], c[k]), f"{ch}.{k} differs from the clean run"


def test_run_id_on_the_command_line_is_checked(tmp_path):
    for node in ("ctf-sim", "ctf-fsw"):
        import subprocess  # noqa: PLC0415 - only this test runs the binaries directly
        r = subprocess.run([str(sil.binary(node)), "run", "--run-id", "0x12",
                            "--scenario" if node == "ctf-sim" else "--table", "x"],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 2 and "--run-id: value '0x12'" in r.stderr, r.stderr
