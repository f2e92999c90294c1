"""Publishes recorded messages again, as a stale process or an `lcm-logplayer` of an old log
would (test_run_identity.py): the given raw messages on one channel, in order, at a fixed
rate, round and round, for a given time.

    python stale_player.py --lcm-url URL --channel CTF_STATE --msgs FILE --rate 40 --duration-s 5

FILE: the messages, each as a 4-byte big-endian length and the bytes (as written by the test).
"""

from __future__ import annotations

import argparse
import struct
import time

import lcm


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lcm-url", required=True)
    ap.add_argument("--channel", required=True)
    ap.add_argument("--msgs", required=True)
    ap.add_argument("--rate", type=float, required=True)
    ap.add_argument("--duration-s", type=float, required=True)
    a = ap.parse_args()
    blob = open(a.msgs, "rb").read()
    msgs, i = [], 0
    while i < len(blob):
        (n,) = struct.unpack_from(">I", blob, i)
        msgs.append(blob[i + 4:i + 4 + n])
        i += 4 + n
    lc = lcm.LCM(a.lcm_url)
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < a.duration_s:
        lc.publish(a.channel, msgs[k % len(msgs)])
        k += 1
        time.sleep(max(0.0, t0 + k / a.rate - time.monotonic()))
    print(f"stale-player: {k} messages", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
