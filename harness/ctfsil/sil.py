"""One software-in-the-loop run: table, nodes in a private network namespace, log, arrays.

    res = run("harness/scenarios/paper.json", "runs/x", steps=1000)     # lockstep
    res = run(scn, out, speed=2000, steps=500)                          # paced
    res.sim_rc, res.fsw_rc, res.status, res.npz, res.log ...

Sequence (docs/sil.md):
1. `$CTF_BUILD/bin/ctf-gen --scenario S --out OUT/table.bin` (the flight parameter table);
2. inside a private network namespace (ctfsil.netns): a logger -> OUT/run.lcmlog (the
   harness's udp-logger by default, or lcm-logger), then
   `ctf-fsw run --table T --lcm-url URL [--speed N] [--slow-us N]`, a readiness wait, then
   `ctf-sim run --scenario S --lcm-url URL --progress [--speed N] [--steps K]
   [--timeout-ms M] [--retries R] [--truth-url TRUTH_URL]`; the run ends when ctf-sim
   ends; ctf-fsw is waited for (bounded), the logger stopped with SIGINT. With the
   udp-logger the truth goes on its own bus (netns.truth_bus_url, docs/sil.md §2.4), which
   the logger records beside the run's bus and the flight node never hears;
3. OUT/run.npz from the log (ctfsil.logio), OUT/run.json with the outcome.

Robustness options (docs/robustness.md):
- faults={...}: a fault-injection proxy (`ctf-faultproxy`) between the nodes: the plant
  publishes CTF_STATE, the proxy delivers CTF_STATE_FI to the flight software; the flight
  software publishes CTF_COMMAND, the proxy delivers CTF_COMMAND_FI to the plant. Keys:
  "seed", "reorder_max_ms", and per link "state" / "command" a dict of fractions "drop",
  "dup", "reorder", "corrupt", a "delay_ms" and a "cut" [first, last) message-index range.
- restart_fsw_at_step / restart_sim_at_step: SIGKILL the node when the plant reports that
  progress, restart it `restart_delay_s` later (the plant with --resume-log on the run log).
- realtime=PRIO: both nodes (and the fault proxy, in the data path) under SCHED_FIFO
  priority PRIO (`chrt -f PRIO`, needs root or
  CAP_SYS_NICE; RuntimeError if the system refuses it). The paced tests use it: a paced run
  measures the flight software's timing, and on a shared machine an ordinary-priority node
  waits behind every other runnable process for up to the scheduler's latency (tens of ms
  under a CPU hog, more than a period at 1000x); a SCHED_FIFO node preempts them at once
  (docs/sil.md §3.2). The logger stays at ordinary priority: it only records, and its
  receive buffer absorbs its delays (its losses are reported, check_log).
- valgrind=True: both nodes under valgrind memcheck (logs OUT/valgrind-{sim,fsw}.log; exit
  status 99 on an error or a definite leak; tests/valgrind/lcm.supp suppresses one leak
  inside LCM/GLib).

Exit statuses: ctf-sim 0 normal end, 2 bad input, 3 lost commands after the re-sends, 4
divergence guard, 5 internal; ctf-fsw 0 after END_OF_RUN.

Binaries: $CTF_BUILD/bin (env CTF_BUILD, default "build"; a relative folder is looked up
from the current directory, then from the repository root).
"""

from __future__ import annotations

import json
import os
import re
import secrets
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import logio
from .netns import NetnsError, Proc, RunOutcome, run_processes
from .paths import REPO, binary, build_dir

SIM_EXIT = {0: "normal end", 2: "bad input", 3: "lost commands after the re-sends",
            4: "divergence guard", 5: "internal error (LCM or model)"}

__all__ = ["RunResult", "run", "build_dir", "binary", "make_table", "SIM_EXIT", "NetnsError",
           "parse_sim_stderr", "parse_fsw_stderr", "check_log", "LogIncomplete",
           "require_complete_log", "realtime_prefix", "cpu_prefix"]



