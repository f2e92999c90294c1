"""Writes the link target's seeds (tests/fuzz/seeds/link) from the state target's seeds
(make_state_seeds.py), with the frame format of docs/pil.md §3 written out here (struct and
zlib's CRC-32, not the C codec). Run from the repository root after make_state_seeds.py:

    PYTHONPATH=harness:build/gen/py .venv/bin/python tests/fuzz/make_link_seeds.py

Seeds (fuzz_link.c's input: a flag byte, then records or raw bytes):
- `init-nominal`, `init-measured`: records (flag 1) INIT with the default configuration,
  then the state seed's state as STATE frames (seq 5, 6, 7 a period apart: the perfect
  state for the paper table, the measured one, all groups, for the navigation table);
- `raw-init-nominal`: the same frames as bytes (flag 0), CRCs computed here;
- `host-answers`: records of the host's side: a COMMAND and the nine NAV chunks of a block.
fuzz-regress requires one measured state through the filter and its NAV chunks.
"""

from __future__ import annotations

import struct
import sys
import zlib
from pathlib import Path

import ctf

HERE = Path(__file__).resolve().parent
OUT = HERE / "seeds" / "link"
MAGIC = 0x4C465443
T_INIT, T_STATE, T_COMMAND, T_NAV = 1, 3, 4, 5
NAV_BYTES, NAV_CHUNK = 1928, 216
INIT = struct.pack("<IIddd", 5, 10, 1.5, 0.0, 1e-9)  # hold, recover, beta_max, eps_min, x_min
DTAU = 0.01 / 5  # the state seeds' tau at seq 5


def _state_payload(m: ctf.state_t, seq: int) -> bytes:
    tau = m.tau + (seq - m.seq) * DTAU
    measured = 1 if m.flags & ctf.state_t.FLAG_MEASURED else 0
    return struct.pack("<BBqd12dBI12d", 1, 0, seq, tau, *m.x, measured, m.valid & 0xFF,
                       m.od_tau, *m.od, m.range_tau, m.range_eps, m.angles_tau, *m.angles)


def _records(frames: list[tuple[int, bytes]]) -> bytes:
    return b"\x01" + b"".join(struct.pack("<BH", t, len(p)) + p for t, p in frames)


def _raw(frames: list[tuple[int, bytes]]) -> bytes:
    out = b"\x00"
    for seq, (t, p) in enumerate(frames):
        head = struct.pack("<IHHI", MAGIC, t, len(p), seq) + p
        out += head + struct.pack("<I", zlib.crc32(head))
    return out


def _state_seed(name: str) -> ctf.state_t:
    body = (HERE / "seeds" / "state" / f"{name}-sealed").read_bytes()[1:]
    return ctf.state_t.decode(body)


def main() -> int:
    nominal, measured = _state_seed("nominal"), _state_seed("measured-all")
    flights = {
        "init-nominal": [(T_INIT, INIT)] + [(T_STATE, _state_payload(nominal, k))
                                            for k in (5, 6, 7)],
        "init-measured": [(T_INIT, INIT)] + [(T_STATE, _state_payload(measured, k))
                                             for k in (5, 6, 7)],
    }
    command = struct.pack("<15d5i9QiIB", *([0.0] * 15), 0, 0, 0, 0, 0, *([1] * 9), 0, 1234, 1)
    assert len(command) == 221
    block = bytes(range(256)) * (NAV_BYTES // 256) + bytes(NAV_BYTES % 256)
    nav = [(T_NAV, bytes([i, 9]) + block[i * NAV_CHUNK:(i + 1) * NAV_CHUNK]) for i in range(9)]
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.iterdir():
        old.unlink()
    for name, frames in flights.items():
        (OUT / name).write_bytes(_records(frames))
    (OUT / "raw-init-nominal").write_bytes(_raw(flights["init-nominal"]))
    (OUT / "host-answers").write_bytes(_records([(T_COMMAND, command)] + nav))
    print(f"{len(flights) + 2} seeds in {OUT.relative_to(HERE.parents[1])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
