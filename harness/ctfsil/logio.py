"""LCM event logs of a SIL run: numpy arrays per channel, and log comparison (docs/sil.md).

Every message type of package ctf has a fixed size, so a channel's messages are decoded all
at once: the raw message bytes are stacked and viewed through a big-endian numpy structured
dtype made from the message definition (lcm_types/*.lcm); the dtype is checked once against
the lcm-gen Python class (`ctf.<type>.decode`) on a message with a distinct value in every
field, so a change of the .lcm files cannot go unnoticed.

    log = read_log("run.lcmlog")           # LogData
    log.state["x"]       -> (N, 12) float64, log.state["seq"], ["tau"], ["resend"], ...
    log.command["thrust_N"] -> (N, 3); log.truth[...]; log.health[...]
    log.state["log_us"]  -> the logger's receive time of each message [us, wall clock]
    save_npz(log, "run.npz"); load_npz("run.npz") -> LogData

    compare_logs("a.lcmlog", "b.lcmlog") -> LogDiff (identical or the first difference)

`compare_logs` compares the message contents channel by channel, in order, ignoring the
wall-clock fields `wall_ns` and `compute_ns`: it decodes each message, zeroes those fields,
re-encodes and compares bytes (done here on the structured arrays, which is the same
operation: fields are decoded into their big-endian slots, the ignored slots set to 0, and
the rows compared byte for byte).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from . import lcmtypes

CHANNELS: dict[str, str] = {
    "CTF_STATE": "state_t",
    "CTF_COMMAND": "command_t",
    "CTF_TRUTH": "truth_t",
    "CTF_HEALTH": "health_t",
    "CTF_NAV": "nav_t",  # the flight filter's output, with sensors (docs/navigation.md §3.6)
}
ATTR = {"CTF_STATE": "state", "CTF_COMMAND": "command", "CTF_TRUTH": "truth",
        "CTF_HEALTH": "health", "CTF_NAV": "nav"}
WALL_CLOCK_FIELDS = ("wall_ns", "compute_ns")
# fields ignored by the log comparison: the wall-clock ones, the run identity (random per run,
# docs/sil.md §2.3: two runs of the same scenario differ in it and nowhere else), and the
# message CRC (it covers them; lcm_types/ctf_msgcheck.h)
IGNORED_FIELDS = WALL_CLOCK_FIELDS + ("run_id", "crc")

_LCM_PRIM = {
    "int8_t": "i1", "byte": "u1", "boolean": "i1", "int16_t": "i2", "int32_t": "i4",
    "int64_t": "i8", "float": "f4", "double": "f8",
}

__all__ = [
    "CHANNELS",
    "WALL_CLOCK_FIELDS",
    "IGNORED_FIELDS",
    "crc32c",
    "seal",
    "LogData",
    "LogDiff",
    "message_dtype",
    "read_raw",
    "read_log",
    "decode_messages",
    "valid_messages",
    "save_npz",
    "load_npz",
    "compare_logs",
    "payload",
    "first_content_difference",
    "first_per_seq",
    "compare_raw",
]


def _lcm_types_dir() -> Path:
    env = os.environ.get("CTF_LCM_TYPES")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "lcm_types"


def _parse_lcm(text: str) -> list[tuple[str, str, tuple[int, ...]]]:
    """Fields (name, lcm type, dims) of the one struct in an .lcm file (fixed-size only)."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    m = re.search(r"struct\s+\w+\s*\{(.*)\}", text, flags=re.S)
    if not m:
        raise ValueError("no struct")
    out = []
    for stmt in m.group(1).split(";"):
        stmt = stmt.strip()
        if not stmt or stmt.startswith("const"):
            continue
        mm = re.fullmatch(r"(\w+)\s+(\w+)\s*((?:\[\s*\w+\s*\]\s*)*)", stmt)
        if not mm:
            raise ValueError(f"cannot parse field {stmt!r}")
        typ, name, dims_s = mm.groups()
        if typ not in _LCM_PRIM:
            raise ValueError(f"field {name}: type {typ} is not a fixed-size primitive")
        dims = tuple(int(d) for d in re.findall(r"\[\s*(\w+)\s*\]", dims_s))
        out.append((name, typ, dims))
    return out


