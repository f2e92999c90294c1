"""Test doubles of the SIL runner (ctfsil.netns): a pair of dummy LCM processes that mimic the
lockstep exchange of the plant and the flight software with raw byte messages, to test the
runner without the C programs, and a self-test that runs them in a private namespace.

    python tests/py/netns_doubles.py dummy-driver|dummy-echo|selftest [...]
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Sequence

import lcm

from ctfsil.netns import NETNS_LCM_URL, Proc, run_processes
from ctfsil.progress import ProgressBar

HERE = str(Path(__file__).resolve())


def _dummy_driver(args: argparse.Namespace) -> int:
    """Plant-like: publishes PING k, waits for PONG k (re-sending up to `retries` times after
    `timeout_ms`), prints `progress k n` lines, then END; exit 3 when a PONG never comes."""
    lc = lcm.LCM(args.lcm_url)
    got: dict[int, bytes] = {}
    lc.subscribe("DUMMY_PONG", lambda ch, data: got.__setitem__(struct.unpack(">q", data[:8])[0],
                                                                data))
    n = args.n
    every = max(1, n // 100)
    for k in range(n):
        for attempt in range(args.retries + 1):
            lc.publish("DUMMY_PING", struct.pack(">qi", k, attempt))
            t_end = time.monotonic() + args.timeout_ms / 1000.0
            while k not in got and time.monotonic() < t_end:
                lc.handle_timeout(max(1, int((t_end - time.monotonic()) * 1000)))
            if k in got:
                break
        else:
            sys.stderr.write(f"dummy-driver: no answer for seq {k} after {args.retries} "
                             f"re-sends\n")
            return 3
        if k % every == 0:
            sys.stderr.write(f"progress {k} {n}\n")
            sys.stderr.flush()
        if args.sleep_ms > 0:
            time.sleep(args.sleep_ms / 1000.0)
    for _ in range(5):
        lc.publish("DUMMY_PING", struct.pack(">qi", -1, 0))
        time.sleep(0.01)
    sys.stderr.write(f"progress {n} {n}\n")
    return 0


def _dummy_echo(args: argparse.Namespace) -> int:
    """FSW-like: answers each PING with PONG (same seq); exits 0 on seq -1."""
    lc = lcm.LCM(args.lcm_url)
    done = []

    def on_ping(ch, data):  # noqa: ARG001 - the signature the caller requires
        k = struct.unpack(">q", data[:8])[0]
        if k < 0:
            done.append(True)
            return
        lc.publish("DUMMY_PONG", struct.pack(">q", k) + data[8:])

    lc.subscribe("DUMMY_PING", on_ping)
    lc.publish("DUMMY_READY", b"1")
    t_end = time.monotonic() + args.max_s
    while not done and time.monotonic() < t_end:
        lc.handle_timeout(100)
    return 0 if done else 5


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="netns_doubles.py", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("dummy-driver", help="plant-like dummy LCM process")
    p.add_argument("--lcm-url", default=NETNS_LCM_URL)
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--timeout-ms", type=int, default=200)
    p.add_argument("--retries", type=int, default=3)
    p.add_argument("--sleep-ms", type=float, default=0.0)
    p = sub.add_parser("dummy-echo", help="fsw-like dummy LCM process")
    p.add_argument("--lcm-url", default=NETNS_LCM_URL)
    p.add_argument("--max-s", type=float, default=60.0)
    p = sub.add_parser("selftest", help="a dummy run in a private namespace; prints the outcome")
    p.add_argument("--n", type=int, default=200)
    a = ap.parse_args(argv)
    if a.cmd == "dummy-driver":
        return _dummy_driver(a)
    if a.cmd == "dummy-echo":
        return _dummy_echo(a)
    with tempfile.TemporaryDirectory(prefix="ctfsil-netns-") as d:
        py = sys.executable
        bar = ProgressBar("selftest")
        out = run_processes(
            [Proc("echo", [py, HERE, "dummy-echo", "--lcm-url", "{LCM_URL}"],
                  ready={"channel": "DUMMY_READY", "timeout_s": 5.0}),
             Proc("driver", [py, HERE, "dummy-driver", "--lcm-url", "{LCM_URL}", "--n",
                             str(a.n)], main=True)],
            d, log_path=Path(d) / "selftest.lcmlog", timeout_s=120, progress=bar)
        bar.close()
        print(json.dumps(asdict(out), indent=1, default=str))
        return 0 if out.ok and out.rc("driver") == 0 and out.rc("echo") == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
