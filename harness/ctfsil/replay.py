"""Replay a recorded run through the current flight software (docs/tools.md §4).

    python -m ctfsil replay RUN_DIR [--table T]

The run's recorded state stream (RUN_DIR/run.lcmlog, channel CTF_STATE) is fed, step by step,
through the flight software's one entry point `ctf_app_update` (fsw/core/ctf_app.h) by
`ctf-fsw eval --full-input` (every field of ctf_app_input_t on a line: seq, has_state, resync,
measured, tau, X and the measurements), and every command it gives is compared with the
recorded command_t of the same step: U, thrust, torques, Coulomb force, charges, flags,
mode, reason and status, bit for bit (the wall-clock compute_ns and the CRC are not outputs
of the step).

The steps are the flight software's own: one per distinct recorded command (its `seq`; a
re-send answered from the node's cache repeats a command and is not a step). Step i answers
the state whose seq is the command's `state_seq`; a step whose state_seq is that of the step
before had no new state (the paced node's stale step, has_state = 0, docs/sil.md §3.2). The
input of a step is the recorded state message of that seq, as the node builds it
(fsw/app/ctf_fsw_node.c): resync = the message's FLAG_RESYNC, measured = its FLAG_MEASURED,
meas = its valid / od / range / angles fields when measured (zero otherwise; valid masked to
the three groups; docs/navigation.md §2).

Exit status: 0 when every command and mode is identical; 1 with the first differing step and
field; 2 on bad input (no run folder, no log, no table, a log without commands, a log that
misses a command or the state a command answers, a run whose flight software was restarted).

The table is the run's (RUN_DIR/table.bin) unless --table names another: e.g. one made by
ctf-gen from a changed scenario, to see which step a change of weights first alters. The
run's --hold-steps and --recover-steps (run.json fsw_args) are passed on.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import logio
from .paths import binary

EXIT_IDENTICAL = 0
EXIT_DIFFERENT = 1
EXIT_BAD_INPUT = 2

# state_t flag bits (lcm_types/state_t.lcm)
FLAG_END_OF_RUN = 1
FLAG_RESYNC = 2
FLAG_MEASURED = 4

# The outputs of one step in the order they are compared (and the order of a line of
# `ctf-fsw eval --full-input`): (command_t field, components).
COMPARED: tuple[tuple[str, int], ...] = (
    ("u", 6), ("thrust_N", 3), ("torque_Nm", 2), ("coulomb_N", 1), ("q_C", 2),
    ("flags", 1), ("mode", 1), ("reason", 1), ("status", 1))
INTEGER_FIELDS = ("flags", "mode", "reason", "status")
NOUT = sum(n for _f, n in COMPARED)  # 18 numbers per output line

# The input line of `ctf-fsw eval --full-input` (fsw/app/ctf_fsw_main.c): name, components,
# printf format.
INPUT_COLUMNS: tuple[tuple[str, int, str], ...] = (
    ("seq", 1, "%d"), ("has_state", 1, "%d"), ("resync", 1, "%d"), ("measured", 1, "%d"),
    ("tau", 1, "%.17g"), ("x", 12, "%.17g"), ("valid", 1, "%d"), ("od_tau", 1, "%.17g"),
    ("od", 6, "%.17g"), ("range_tau", 1, "%.17g"), ("range_eps", 1, "%.17g"),
    ("angles_tau", 1, "%.17g"), ("angles", 2, "%.17g"))
NIN = sum(n for _f, n, _fmt in INPUT_COLUMNS)  # 30
MEAS_COLUMNS = ("od_tau", "od", "range_tau", "range_eps", "angles_tau", "angles")
VALID_OD, VALID_RANGE, VALID_ANGLES = 1, 2, 4  # state_t VALID_* (lcm_types/state_t.lcm)
VALID_ALL = VALID_OD | VALID_RANGE | VALID_ANGLES

__all__ = ["ReplayError", "Difference", "ReplayResult", "steps_from_log", "input_lines",
           "run_eval", "first_difference", "replay", "add_arguments", "main"]


class ReplayError(ValueError):
    """Bad input: the run cannot be replayed (exit status 2)."""


@dataclass
class Difference:
    step: int  # index of the step (0 = the first command)
    command_seq: int
    state_seq: int
    tau: float
    field: str  # e.g. "thrust_N[1]", "mode"
    recorded: float | int
    replayed: float | int
    steps_differing: int  # how many steps differ in any field

    def __str__(self) -> str:
        return (f"first difference at step {self.step} (command seq {self.command_seq}, state "
                f"seq {self.state_seq}, tau {self.tau:.17g}): {self.field}: recorded "
                f"{self.recorded!r}, replayed {self.replayed!r} ({self.steps_differing} "
                f"steps differ)")


@dataclass
class ReplayResult:
    steps: int
    table: str
    difference: Difference | None

    @property
    def identical(self) -> bool:
        return self.difference is None


def _field_names() -> list[str]:
    return [f if n == 1 else f"{f}[{j}]" for f, n in COMPARED for j in range(n)]


def steps_from_log(log: logio.LogData) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(inputs, recorded): per step of the flight software, the input columns of
    INPUT_COLUMNS and the recorded command_t fields (the module docstring says how the steps
    and their inputs follow from the log). ReplayError when the log cannot give them."""
    cm, st = log.command, log.state
    if not len(cm.get("seq", [])):
        raise ReplayError("the log has no CTF_COMMAND message: nothing to replay")
    # one step per distinct command seq (re-sends answered from the cache repeat it)
    _, first = np.unique(cm["seq"], return_index=True)
    first = np.sort(first)
    rec = {k: np.asarray(v)[first] for k, v in cm.items()}
    seqs = rec["seq"]
    if np.any(np.diff(seqs) != 1):
        i = int(np.flatnonzero(np.diff(seqs) != 1)[0])
        raise ReplayError(f"the log's commands are not one per step: command seq {int(seqs[i])}"
                          f" is followed by {int(seqs[i + 1])} (a logger loss or a restarted "
                          f"flight software; docs/sil.md §2.2)")
    # the state of each seq (END_OF_RUN excluded; re-sends carry the same contents)
    keep = (np.asarray(st["flags"]) & FLAG_END_OF_RUN) == 0
    sseq = np.asarray(st["seq"])[keep]
    sidx = np.flatnonzero(keep)
    useq, ufirst = np.unique(sseq, return_index=True)
    resync_seqs = np.unique(sseq[(np.asarray(st["flags"])[keep] & FLAG_RESYNC) != 0])
    want = rec["state_seq"]
    pos = np.searchsorted(useq, want)
    pos_c = np.minimum(pos, max(len(useq) - 1, 0))
    found = (pos < len(useq)) & (useq[pos_c] == want) if len(useq) else np.zeros(len(want), bool)
    if not np.all(found):
        i = int(np.flatnonzero(~found)[0])
        raise ReplayError(f"the log lacks state seq {int(want[i])}, which command seq "
                          f"{int(seqs[i])} answers (a logger loss; docs/sil.md §2.2)")
    row = sidx[ufirst[pos_c]]
    has_state = np.ones(len(want), dtype=np.int64)
    has_state[1:] = (want[1:] != want[:-1]).astype(np.int64)
    flags = np.asarray(st["flags"])[row].astype(np.int64)
    inputs: dict[str, np.ndarray] = {
        "seq": np.asarray(st["seq"])[row].astype(np.int64),
        "has_state": has_state,
        "resync": has_state * np.isin(want, resync_seqs).astype(np.int64),
        "measured": ((flags & FLAG_MEASURED) != 0).astype(np.int64),
    }
    for name, _n, _fmt in INPUT_COLUMNS[4:]:
        inputs[name] = np.asarray(st[name])[row]
    # as the node decodes a state: the measurement fields only with FLAG_MEASURED (else
    # zero), the valid bits masked to the groups there are (ctf_meas.h CTF_MEAS_VALID_ALL)
    meas = inputs["measured"] != 0
    for name in MEAS_COLUMNS:
        a = np.asarray(inputs[name])
        inputs[name] = np.where(meas.reshape((-1,) + (1,) * (a.ndim - 1)), a, np.zeros_like(a))
    inputs["valid"] = (np.asarray(inputs["valid"]).astype(np.int64) & VALID_ALL) * meas
    return inputs, rec