_DTYPES: dict[str, np.dtype] = {}


def message_dtype(type_name: str) -> np.dtype:
    """Big-endian structured dtype of one encoded message: 8-byte fingerprint 'fp', then the
    fields of lcm_types/<type_name>.lcm; verified against the generated class."""
    if type_name in _DTYPES:
        return _DTYPES[type_name]
    path = _lcm_types_dir() / f"{type_name}.lcm"
    fields = _parse_lcm(path.read_text())
    dt = np.dtype([("fp", ">u8")] + [(n, ">" + _LCM_PRIM[t], d) if d else (n, ">" + _LCM_PRIM[t])
                                     for n, t, d in fields])
    _verify_dtype(type_name, dt, fields)
    _DTYPES[type_name] = dt
    return dt


def _lcm_class(type_name: str) -> Any:
    return getattr(lcmtypes.load(), type_name)


def _verify_dtype(type_name: str, dt: np.dtype, fields) -> None:
    cls = _lcm_class(type_name)
    msg = cls()
    v = 1
    for name, typ, dims in fields:
        n = int(np.prod(dims)) if dims else 1
        if typ in ("float", "double"):
            vals = [v + 0.5 + i for i in range(n)]
        else:
            vals = [(v + i) % 100 + 1 for i in range(n)]
        v += n
        if name not in getattr(cls, "__slots__", ()):
            raise RuntimeError(f"logio: lcm_types/{type_name}.lcm has field {name}, the "
                               f"generated class ctf.{type_name} has not: regenerate (make)")
        setattr(msg, name, vals if dims else vals[0])
    data = msg.encode()
    if len(data) != dt.itemsize:
        raise RuntimeError(f"logio: lcm_types/{type_name}.lcm gives {dt.itemsize} bytes, the "
                           f"generated class encodes {len(data)}: regenerate (make) or fix")
    rec = np.frombuffer(data, dtype=dt)[0]
    for name, _typ, _dims in fields:
        got = np.asarray(rec[name]).ravel()
        want = np.asarray(getattr(msg, name), dtype=float).ravel()
        if not np.array_equal(got.astype(float), want):
            raise RuntimeError(f"logio: field {type_name}.{name} decodes differently from the "
                               f"generated class")


# ---------------------------------------------------------------------------------------------
# reading


def read_raw(path: str | os.PathLike, channels: Iterable[str] | None = None
             ) -> dict[str, tuple[list[bytes], np.ndarray]]:
    """{channel: (list of message bytes in log order, logger timestamps [us])}."""
    import lcm  # noqa: PLC0415 - the LCM bindings are needed only by the processes that talk LCM

    want = set(channels) if channels is not None else None
    data: dict[str, list[bytes]] = {}
    stamps: dict[str, list[int]] = {}
    log = lcm.EventLog(str(path), "r")
    try:
        for ev in log:
            ch = ev.channel
            if want is not None and ch not in want:
                continue
            data.setdefault(ch, []).append(ev.data)
            stamps.setdefault(ch, []).append(ev.timestamp)
    finally:
        log.close()
    return {ch: (data[ch], np.asarray(stamps[ch], dtype=np.int64)) for ch in data}


def _stack(type_name: str, msgs: list[bytes]) -> np.ndarray:
    """Structured big-endian array of the raw messages (fingerprint checked)."""
    dt = message_dtype(type_name)
    if not msgs:
        return np.zeros(0, dtype=dt)
    bad = [i for i, m in enumerate(msgs) if len(m) != dt.itemsize]
    if bad:
        raise ValueError(f"{type_name}: message {bad[0]} has {len(msgs[bad[0]])} bytes, "
                         f"expected {dt.itemsize}")
    arr = np.frombuffer(b"".join(msgs), dtype=dt)
    fp = _lcm_class(type_name)._get_packed_fingerprint()
    fpv = np.frombuffer(fp, dtype=">u8")[0]
    wrong = np.nonzero(arr["fp"] != fpv)[0]
    if wrong.size:
        raise ValueError(f"{type_name}: message {int(wrong[0])} has a wrong fingerprint")
    return arr


