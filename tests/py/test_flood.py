"""Load held (docs/robustness.md, "Load"): with a flooder publishing garbage on the state
and command channels (random bytes, wrong fingerprints, right fingerprints with a wrong
CRC, valid messages of the run with old sequence numbers), a lockstep run ends identical to
a clean run and a paced run at 100x has no overrun. A shorter version of
`python -m ctfsil flood` (2 days, >= 10 000 messages/s), whose figures docs/robustness.md
quotes from flood.md."""

from __future__ import annotations

from pathlib import Path

from ctfsil import flood

SCENARIO = Path(__file__).resolve().parents[2] / "harness" / "scenarios" / "paper-tuned.json"


def test_flooded_runs_hold(tmp_path, no_leftovers):
    fr = flood.run_flood(SCENARIO, tmp_path, steps=4000, rate=12000.0, paced_steps=200,
                         speed=100.0, realtime=90)
    L, P = fr.lockstep, fr.paced
    assert L["ok"], L["message"]
    assert L["identical"], L["difference"]
    # every kind reached the nodes and was turned away
    for kind in ("random", "fingerprint", "crc", "old"):
        assert L["flood"]["per_kind"][kind] > 100, L["flood"]
    # and in numbers: while the plant ran (its wall time), the flooder sent rate x wall
    # messages, round robin over 2 channels x 4 kinds; per channel 3 of the 4 kinds fail the
    # integrity checks (random, fingerprint, crc) and the 4th is old. Half of what that
    # predicts is asked for (the flood starts and ends with the nodes, not exactly with it).
    heard = L["flood"]["rate_hz"] * L["sim"]["wall_s"]
    assert heard > 1000, (L["flood"], L["sim"])
    assert L["fsw"]["rejected"] > 0.5 * heard * 4 / 8, (heard, L["fsw"])  # bad and old states
    assert L["sim"]["undecodable"] > 0.5 * heard * 3 / 8, (heard, L["sim"])
    for ch in ("CTF_STATE", "CTF_COMMAND"):
        assert L["log_corrupt"][ch] > 0.5 * heard * 3 / 8, (heard, L["log_corrupt"])
    # the flood was a load (the full test's criterion, 10 000/s, is checked by the CLI run;
    # a test on a loaded CI machine asks for half of it)
    assert L["flood"]["rate_hz"] > 5000 and P["flood"]["rate_hz"] > 5000, (L["flood"],
                                                                           P["flood"])
    assert P["ok"], P["message"]
    assert P["overruns"] == 0, P
