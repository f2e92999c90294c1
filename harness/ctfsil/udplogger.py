"""The default logger of a SIL run: the LCM multicast groups of the run (its bus and its truth
bus, docs/sil.md §2.4) read with plain sockets with large receive buffers, written as one LCM
event log (`python -m ctfsil.udplogger --out LOG [--lcm-url URL ...]`).
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import socket
import struct
import sys
import time
from pathlib import Path
from typing import Sequence

from .netns import NETNS_LCM_URL, parse_udpm


LOG_MAGIC = 0xEDA1DA01  # LCM event-log sync word
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux: kernel receive time, ns
_ANC = socket.CMSG_SPACE(16)  # one struct timespec
_TS = struct.Struct("@qq")
BATCH_MS = 2.0  # default pause between drains (--batch-ms)


def _open_group(url: str, rcvbuf: int) -> socket.socket:
    """A non-blocking member socket of the multicast group and port of an udpm:// URL, its
    receive buffer forced to rcvbuf bytes (SO_RCVBUFFORCE as root, else SO_RCVBUF)."""
    host, port, _ = parse_udpm(url)
    sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sk.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if hasattr(socket, "SO_REUSEPORT"):
        sk.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        sk.setsockopt(socket.SOL_SOCKET, 33, rcvbuf)  # SO_RCVBUFFORCE (needs root)
    except OSError:
        sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sk.bind(("", port))
    mreq = struct.pack("=4s4s", socket.inet_aton(host), socket.inet_aton("0.0.0.0"))
    sk.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
    sk.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    sk.setblocking(False)
    return sk


def _drain(sk: socket.socket, out: list[tuple[int, bytes, tuple]]) -> None:
    """Appends (receive time [us, wall clock], datagram, sender) for every datagram queued on
    sk now. The time is the kernel's (SO_TIMESTAMPNS), taken when the datagram arrived, so it
    does not depend on when this process reads it; our clock if the kernel gave none."""
    while True:
        try:
            data, anc, _flags, src = sk.recvmsg(65536, _ANC)
        except BlockingIOError:
            return
        us = None
        for level, kind, cd in anc:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(cd) >= _TS.size:
                sec, ns = _TS.unpack_from(cd)
                us = sec * 1_000_000 + ns // 1000
        out.append((time.time_ns() // 1000 if us is None else us, data, src))


def run(args: argparse.Namespace) -> int:
    """A logger that reads the LCM multicast groups of --lcm-url (one or more; the run's bus
    and its truth bus) with plain sockets (receive buffers forced to --rcvbuf bytes as root)
    and writes one LCM event log (the lcm-logger format), in the order the messages are
    read: a slow moment of this process is absorbed by the kernel buffers instead of losing
    messages. It reads in batches, --batch-ms apart (one wake-up per batch, not per
    datagram: the nodes keep the cores), and writes each batch in the order of the kernel's
    receive times. LCM short and fragmented messages; event timestamp = the kernel's receive
    time of the datagram (wall clock [us]).
    Counts gaps in each sender's LCM sequence numbers (kernel-level loss) and reports them
    on stderr at the end. Writes --ready-file once it is a member of every group. Ends on
    SIGINT or SIGTERM after draining what is queued (flushes and closes)."""

    urls = args.lcm_url or [NETNS_LCM_URL]
    socks = [_open_group(u, args.rcvbuf) for u in dict.fromkeys(urls)]
    fh = open(args.out, "wb")
    stop: list[int] = []

    def on_sig(signum, frame):  # noqa: ARG001 - the signature the caller requires
        stop.append(signum)

    signal.signal(signal.SIGINT, on_sig)
    signal.signal(signal.SIGTERM, on_sig)
    if args.ready_file:
        Path(args.ready_file).write_text(str(os.getpid()))
    frags: dict = {}
    last_seq: dict = {}
    gaps = 0
    n = 0
    hdr = struct.Struct(">Iqqii")
    last_flush = time.monotonic()

    def write(ts: int, ch: bytes, payload: bytes) -> None:
        nonlocal n
        fh.write(hdr.pack(LOG_MAGIC, n, ts, len(ch), len(payload)))
        fh.write(ch)
        fh.write(payload)
        n += 1

    def handle(now: int, data: bytes, src: tuple) -> None:
        nonlocal gaps
        if len(data) < 8:
            return
        magic = data[:4]
        seqno = struct.unpack(">I", data[4:8])[0]
        if magic == b"LC02":
            prev = last_seq.get(src)
            if prev is not None and seqno != (prev + 1) & 0xFFFFFFFF:
                gaps += 1
            last_seq[src] = seqno
            z = data.index(b"\0", 8)
            write(now, data[8:z], data[z + 1:])
        elif magic == b"LC03" and len(data) >= 20:
            size, off, fno, nf = struct.unpack(">IIHH", data[8:20])
            body = data[20:]
            key = (src, seqno)
            if fno == 0:
                prev = last_seq.get(src)
                if prev is not None and seqno != (prev + 1) & 0xFFFFFFFF:
                    gaps += 1
                last_seq[src] = seqno
                z = body.index(b"\0")
                frags[key] = [body[:z], bytearray(size), nf, now]
                body = body[z + 1:]
            ent = frags.get(key)
            if ent is None:
                return
            ent[1][off:off + len(body)] = body
            ent[2] -= 1
            if ent[2] == 0:
                write(ent[3], ent[0], bytes(ent[1]))
                del frags[key]
    timeout = 0.1
    while True:
        ready, _, _ = select.select(socks, [], [], timeout)
        if not ready:
            if stop:
                break
            fh.flush()
            continue
        batch: list[tuple[int, bytes, tuple]] = []
        for sk in ready:  # each ready socket drained of what it holds now
            _drain(sk, batch)
        batch.sort(key=lambda e: e[0])  # the buses merged in the order the kernel received
        for now, data, src in batch:
            handle(now, data, src)
        if time.monotonic() - last_flush > 0.1:
            fh.flush()
            last_flush = time.monotonic()
        if stop:
            timeout = 0.05
        elif args.batch_ms > 0:
            # let messages gather in the kernel buffers (their receive times are the
            # kernel's): a wake-up per batch, not per datagram, leaves the cores to the nodes
            time.sleep(args.batch_ms * 1e-3)
    fh.close()
    sys.stderr.write(f"udp-logger: {n} messages, {gaps} sequence gaps, "
                     f"{len(frags)} incomplete\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctfsil.udplogger",
                                 description="LCM logger on a plain socket with a large buffer")
    ap.add_argument("--lcm-url", action="append", default=None,
                    help=f"an udpm:// bus to record (repeat for several; default {NETNS_LCM_URL})")
    ap.add_argument("--out", required=True)
    ap.add_argument("--rcvbuf", type=int, default=256 * 1024 * 1024)
    ap.add_argument("--ready-file", default=None)
    ap.add_argument("--batch-ms", type=float, default=BATCH_MS,
                    help=f"pause between drains of the sockets [ms] (default {BATCH_MS}; 0: none)")
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