def input_lines(inputs: dict[str, np.ndarray]) -> np.ndarray:
    """The inputs as one structured row per step, in the column order of a --full-input
    line (so that np.savetxt writes the lines)."""
    n = len(inputs["seq"])
    cols: list[tuple[str, np.ndarray]] = []
    for name, k, fmt in INPUT_COLUMNS:
        a = np.asarray(inputs[name]).reshape(n, k)
        typ = np.int64 if fmt == "%d" else np.float64
        cols += [(f"{name}{j}", a[:, j].astype(typ)) for j in range(k)]
    rows = np.zeros(n, dtype=[(c, a.dtype) for c, a in cols])
    for c, a in cols:
        rows[c] = a
    return rows


def run_eval(table: str | Path, inputs: dict[str, np.ndarray],
             eval_args: list[str] | None = None) -> np.ndarray:
    """The flight software's outputs (steps x NOUT, float64; the integers exact) for the
    inputs, from `ctf-fsw eval --full-input` (one process: the steps are one stream). The
    output is read in blocks of lines, so that a 54-day run does not hold its text at once."""
    fmt = " ".join(f for _name, k, f in INPUT_COLUMNS for _j in range(k))
    argv = [str(binary("ctf-fsw")), "eval", "--table", str(table), "--full-input",
            *(eval_args or [])]
    n = len(inputs["seq"])
    out = np.empty((n, NOUT))
    got = 0
    with tempfile.TemporaryFile("w+") as fin, tempfile.TemporaryFile("w+") as ferr:
        np.savetxt(fin, input_lines(inputs), fmt=fmt)
        fin.seek(0)
        with subprocess.Popen(argv, stdin=fin, stdout=subprocess.PIPE, stderr=ferr,
                              text=True) as p:
            assert p.stdout is not None
            while True:
                block = p.stdout.readlines(1 << 22)
                if not block:
                    break
                vals = np.array(" ".join(block).split(), dtype=np.float64)
                rows = len(block)
                if vals.size != rows * NOUT or got + rows > n:
                    p.kill()
                    raise ReplayError(f"ctf-fsw eval: output line {got + 1}..: expected "
                                      f"{NOUT} numbers a line for {n} steps")
                out[got:got + rows] = vals.reshape(rows, NOUT)
                got += rows
            rc = p.wait()
        ferr.seek(0)
        err = ferr.read().strip()
    if rc != 0:
        raise ReplayError(f"ctf-fsw eval failed with status {rc}: {err}")
    if got != n:
        raise ReplayError(f"ctf-fsw eval gave {got} lines for {n} steps")
    return out