def decode_messages(type_name: str, msgs: list[bytes]) -> dict[str, np.ndarray]:
    """Field name -> native-endian array (N,) or (N, dims...) for a list of raw messages."""
    arr = _stack(type_name, msgs)
    out: dict[str, np.ndarray] = {}
    for name in arr.dtype.names:
        if name == "fp":
            continue
        a = arr[name]
        out[name] = a.astype(a.dtype.newbyteorder("="))
    return out


@dataclass
class LogData:
    """Arrays per channel (field -> array), each with 'log_us' (logger receive time [us])."""

    state: dict[str, np.ndarray] = field(default_factory=dict)
    command: dict[str, np.ndarray] = field(default_factory=dict)
    truth: dict[str, np.ndarray] = field(default_factory=dict)
    health: dict[str, np.ndarray] = field(default_factory=dict)
    nav: dict[str, np.ndarray] = field(default_factory=dict)
    other_channels: dict[str, int] = field(default_factory=dict)  # channel -> message count
    other_run: dict[str, int] = field(default_factory=dict)  # channel -> messages of other runs
    corrupt: dict[str, int] = field(default_factory=dict)  # channel -> messages failing checks

    def channel(self, ch: str) -> dict[str, np.ndarray]:
        return getattr(self, ATTR[ch])

    def only_run(self, run_id: int) -> "LogData":
        """The messages of one run (field run_id, docs/sil.md §2.3); the others are counted
        per channel in other_run. A stale process or a log player may leave another run's
        messages on the bus, and the logger records all it hears."""
        out = LogData(other_channels=dict(self.other_channels), corrupt=dict(self.corrupt))
        for ch in CHANNELS:
            d = self.channel(ch)
            keep = np.asarray(d["run_id"]) == run_id
            setattr(out, ATTR[ch], {k: v[keep] for k, v in d.items()})
            out.other_run[ch] = int(self.other_run.get(ch, 0) + np.count_nonzero(~keep))
        return out

    def counts(self) -> dict[str, int]:
        return {ch: int(len(self.channel(ch).get("log_us", []))) for ch in CHANNELS}


def _crc32c_rows(rows: np.ndarray) -> np.ndarray:
    """CRC-32C of each row of a (N, L) uint8 array, vectorised over the rows (crc32c)."""
    if not _CRC32C_TABLE:
        crc32c(b"")
    table = np.asarray(_CRC32C_TABLE, dtype=np.uint32)
    c = np.full(rows.shape[0], 0xFFFFFFFF, dtype=np.uint32)
    for j in range(rows.shape[1]):
        c = (c >> np.uint32(8)) ^ table[(c ^ rows[:, j]) & np.uint32(0xFF)]
    return c ^ np.uint32(0xFFFFFFFF)


def valid_messages(type_name: str, msgs: list[bytes]) -> np.ndarray:
    """Which raw messages pass the receivers' integrity check (lcm_types/ctf_msgcheck.h): the
    type's size, its fingerprint, and the CRC-32C of the bytes before the `crc` field. The
    logger records whatever is on the bus, a load test's garbage included."""
    dt = message_dtype(type_name)
    ok = np.array([len(m) == dt.itemsize for m in msgs], dtype=bool)
    idx = np.nonzero(ok)[0]
    if idx.size:
        rows = np.frombuffer(b"".join(msgs[i] for i in idx), dtype=np.uint8).reshape(
            idx.size, dt.itemsize)
        fp = np.frombuffer(_lcm_class(type_name)._get_packed_fingerprint(), dtype=np.uint8)
        good = np.all(rows[:, :8] == fp, axis=1)
        crc = rows[:, -4:].astype(np.uint32)
        crc = (crc[:, 0] << 24) | (crc[:, 1] << 16) | (crc[:, 2] << 8) | crc[:, 3]
        good &= _crc32c_rows(rows[:, :-4]) == crc
        ok[idx] = good
    return ok


