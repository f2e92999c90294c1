"""A load generator for the SIL bus (docs/robustness.md, "Load"): garbage on the state and
command channels at a fixed rate, as a faulty or hostile process on the bus would send it.

    python -m ctfsil.flooder --lcm-url URL --run-id ID --rate 10000 --duration-s 30

Round-robin over the two channels (CTF_STATE, CTF_COMMAND) and four kinds of message:
  random      random bytes of a random length (1..600)
  fingerprint a well-formed message of the channel's type whose fingerprint is wrong
  crc         a message of the run (its run id, a sequence number ahead of the run) with the
              right fingerprint and a wrong CRC: only the CRC keeps it out
  old         a valid message of the run (right fingerprint, run id and CRC) with an old
              sequence number: 10 steps behind the newest truth message heard (the flooder
              listens to CTF_TRUTH, which only the plant sends, on the run's bus and on
              --truth-url, the run's truth bus, docs/sil.md §2.4); not sent before step 10
Prints one JSON line at the end: messages sent per kind, the achieved rate.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import struct
import sys
import time
from typing import Any, Sequence

from . import lcmtypes
from .logio import crc32c, seal

KINDS = ("random", "fingerprint", "crc", "old")
CHANNELS = ("CTF_STATE", "CTF_COMMAND")
OLD_BY = 10  # an "old" message is this many steps behind the newest truth
_SEQ_OFFSET = 8  # every ctf message: 8 bytes fingerprint, then int64 seq


def _templates(run_id: int) -> dict[str, bytes]:
    ctf = lcmtypes.load()
    s = ctf.state_t()
    s.run_id, s.tau, s.t_s = run_id, 1e-3, 1.0
    s.x = [-5e-4, 2e-4, -1e-4, 0.01, 0.01, 9.1e-8] + [0.0] * 6
    c = ctf.command_t()
    c.run_id = run_id
    return {"CTF_STATE": seal(s.encode()), "CTF_COMMAND": seal(c.encode())}


def _with_seq(msg: bytes, ch: str, seq: int, good_crc: bool) -> bytes:
    b = bytearray(msg)
    struct.pack_into(">q", b, _SEQ_OFFSET, seq)
    if ch == "CTF_COMMAND":  # state_seq follows seq and run_id
        struct.pack_into(">q", b, _SEQ_OFFSET + 16, seq)
    crc = crc32c(bytes(b[:-4]))
    struct.pack_into(">I", b, len(b) - 4, crc if good_crc else crc ^ 0x5A5A5A5A)
    return bytes(b)


class Flood:
    """The message generator (no I/O): next(newest_step) -> (channel, kind, bytes)."""

    def __init__(self, run_id: int, seed: int) -> None:
        self.rng = random.Random(seed)
        self.tmpl = _templates(run_id)
        self.k = 0
        self.garbage = [self.rng.randbytes(self.rng.randint(1, 600)) for _ in range(256)]
        self.old_cache: dict[tuple[str, int], bytes] = {}

    def next(self, newest: int) -> tuple[str, str, bytes]:
        ch = CHANNELS[self.k % 2]
        kind = KINDS[(self.k // 2) % 4]
        self.k += 1
        if kind == "random":
            return ch, kind, self.garbage[self.k % len(self.garbage)]
        t = self.tmpl[ch]
        if kind == "fingerprint":
            return ch, kind, self.rng.randbytes(8) + t[8:]
        if kind == "crc":
            return ch, kind, _with_seq(t, ch, max(newest, 0) + 1000, good_crc=False)
        if newest < OLD_BY:  # nothing is old yet: a random one instead
            return ch, "random", self.garbage[self.k % len(self.garbage)]
        key = (ch, newest - OLD_BY)
        if key not in self.old_cache:
            if len(self.old_cache) > 4096:
                self.old_cache.clear()
            self.old_cache[key] = _with_seq(t, ch, newest - OLD_BY, good_crc=True)
        return ch, kind, self.old_cache[key]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lcm-url", required=True)
    ap.add_argument("--truth-url", default=None, help="the run's truth bus, if it has one")
    ap.add_argument("--run-id", type=int, required=True)
    ap.add_argument("--rate", type=float, default=10000.0, help="messages per second")
    ap.add_argument("--duration-s", type=float, default=86400.0,
                    help="stop after this long (default: at SIGTERM, the end of the run)")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    import lcm  # noqa: PLC0415 - the LCM bindings are needed only by the processes that talk LCM

    lc = lcm.LCM(a.lcm_url)
    newest = [-1]

    def on_truth(_ch: str, data: bytes) -> None:
        if len(data) >= _SEQ_OFFSET + 8:
            newest[0] = max(newest[0], struct.unpack_from(">q", data, _SEQ_OFFSET)[0])

    listeners = [lc] + ([lcm.LCM(a.truth_url)] if a.truth_url else [])
    for li in listeners:
        li.subscribe("CTF_TRUTH", on_truth)
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))  # the run's end
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    fl = Flood(a.run_id, a.seed)
    sent: dict[str, Any] = {k: 0 for k in KINDS}
    t0 = time.monotonic()
    n = 0
    burst = max(1, int(a.rate / 1000))  # messages per millisecond slot
    while not stop[0]:
        if time.monotonic() - t0 >= a.duration_s:
            break
        for _ in range(burst):
            ch, kind, msg = fl.next(newest[0])
            lc.publish(ch, msg)
            sent[kind] += 1
            n += 1
        for li in listeners:
            while li.handle_timeout(0) > 0:
                pass
        wait = t0 + n / a.rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    wall = time.monotonic() - t0
    print(json.dumps({"sent": n, "wall_s": wall, "rate_hz": n / wall if wall > 0 else 0.0,
                      "per_kind": sent, "newest_truth_seq": newest[0]}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
