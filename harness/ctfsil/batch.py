"""The batch closed loop `ctf-batch` (batch/, docs/performance.md) from Python.

`run(...)` runs `ctf-batch run` and returns its one-line JSON summary (plus the exit
status); `read_history(path)` reads the binary time history of --history and
`read_nav_history(path)` the navigation filter's output of --nav-history (the formats are
documented in batch/ctf_batch.h and `ctf-batch --help`).
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

from .sil import binary

HIST_MAGIC = b"CTFHIST1"
HIST_VERSION = 2
HIST_HEADER = 64
HIST_FIELDS = 25
# record layout (batch/ctf_batch.h): name -> (first column, width)
HIST_COLUMNS = {"tau": (0, 1), "t_s": (1, 1), "X": (2, 12), "thrust_N": (14, 3),
                "torque_Nm": (17, 2), "coulomb_N": (19, 1), "q_C": (20, 2), "mode": (22, 1),
                "flags": (23, 1), "reason": (24, 1)}


def _read_records(path: str | os.PathLike, magic: bytes, version_expected: int,
                  fields: int, columns: dict, what: str) -> dict:
    """A ctf-batch record file (the history and the nav history share the 64-byte header,
    batch/ctf_batch.h): header fields (version, every, records, period_s, omega, l_m) and one
    array per column (width-1 columns as 1-D arrays); ValueError naming the file otherwise."""
    raw = Path(path).read_bytes()
    if len(raw) < HIST_HEADER or raw[:8] != magic:
        raise ValueError(f"{path}: not a ctf-batch {what} (magic {raw[:8]!r})")
    version, hsize, nfields, every = struct.unpack_from("<4I", raw, 8)
    (nrec,) = struct.unpack_from("<Q", raw, 24)
    period_s, omega, l_m = struct.unpack_from("<3d", raw, 32)
    if version != version_expected or hsize != HIST_HEADER or nfields != fields:
        raise ValueError(f"{path}: unsupported {what} (version {version}, header {hsize}, "
                         f"fields {nfields}; expected version {version_expected}, header "
                         f"{HIST_HEADER}, fields {fields})")
    body = np.frombuffer(raw, dtype="<f8", offset=HIST_HEADER)
    if body.size != nrec * fields:
        raise ValueError(f"{path}: {body.size} reals for {nrec} records of {fields}")
    rec = body.reshape(nrec, fields)
    out: dict = {"version": version, "every": every, "records": nrec, "period_s": period_s,
                 "omega": omega, "l_m": l_m}
    for name, (c, w) in columns.items():
        out[name] = rec[:, c] if w == 1 else rec[:, c:c + w]
    return out


def read_history(path: str | os.PathLike) -> dict:
    """The history as a dict: header fields (version, every, records, period_s, omega,
    l_m) and one array per column of HIST_COLUMNS (width-1 columns as 1-D arrays)."""
    return _read_records(path, HIST_MAGIC, HIST_VERSION, HIST_FIELDS, HIST_COLUMNS, "history")


NAVH_MAGIC = b"CTFNAVH1"
NAVH_VERSION = 1
NAVH_NXI = 18
NAVH_FIELDS = 214
# record layout (batch/ctf_batch.h, docs/navigation.md §3.6): name -> (first column, width)
NAVH_COLUMNS = {"tau": (0, 1), "xhat": (1, 18), "p_upper": (19, 171), "status": (190, 3),
                "nis": (193, 3), "innov": (196, 9), "innov_sigma": (205, 9)}


def read_nav_history(path: str | os.PathLike) -> dict:
    """The --nav-history file as a dict: header fields (version, every, records, period_s,
    omega, l_m), one array per column of NAVH_COLUMNS, and "P": the scaled 18 x 18
    covariance of each record rebuilt symmetric from its upper triangle (records x 18 x 18;
    the physical one is D P D with D the table's nav.p0_sigma), "status" as int."""
    out = _read_records(path, NAVH_MAGIC, NAVH_VERSION, NAVH_FIELDS, NAVH_COLUMNS,
                        "nav history")
    iu, ju = np.triu_indices(NAVH_NXI)
    P = np.zeros((int(out["records"]), NAVH_NXI, NAVH_NXI))
    P[:, iu, ju] = out["p_upper"]
    P[:, ju, iu] = out["p_upper"]
    out["P"] = P
    out["status"] = out["status"].astype(np.int64)
    return out


def run(scenario: str | os.PathLike, *, table: str | os.PathLike | None = None,
        sets: Sequence[str] = (), history: str | os.PathLike | None = None, every: int = 1,
        nav_history: str | os.PathLike | None = None,
        metrics_json: str | os.PathLike | None = None, steps: int | None = None,
        extra: Sequence[str] = (), timeout_s: float | None = 600.0) -> dict:
    """Runs `ctf-batch run` and returns its JSON summary with "returncode" and "stderr"."""
    argv = [str(binary("ctf-batch")), "run", "--scenario", str(scenario)]
    if table is not None:
        argv += ["--table", str(table)]
    for s in sets:
        argv += ["--set", s]
    if history is not None:
        argv += ["--history", str(history)]
    if nav_history is not None:
        argv += ["--nav-history", str(nav_history)]
    if history is not None or nav_history is not None:
        argv += ["--every", str(int(every))]
    if metrics_json is not None:
        argv += ["--metrics-json", str(metrics_json)]
    if steps is not None:
        argv += ["--steps", str(int(steps))]
    argv += list(extra)
    r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    summary = json.loads(lines[-1]) if lines else {}
    summary["returncode"] = r.returncode
    summary["stderr"] = r.stderr
    return summary


class HistoryLog:
    """A history (read_history) as a log-like object with `truth` and `state` dicts of
    arrays, as ctfsil.logio.LogData, so that ctfsil.report.histories, claims and metrics read
    a batch run as they read a SIL log. SRP forces are not in the history (zeros here)."""

    def __init__(self, h: dict) -> None:
        k = int(h["records"])
        self.every = int(h["every"])
        self.truth = {"t_s": h["t_s"], "tau": h["tau"], "x": h["X"], "thrust_N": h["thrust_N"],
                      "torque_Nm": h["torque_Nm"], "coulomb_N": h["coulomb_N"],
                      "q_C": h["q_C"], "srp1_N": np.zeros((k, 3)), "srp2_N": np.zeros((k, 3))}
        self.state = {"seq": np.arange(k) * self.every, "tau": h["tau"], "x": h["X"],
                      "resend": np.zeros(k, dtype=int)}
        self.mode = h["mode"]
        self.flags = h["flags"].astype(int)