def read_log(path: str | os.PathLike, run_id: int | None = None) -> LogData:
    """Reads a SIL event log into numpy arrays per channel (CTF_STATE, CTF_COMMAND, CTF_TRUTH,
    CTF_HEALTH, CTF_NAV); other channels are only counted. Messages failing the integrity check
    (valid_messages) are dropped and counted per channel in LogData.corrupt. run_id: keep
    only that run's messages (LogData.only_run)."""
    raw = read_raw(path)
    out = LogData()
    for ch, (msgs, ts) in raw.items():
        if ch in CHANNELS:
            ok = valid_messages(CHANNELS[ch], msgs)
            out.corrupt[ch] = int(np.count_nonzero(~ok))
            d = decode_messages(CHANNELS[ch], [m for m, g in zip(msgs, ok) if g])
            d["log_us"] = ts[ok]
            setattr(out, ATTR[ch], d)
        else:
            out.other_channels[ch] = len(msgs)
    for ch in CHANNELS:  # empty channels still get their fields
        if not out.channel(ch):
            d = decode_messages(CHANNELS[ch], [])
            d["log_us"] = np.zeros(0, dtype=np.int64)
            setattr(out, ATTR[ch], d)
    return out if run_id is None else out.only_run(run_id)


def save_npz(log: LogData, path: str | os.PathLike) -> None:
    """Writes the arrays as `<attr>.<field>` entries (e.g. 'state.x', 'truth.srp1_N')."""
    arrays: dict[str, np.ndarray] = {}
    for ch, attr in ATTR.items():
        for k, v in log.channel(ch).items():
            arrays[f"{attr}.{k}"] = v
    for ch, n in log.other_channels.items():
        arrays[f"other.{ch}"] = np.asarray(n)
    for ch, n in log.other_run.items():
        arrays[f"other_run.{ch}"] = np.asarray(n)
    for ch, n in log.corrupt.items():
        arrays[f"corrupt.{ch}"] = np.asarray(n)
    np.savez_compressed(path, **arrays)


def load_npz(path: str | os.PathLike) -> LogData:
    out = LogData()
    with np.load(path) as z:
        for key in z.files:
            attr, _, name = key.partition(".")
            if attr == "other":
                out.other_channels[name] = int(z[key])
            elif attr == "other_run":
                out.other_run[name] = int(z[key])
            elif attr == "corrupt":
                out.corrupt[name] = int(z[key])
            elif attr in ATTR.values():
                getattr(out, attr)[name] = z[key]
    return out


# ---------------------------------------------------------------------------------------------
# comparison


@dataclass
class LogDiff:
    identical: bool
    counts: dict[str, tuple[int, int]]  # channel -> (messages in a, in b)
    channel: str | None = None  # first difference: channel,
    index: int | None = None  # message index within the channel,
    field: str | None = None  # first differing field (or "(count)"),
    a: Any = None  # the values in a and b
    b: Any = None

    def __str__(self) -> str:
        if self.identical:
            return ("identical message contents (ignoring " + ", ".join(IGNORED_FIELDS) +
                    "): " + ", ".join(f"{c} {n[0]}" for c, n in self.counts.items()))
        return (f"first difference: channel {self.channel}, message {self.index}, field "
                f"{self.field}: {self.a!r} vs {self.b!r}")


def _zeroed(type_name: str, msgs: list[bytes], ignore: Iterable[str]) -> np.ndarray:
    arr = _stack(type_name, msgs).copy()
    for f in ignore:
        if f in arr.dtype.names:
            arr[f] = 0
    return arr


def compare_raw(ra: Mapping[str, tuple[list[bytes], np.ndarray]],
                rb: Mapping[str, tuple[list[bytes], np.ndarray]],
                channels: Iterable[str] | None = None,
                ignore: Iterable[str] = IGNORED_FIELDS) -> LogDiff:
    chans = list(channels) if channels is not None else list(CHANNELS)
    ignore = tuple(ignore)
    counts = {ch: (len(ra.get(ch, ([], None))[0]), len(rb.get(ch, ([], None))[0]))
              for ch in chans}
    for ch in chans:
        ma = ra.get(ch, ([], None))[0]
        mb = rb.get(ch, ([], None))[0]
        A = _zeroed(CHANNELS[ch], list(ma), ignore)
        Bv = _zeroed(CHANNELS[ch], list(mb), ignore)
        n = min(len(A), len(Bv))
        if n:
            va = A[:n].view(np.dtype((np.void, A.dtype.itemsize)))
            vb = Bv[:n].view(np.dtype((np.void, Bv.dtype.itemsize)))
            neq = np.nonzero(va != vb)[0]
            if neq.size:
                i = int(neq[0])
                for f in A.dtype.names:
                    if A[i][f].tobytes() != Bv[i][f].tobytes():
                        return LogDiff(False, counts, ch, i, f, _py(A[i][f]), _py(Bv[i][f]))
                return LogDiff(False, counts, ch, i, "(bytes)")  # pragma: no cover
        if len(A) != len(Bv):
            return LogDiff(False, counts, ch, n, "(count)", len(A), len(Bv))
    return LogDiff(True, counts)