def make_table(scenario: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Runs the ground tool; raises RuntimeError with its message on failure."""
    argv = [str(binary("ctf-gen")), "--scenario", str(scenario), "--out", str(out)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"ctf-gen failed with status {r.returncode}: "
                           f"{(r.stderr or r.stdout).strip()}")
    return Path(out)


@dataclass
class RunResult:
    out_dir: str
    scenario: str
    table: str
    log: str
    npz: str | None
    mode: str  # "lockstep" or "paced"
    speed: float | None
    steps_requested: int | None
    sim_rc: int | None
    fsw_rc: int | None
    status: str  # "ok", "guard", "lost", "bad-input", "internal", "timeout", "error"
    message: str  # one line: what happened
    wall_s: float
    isolated: bool
    lcm_url: str
    links: list[str]
    guard: dict | None = None  # {"step": k, "t_days": t, "reason": ...} when a guard tripped
    lost: dict | None = None  # {"seq": k, "resends": n, "line": ...} when commands were lost
    sim_summary: dict | None = None  # from the plant's last stderr line
    fsw_summary: dict | None = None  # from the flight software's last stderr line
    sim_stderr_tail: list[str] = field(default_factory=list)
    fsw_stderr_tail: list[str] = field(default_factory=list)
    logger_stderr_tail: list[str] = field(default_factory=list)
    killed: list[str] = field(default_factory=list)  # processes the supervisor had to end
    sim_args: list[str] = field(default_factory=list)
    fsw_args: list[str] = field(default_factory=list)
    counts: dict | None = None  # messages per channel in the log
    error: str | None = None
    pids: dict = field(default_factory=dict)  # process name -> PID (all ended by now)
    udp: dict = field(default_factory=dict)  # the namespace's UDP counters over the run
    log_check: dict | None = None  # completeness of the log (check_log)
    faults: dict | None = None  # the proxy's counts per channel (parse_proxy_stderr)
    restarted: list[str] = field(default_factory=list)  # processes restarted mid-run
    realtime: int | None = None  # SCHED_FIFO priority of both nodes (None: ordinary)
    run_id: int | None = None  # the run's identity, given to both nodes (docs/sil.md §2.3)
    other_run: dict | None = None  # messages of other runs in the log, per channel (ignored)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def save(self, path: str | os.PathLike | None = None) -> Path:
        p = Path(path) if path is not None else Path(self.out_dir) / "run.json"
        p.write_text(json.dumps(asdict(self), indent=1, default=str))
        return p

    @classmethod
    def load(cls, path: str | os.PathLike) -> "RunResult":
        p = Path(path)
        if p.is_dir():
            p = p / "run.json"
        d = json.loads(p.read_text())
        known = {f for f in cls.__dataclass_fields__}  # type: ignore[attr-defined]
        return cls(**{k: v for k, v in d.items() if k in known})


_GUARD_RE = re.compile(r"ctf-sim: stopped at the divergence guard at step (\d+) "
                       r"\(t = ([0-9.eE+-]+) days\): (.*)$")
_LOST_RE = re.compile(r"ctf-sim: no command for state seq (\d+) after (\d+) re-sends(.*)$")
_SUMMARY_RE = re.compile(r"ctf-sim: (\d+) steps, ([0-9.]+) s wall, (\d+) re-sends, (\d+) commands "
                         r"received, (\d+) undecodable(?:, (\d+) of another run)?")


def parse_sim_stderr(lines: Sequence[str]) -> dict:
    """Guard, lost-command and summary information from the plant's stderr lines."""
    out: dict = {"guard": None, "lost": None, "summary": None}
    for line in lines:
        line = line.strip()
        m = _GUARD_RE.search(line)
        if m:
            out["guard"] = {"step": int(m.group(1)), "t_days": float(m.group(2)),
                            "reason": m.group(3)}
        m = _LOST_RE.search(line)
        if m:
            out["lost"] = {"seq": int(m.group(1)), "resends": int(m.group(2)), "line": line}
        m = _SUMMARY_RE.search(line)
        if m:
            out["summary"] = {"steps": int(m.group(1)), "wall_s": float(m.group(2)),
                              "resends": int(m.group(3)), "commands": int(m.group(4)),
                              "undecodable": int(m.group(5)),
                              "other_run": int(m.group(6) or 0)}
    return out


_FSW_SUMMARY_RE = re.compile(r"ctf-fsw: (\d+) steps, (\d+) duplicates answered, (\d+) rejected, "
                             r"(\d+) overruns, (\d+) deadline slips, (\d+) stale inputs"
                             r"(?:.*?, (\d+) of another run, (\d+) run switches)?")


def parse_fsw_stderr(lines: Sequence[str]) -> dict | None:
    """The flight software's own counts from its last stderr line (ctf_fsw_node.c): steps
    (= commands published, one per step), duplicates answered (commands re-published from
    the cache), overruns, deadline slips, stale inputs. None without that line."""
    out = None
    for line in lines:
        m = _FSW_SUMMARY_RE.search(line.strip())
        if m:
            out = dict(zip(("steps", "duplicates", "rejected", "overruns", "deadline_slips",
                            "stale_inputs", "other_run", "run_switches"),
                           (int(g or 0) for g in m.groups())))
    return out


def realtime_prefix(prio: int | None) -> list[str]:
    """`chrt -f PRIO` (SCHED_FIFO) if prio is given; RuntimeError if the system refuses it."""
    if prio is None:
        return []
    argv = ["chrt", "-f", str(int(prio))]
    r = subprocess.run(argv + ["true"], capture_output=True, text=True, timeout=10)
    if r.returncode != 0:
        raise RuntimeError(f"realtime={prio}: SCHED_FIFO refused ({r.stderr.strip()}); the paced "
                           f"timing tests need root or CAP_SYS_NICE")
    return argv


def cpu_prefix(cpus: str | None) -> list[str]:
    """`taskset -c CPUS` if cpus (a CPU list such as "1" or "0,1") is given; ValueError if it
    names no CPU this process may use."""
    if cpus is None:
        return []
    want: set[int] = set()
    try:
        for part in str(cpus).split(","):
            lo, _, hi = part.partition("-")
            want.update(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise ValueError(f"cpus={cpus!r}: expected a CPU list such as '1' or '0,2-3'") from None
    allowed = os.sched_getaffinity(0)
    if not want or not want <= allowed:
        raise ValueError(f"cpus={cpus!r}: CPUs {sorted(want - allowed) or '(none)'} are not "
                         f"among this process's {sorted(allowed)}")
    return ["taskset", "-c", str(cpus)]


def _read_lines(path: str | None) -> list[str]:
    if not path:
        return []
    try:
        return Path(path).read_text(errors="replace").splitlines()
    except OSError:
        return []


def run(scenario: str | os.PathLike, out_dir: str | os.PathLike, *,
        speed: float | None = None,
        lcm_url: str | None = None,
        steps: int | None = None,
        timeout_ms: int | None = None,
        retries: int | None = None,
        slow_us: int | None = None,
        sim_args: Sequence[str] = (),
        fsw_args: Sequence[str] = (),
        progress: Callable[[int, int], None] | None = None,
        timeout_s: float | None = None,
        fsw_ready_s: float = 1.0,
        kill_fsw_at_step: int | None = None,
        echo_stderr: bool = False,
        table: str | os.PathLike | None = None,
        write_npz: bool = True,
        logger: str = "udp",
        faults: dict | None = None,
        restart_fsw_at_step: int | None = None,
        restart_sim_at_step: int | None = None,
        restart_delay_s: float = 0.5,
        valgrind: bool = False,
        realtime: int | None = None,
        cpus: str | None = None,
        truth_bus: bool = True,
        env: dict | None = None,
        fsw: str = "host",
        run_id: int | None = None,
        lock_fsw: bool = True,
        extra: Sequence[Proc] = ()) -> RunResult:
    """One SIL run of `scenario` into `out_dir` (see the module docstring).

    speed: None -> lockstep, N -> paced at N simulated seconds per wall second.
    lcm_url: None -> private namespace with the isolated URL (NetnsError if impossible);
      given -> used as is (in the namespace if possible, else in the current one).
    steps: control steps (None: the scenario's). timeout_ms, retries: the plant's lockstep
      re-send policy. slow_us: the flight software spends this much extra per step (tests).
    sim_args, fsw_args: further options for the nodes.
    progress: callback (k, n) from the plant's progress lines.
    timeout_s: wall-clock bound on the plant (None: unbounded).
    fsw_ready_s: how long to wait after starting ctf-fsw before starting ctf-sim (ended early
      by the first CTF_HEALTH message of the flight software).
    kill_fsw_at_step: fault injection: SIGKILL ctf-fsw when the plant reports progress >= k.
    table: an existing parameter table (skip ctf-gen).
    logger: "udp" (the harness's socket logger, default) or "lcm-logger" (ctfsil.netns).
    cpus: both nodes (and the fault proxy) on these CPUs (`taskset -c`, cpu_prefix): a
      lockstep loop is serial, and its two nodes on one CPU hand each message over by a
      context switch instead of a cross-CPU wake-up (docs/sil.md §3.1; make bench compares
      the loop with the raw round trip placed the same way, docs/performance.md §2).
    truth_bus: the truth on its own bus (docs/sil.md §2.4) when the logger can record it (the
      udp logger on an udpm URL); False: on the run's bus.
    faults, restart_*, valgrind, realtime: see the module docstring. env: extra environment of the
    flight software (e.g. LD_PRELOAD of a test build).
    fsw: "host" (`ctf-fsw run`) or "pil" (`ctf-pil run`: the same node with the updates on the
      Cortex-M7 target in QEMU, docs/pil.md; the readiness wait covers the emulator's boot).
    run_id: the run's identity (docs/sil.md §2.3), given to both nodes with --run-id (None: a
      random one); the log is read keeping only this run's messages (the others are counted
      in RunResult.other_run). lock_fsw=False: the flight node is not given it and locks onto
      the first run it hears (tests of that fallback).
    extra: further processes started in the namespace before the nodes (e.g. a test's log
      player of another run).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenario = Path(scenario).resolve()
    t0 = time.monotonic()
    table_p = Path(table).resolve() if table is not None else make_table(scenario,
                                                                         out / "table.bin")
    log_p = out / "run.lcmlog"
    if run_id is None:
        run_id = secrets.randbits(63) or 1
    sim_bin, fsw_bin = str(binary("ctf-sim")), str(binary("ctf-fsw"))
    fsw_argv = [fsw_bin, "run", "--table", str(table_p), "--lcm-url", "{LCM_URL}"]
    if fsw == "pil":
        fsw_argv = [str(binary("ctf-pil")), "run", "--image",
                    str(build_dir() / "arm" / "ctf-fsw-cm7.elf")] + fsw_argv[2:]
        fsw_ready_s = max(fsw_ready_s, 3.0)
    elif fsw != "host":
        raise ValueError(f"fsw: expected 'host' or 'pil', got {fsw!r}")
    sim_argv = [sim_bin, "run", "--scenario", str(scenario), "--lcm-url", "{LCM_URL}",
                "--progress"]
    if speed is not None:
        fsw_argv += ["--speed", f"{speed:.17g}"]
        sim_argv += ["--speed", f"{speed:.17g}"]
    if slow_us is not None:
        fsw_argv += ["--slow-us", str(int(slow_us))]
    if steps is not None:
        sim_argv += ["--steps", str(int(steps))]
    if timeout_ms is not None:
        sim_argv += ["--timeout-ms", str(int(timeout_ms))]
    if retries is not None:
        sim_argv += ["--retries", str(int(retries))]
    if truth_bus and logger == "udp" and (lcm_url is None or lcm_url.startswith("udpm://")):
        # truth on its own bus, which the udp logger records and the flight node never hears
        # (docs/sil.md §2.4); lcm-logger records one bus, so with it truth stays on the run's
        sim_argv += ["--truth-url", "{TRUTH_URL}"]
    fsw_argv += (["--run-id", str(run_id)] if lock_fsw else []) + list(fsw_args)
    sim_argv += ["--run-id", str(run_id)] + list(sim_args)
    procs: list[Proc] = list(extra)
    rt = cpu_prefix(cpus) + realtime_prefix(realtime)
    if faults is not None:  # in the data path: at the nodes' priority
        procs.append(Proc("faultproxy", rt + fault_proxy_argv(faults), ready={"delay_s": 0.3},
                          grace_s=0.5))
        fsw_argv += ["--state-chan", "CTF_STATE_FI"]
        sim_argv += ["--command-chan", "CTF_COMMAND_FI"]
    if valgrind:
        vg = ["valgrind", "--tool=memcheck", "--leak-check=full", "--show-leak-kinds=definite",
              "--errors-for-leak-kinds=definite", "--error-exitcode=99", "--track-origins=yes",
              f"--suppressions={REPO / 'tests' / 'valgrind' / 'lcm.supp'}"]
        fsw_argv = vg + [f"--log-file={out / 'valgrind-fsw.log'}"] + fsw_argv
        sim_argv = vg + [f"--log-file={out / 'valgrind-sim.log'}"] + sim_argv
    fsw_argv, sim_argv = rt + fsw_argv, rt + sim_argv
    fsw = Proc("fsw", fsw_argv, ready={"channel": "CTF_HEALTH", "timeout_s": fsw_ready_s},
               grace_s=15.0, env=dict(env or {}))
    if kill_fsw_at_step is not None:
        fsw.kill_at_progress = int(kill_fsw_at_step)
    if restart_fsw_at_step is not None:
        fsw.kill_at_progress = int(restart_fsw_at_step)
        fsw.restart_argv = list(fsw_argv)
        fsw.restart_delay_s = restart_delay_s
    sim = Proc("sim", sim_argv, main=True)
    if restart_sim_at_step is not None:
        sim.kill_at_progress = int(restart_sim_at_step)
        sim.restart_argv = list(sim_argv) + ["--resume-log", str(log_p.resolve())]
        sim.restart_delay_s = restart_delay_s
    procs += [fsw, sim]
    outcome: RunOutcome = run_processes(procs, out, log_path=log_p, lcm_url=lcm_url,
                                        timeout_s=timeout_s, progress=progress,
                                        echo_stderr=echo_stderr, logger=logger)
    res = _result(outcome, out, scenario, table_p, log_p, speed, steps, sim_argv, fsw_argv,
                  time.monotonic() - t0)
    res.realtime = realtime
    res.run_id = run_id
    if write_npz and log_p.exists():
        try:
            log = logio.read_log(log_p, run_id=run_id)
            res.other_run = dict(log.other_run)
            logio.save_npz(log, out / "run.npz")
            res.npz = str(out / "run.npz")
            res.counts = log.counts()
            res.log_check = check_log(log, res)
        except Exception as e:  # noqa: BLE001 - a broken log is reported, not fatal
            res.error = (res.error + "; " if res.error else "") + f"log not readable: {e}"
    res.save()
    return res


FI_CHANNELS = {"state": ("CTF_STATE", "CTF_STATE_FI"),
               "command": ("CTF_COMMAND", "CTF_COMMAND_FI")}


def fault_proxy_argv(faults: dict) -> list[str]:
    """The ctf-faultproxy command line for a faults dict (see the module docstring)."""
    unknown = set(faults) - {"seed", "reorder_max_ms", *FI_CHANNELS}
    if unknown:
        raise ValueError(f"faults: unknown keys {sorted(unknown)}")
    argv = [str(binary("ctf-faultproxy")), "--lcm-url", "{LCM_URL}",
            "--seed", str(int(faults.get("seed", 1)))]
    if "reorder_max_ms" in faults:
        argv += ["--reorder-max-ms", f"{float(faults['reorder_max_ms']):g}"]
    for link, (cin, cout) in FI_CHANNELS.items():
        f = dict(faults.get(link) or {})
        bad = set(f) - {"drop", "dup", "reorder", "corrupt", "delay_ms", "cut"}
        if bad:
            raise ValueError(f"faults[{link!r}]: unknown keys {sorted(bad)}")
        cut = f.get("cut") or (-1, -1)
        argv += ["--chan", cin, cout] + [f"{float(f.get(k, 0.0)):.17g}" for k in
                                         ("drop", "dup", "reorder", "delay_ms", "corrupt")]
        argv += [str(int(cut[0])), str(int(cut[1]))]
    return argv


_PROXY_RE = re.compile(r"ctf-faultproxy: (\w+)->(\w+) (.*)$")


def parse_proxy_stderr(lines: Sequence[str]) -> dict:
    """{input channel: {"in": n, "out": n, "cut": n, "dropped": n, ...}} from the proxy."""
    out: dict = {}
    for line in lines:
        m = _PROXY_RE.search(line.strip())
        if m:
            toks = m.group(3).split()
            out[m.group(1)] = {toks[i]: int(toks[i + 1]) for i in range(0, len(toks) - 1, 2)}
    return out


class LogIncomplete(AssertionError):
    """The logger lost messages: a test that needs the complete log cannot judge the run."""


_UDP_LOGGER_RE = re.compile(r"udp-logger: (\d+) messages, (\d+) sequence gaps")


def check_log(log: logio.LogData, res: "RunResult | None" = None) -> dict:
    """Whether the log holds every message the nodes say they sent. The logger listens on
    UDP like the nodes; a datagram dropped there (a busy logger) loses a message from the
    log but not from the run, so the log is checked against the nodes' own counts:
    - truth seqs 0..K-1 and the first transmission of every state 0..K (K = the plant's
      step count from its summary line, or the largest truth seq + 1);
    - commands: the flight software's own count (its summary line: one command per step
      plus one per duplicate answered) against the CTF_COMMAND messages in the log; without
      that line (a killed node), in lockstep mode, a command for each state 0..K-1;
    - the udp-logger's sequence gaps (LCM's per-sender sequence numbers) as a cross-check.
    `lost` is the number of messages missing from the log by these counts."""
    tr = np.asarray(log.truth.get("seq", []))
    st = np.asarray(log.state.get("seq", []))
    cm = np.asarray(log.command.get("state_seq", []))
    K = None
    if res is not None and res.sim_summary:
        K = int(res.sim_summary["steps"])
    if K is None:
        K = int(tr.max()) + 1 if tr.size else 0
    miss_truth = int(K - np.unique(tr[(tr >= 0) & (tr < K)]).size)
    miss_state = int(K + 1 - np.unique(st[(st >= 0) & (st <= K)]).size) if st.size else K + 1
    lockstep = res is None or res.mode == "lockstep"
    fsw = getattr(res, "fsw_summary", None) if res is not None else None
    restarted = bool(getattr(res, "restarted", None)) if res is not None else False
    if fsw is not None and not restarted:
        miss_cmd: int | None = max(0, int(fsw["steps"] + fsw["duplicates"] - cm.size))
    elif lockstep:
        miss_cmd = int(K - np.unique(cm[(cm >= 0) & (cm < K)]).size)
    else:
        miss_cmd = None
    gaps = None
    for line in (getattr(res, "logger_stderr_tail", None) or []) if res is not None else []:
        m = _UDP_LOGGER_RE.search(line)
        if m:
            gaps = int(m.group(2))
    lost = miss_truth + miss_state + (miss_cmd or 0)
    complete = lost == 0
    return {"steps": K, "missing_truth": miss_truth, "missing_states": miss_state,
            "missing_commands": miss_cmd, "logger_sequence_gaps": gaps, "lost": int(lost),
            "complete": bool(complete)}


def require_complete_log(res: "RunResult", log: logio.LogData | None = None) -> dict:
    """check_log of a run; raises LogIncomplete "logger lost N messages (...)" if the log
    misses any message the nodes sent, so that a test needing the whole log reports the
    logger's loss as such and not as a wrong result."""
    if log is None:
        if not res.npz:
            raise LogIncomplete(f"no log was read ({res.error or 'no npz'})")
        log = logio.load_npz(res.npz)
    c = check_log(log, res)
    if not c["complete"]:
        raise LogIncomplete(
            f"logger lost {c['lost']} messages (truth {c['missing_truth']}, states "
            f"{c['missing_states']}, commands {c['missing_commands']}; logger sequence gaps "
            f"{c['logger_sequence_gaps']}): the log cannot judge this run "
            f"(logger: {' '.join(getattr(res, 'logger_stderr_tail', None) or [])[-200:]})")
    return c


