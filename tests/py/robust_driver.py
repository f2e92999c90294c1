"""A plant stand-in that feeds the real flight-software node (ctf-fsw run, lockstep) a list
of good and bad state messages over LCM and records what comes back (test_robust.py).

    python robust_driver.py --lcm-url URL --cases CASES.json --out RESULT.json

CASES.json: a list of {"name", "seq", "tau", "x" (12 numbers; "nan"/"inf"/"-inf" strings
allowed), "raw": null | "truncate" | "extra" | "flip" | "nocrc" | "fingerprint"}. Each case
is sent once; the driver waits up to 1 s for a command answering its seq and records
{"name", "answered", "mode", "reason", "status", "flags", "finite", "thrust", "q", "torque",
"u", "coulomb_N"}. Then it
sends END_OF_RUN and waits for the final health message (recorded too).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import lcm

from ctfsil import lcmtypes
from ctfsil.logio import seal

# the generated LCM types of the build (CTF_BUILD), found without PYTHONPATH
ctf = lcmtypes.load()


def _num(v) -> float:
    return float(v)  # also "nan", "inf", "-inf"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lcm-url", required=True)
    ap.add_argument("--cases", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    cases = json.load(open(a.cases))
    lc = lcm.LCM(a.lcm_url)
    got: list = []
    health: list = []
    lc.subscribe("CTF_COMMAND", lambda ch, d: got.append(ctf.command_t.decode(d)))
    lc.subscribe("CTF_HEALTH", lambda ch, d: health.append(ctf.health_t.decode(d)))
    out = []
    for c in cases:
        s = ctf.state_t()
        s.seq, s.tau, s.t_s = int(c["seq"]), _num(c["tau"]), 0.0
        s.x = [_num(v) for v in c["x"]]
        data = seal(s.encode())
        raw = c.get("raw")
        if raw == "truncate":
            data = data[:-10]
        elif raw == "extra":
            data = data + b"\0"
        elif raw == "flip":
            data = bytearray(data)
            data[40] ^= 0x08
            data = bytes(data)
        elif raw == "nocrc":
            data = s.encode()  # crc field 0
        elif raw == "fingerprint":
            data = bytearray(data)
            data[3] ^= 0xFF
            data = seal(bytes(data))
        got.clear()
        lc.publish("CTF_STATE", data)
        t_end = time.monotonic() + (0.3 if raw else 1.0)
        ans = None
        while ans is None and time.monotonic() < t_end:
            lc.handle_timeout(20)
            for m in got:
                if m.state_seq == s.seq:
                    ans = m
        rec = {"name": c["name"], "answered": ans is not None}
        if ans is not None:
            vals = list(ans.thrust_N) + list(ans.torque_Nm) + list(ans.q_C) + list(ans.u) + [
                ans.coulomb_N]
            rec.update(mode=ans.mode, reason=ans.reason, status=ans.status, flags=ans.flags,
                       finite=all(math.isfinite(v) for v in vals), thrust=list(ans.thrust_N),
                       q=list(ans.q_C), torque=list(ans.torque_Nm), u=list(ans.u),
                       coulomb_N=ans.coulomb_N)
        out.append(rec)
    end = ctf.state_t()
    end.seq, end.flags = 10**6, 1
    final = None
    for _ in range(20):
        lc.publish("CTF_STATE", seal(end.encode()))
        t_end = time.monotonic() + 0.2
        while final is None and time.monotonic() < t_end:
            lc.handle_timeout(20)
            final = next((h for h in health if h.flags & 1), None)
        if final is not None:
            break
    hrec = None
    if final is not None:
        hrec = {k: getattr(final, k) for k in ("steps", "rejected", "rejected_sequence",
                                               "rejected_time", "rejected_state",
                                               "rejected_corrupt", "numeric_errors",
                                               "hold_steps", "safe_steps", "mode", "reason")}
    json.dump({"cases": out, "health": hrec}, open(a.out, "w"), indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