def _py(v: Any) -> Any:
    a = np.asarray(v)
    return a.item() if a.ndim == 0 else a.tolist()


def payload(log: LogData, ch: str) -> dict[str, np.ndarray]:
    """A channel's fields that a run's content consists of: all but IGNORED_FIELDS (clocks,
    run identity, CRC) and the logger's receive time."""
    return _payload_fields(log.channel(ch))


def _payload_fields(d: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v for k, v in d.items() if k not in IGNORED_FIELDS and k != "log_us"}


def first_per_seq(log: LogData, ch: str) -> dict[str, np.ndarray]:
    """A channel's messages, keeping the first one of each sequence number (in log order): what
    the sender published first. Later ones with the same seq are its re-sends and duplicate
    answers, or a stale or hostile sender's copies (a valid message of an old seq)."""
    d = log.channel(ch)
    seq = np.asarray(d.get("seq", []))
    _, first = np.unique(seq, return_index=True)
    keep = np.sort(first)
    return {k: v[keep] for k, v in d.items()}


def first_content_difference(a: LogData, b: LogData,
                             channels: Iterable[str] = ("CTF_STATE", "CTF_COMMAND", "CTF_TRUTH")
                             ) -> str | None:
    """None if two runs carry the same messages on `channels`, else "CHANNEL.FIELD differs
    (first at message i)" or the two counts. Per channel the first message of each sequence
    number (first_per_seq) is compared, payload fields only (payload)."""
    for ch in channels:
        pa, pb = _payload_fields(first_per_seq(a, ch)), _payload_fields(first_per_seq(b, ch))
        for k in pa:
            va, vb = pa[k], pb[k]
            if va.shape[0] != vb.shape[0]:
                return f"{ch}: {va.shape[0]} messages against {vb.shape[0]}"
            neq = np.nonzero(~np.all((va == vb).reshape(va.shape[0], -1), axis=1))[0]
            if neq.size:
                return f"{ch}.{k} differs (first at message {int(neq[0])})"
    return None


def compare_logs(path_a: str | os.PathLike, path_b: str | os.PathLike,
                 channels: Iterable[str] | None = None,
                 ignore: Iterable[str] = IGNORED_FIELDS) -> LogDiff:
    """Whether two logs carry the same messages (contents, in order per channel) on the
    CTF_* channels, ignoring the wall-clock fields; else the first difference."""
    chans = list(channels) if channels is not None else list(CHANNELS)
    return compare_raw(read_raw(path_a, chans), read_raw(path_b, chans), chans, ignore)


_CRC32C_TABLE: list[int] = []


def crc32c(data: bytes) -> int:
    """CRC-32C (Castagnoli) as lcm_types/ctf_msgcheck.c computes it."""
    if not _CRC32C_TABLE:
        for i in range(256):
            c = i
            for _ in range(8):
                c = (c >> 1) ^ (0x82F63B78 if c & 1 else 0)
            _CRC32C_TABLE.append(c)
    c = 0xFFFFFFFF
    for b in data:
        c = (c >> 8) ^ _CRC32C_TABLE[(c ^ b) & 0xFF]
    return c ^ 0xFFFFFFFF


def seal(encoded: bytes) -> bytes:
    """An encoded ctf message with its trailing `crc` field set (what the C nodes send)."""
    return encoded[:-4] + crc32c(encoded[:-4]).to_bytes(4, "big")