def _result(o: RunOutcome, out: Path, scenario: Path, table: Path, log: Path,
            speed: float | None, steps: int | None, sim_argv: list[str], fsw_argv: list[str],
            wall: float) -> RunResult:
    restarted = [n[:-2] for n in o.procs if n.endswith(".2")]
    sim = o.procs.get("sim.2") or o.procs.get("sim")  # after a restart: the new process
    fsw = o.procs.get("fsw.2") or o.procs.get("fsw")
    sim_lines = _read_lines(sim.stderr_path if sim else None)
    px = o.procs.get("faultproxy")
    faults = parse_proxy_stderr(_read_lines(px.stderr_path)) if px else None
    info = parse_sim_stderr(sim_lines)
    sim_rc = sim.rc if sim else None
    fsw_rc = fsw.rc if fsw else None
    if o.timed_out:
        status, msg = "timeout", o.error or "timeout"
    elif not o.ok and sim_rc is None:
        status, msg = "error", o.error or "the run did not complete"
    elif sim_rc == 0:
        status, msg = "ok", "normal end"
    elif sim_rc == 4:
        g = info["guard"]
        status = "guard"
        msg = (f"divergence guard at step {g['step']} (t = {g['t_days']:.6g} days): {g['reason']}"
               if g else "divergence guard (no guard line on the plant's stderr)")
    elif sim_rc == 3:
        status = "lost"
        msg = info["lost"]["line"] if info["lost"] else "lost commands (exit 3)"
    elif sim_rc == 2:
        status, msg = "bad-input", (sim_lines[0] if sim_lines else "bad input")
    else:
        status = "internal"
        msg = f"ctf-sim exit status {sim_rc}: " + (sim_lines[-1] if sim_lines else "")
    if status == "ok" and fsw_rc not in (0, None):
        msg += f"; but ctf-fsw exited with status {fsw_rc}"
    killed = [p.name for p in o.procs.values() if p.killed]
    logger_tail = o.logger.stderr_tail if o.logger else []
    return RunResult(
        out_dir=str(out), scenario=str(scenario), table=str(table), log=str(log), npz=None,
        mode="lockstep" if speed is None else "paced", speed=speed, steps_requested=steps,
        sim_rc=sim_rc, fsw_rc=fsw_rc, status=status, message=msg, wall_s=wall,
        isolated=o.isolated, lcm_url=o.lcm_url, links=o.links, guard=info["guard"],
        lost=info["lost"], sim_summary=info["summary"],
        fsw_summary=parse_fsw_stderr(_read_lines(fsw.stderr_path if fsw else None)),
        sim_stderr_tail=sim.stderr_tail if sim else [],
        fsw_stderr_tail=fsw.stderr_tail if fsw else [], killed=killed,
        logger_stderr_tail=logger_tail,
        sim_args=sim_argv, fsw_args=fsw_argv, error=o.error,
        pids={**{p.name: p.pid for p in o.procs.values()},
              **({"lcm-logger": o.logger.pid} if o.logger else {})},
        udp=o.udp, faults=faults, restarted=restarted)