def _recorded_matrix(rec: dict[str, np.ndarray]) -> np.ndarray:
    n = len(rec["seq"])
    return np.hstack([np.asarray(rec[f], dtype=np.float64).reshape(n, k) for f, k in COMPARED])


def first_difference(rec: dict[str, np.ndarray], out: np.ndarray) -> Difference | None:
    """The first step and field (in COMPARED order) where the replayed outputs differ from
    the recorded commands, bit for bit (a -0.0 against 0.0 is a difference; %.17g carries
    the sign and every bit of a double); None when identical."""
    R = _recorded_matrix(rec)
    neq = R.view(np.int64) != out.view(np.int64)
    bad = np.flatnonzero(neq.any(axis=1))
    if not bad.size:
        return None
    i = int(bad[0])
    j = int(np.flatnonzero(neq[i])[0])
    name = _field_names()[j]
    base = name.split("[")[0]

    def val(v: float) -> float | int:
        return int(v) if base in INTEGER_FIELDS else float(v)

    return Difference(step=i, command_seq=int(rec["seq"][i]), state_seq=int(rec["state_seq"][i]),
                      tau=float(rec["tau"][i]), field=name, recorded=val(R[i, j]),
                      replayed=val(out[i, j]), steps_differing=int(bad.size))


def _run_json(run_dir: Path) -> dict:
    p = run_dir / "run.json"
    if not p.is_file():
        return {}
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise ReplayError(f"{p}: not readable: {e}") from None


def _eval_args(meta: dict) -> list[str]:
    """The run's --hold-steps / --recover-steps (the mode logic's configuration)."""
    args = [str(a) for a in meta.get("fsw_args") or []]
    out: list[str] = []
    for opt in ("--hold-steps", "--recover-steps"):
        if opt in args and args.index(opt) + 1 < len(args):
            out += [opt, args[args.index(opt) + 1]]
    return out


def replay(run_dir: str | Path, table: str | Path | None = None) -> ReplayResult:
    """Replays RUN_DIR's recorded states through the flight software with `table` (default:
    the run's) and compares the commands. ReplayError on bad input."""
    d = Path(run_dir)
    if not d.is_dir():
        raise ReplayError(f"{d}: not a run folder")
    log_p = d / "run.lcmlog"
    if not log_p.is_file():
        raise ReplayError(f"{log_p}: no such log (a run folder of `python -m ctfsil run`)")
    meta = _run_json(d)
    if "fsw" in (meta.get("restarted") or []):
        raise ReplayError(f"{d}: the flight software was restarted during the run: its steps "
                          f"are two streams, which one replay cannot reproduce")
    if table is None:
        table = d / "table.bin"
        if not table.is_file() and meta.get("table"):
            table = Path(meta["table"])
    table = Path(table)
    if not table.is_file():
        raise ReplayError(f"{table}: no such table (give one with --table)")
    try:
        log = logio.read_log(log_p)
    except (OSError, ValueError, RuntimeError) as e:
        raise ReplayError(f"{log_p}: not readable: {e}") from None
    inputs, rec = steps_from_log(log)
    out = run_eval(table, inputs, _eval_args(meta))
    return ReplayResult(steps=len(rec["seq"]), table=str(table),
                        difference=first_difference(rec, out))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (run.lcmlog, table.bin)")
    ap.add_argument("--table", default=None,
                    help="parameter table to fly (default: the run's table.bin)")


def main(a: argparse.Namespace) -> int:
    try:
        res = replay(a.run_dir, a.table)
    except ReplayError as e:
        print(f"ctfsil replay: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if res.identical:
        print(f"replay: {res.steps} steps through ctf-fsw eval with {res.table}: every command "
              f"and mode identical to the recorded ones")
        return EXIT_IDENTICAL
    print(f"replay: {res.steps} steps through ctf-fsw eval with {res.table}: "
          f"{res.difference}")
    return EXIT_DIFFERENT
