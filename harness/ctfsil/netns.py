"""Run a set of processes inside a private network namespace made for the run (docs/sil.md).

LCM's default transport is UDP multicast; no SIL traffic may leave the machine or meet
another run. `run_processes` therefore re-executes a small supervisor inside a fresh network
namespace:

    unshare -n [-r] -- python -m ctfsil.netns supervise SPEC.json

(`-r`, a user namespace mapping the caller to root, is added when not running as root). The
supervisor, inside the namespace:

1. brings the loopback up and routes multicast over it
   (`ip link set lo up && ip route add 224.0.0.0/4 dev lo`) and records `ip -o link`
   (the isolation check: only `lo` exists);
2. starts the logger and waits until it really records: by default this module's
   `udp-logger` (a plain multicast socket with a 256 MB receive buffer, writing the LCM
   event-log format; ready when it has joined the group), or `lcm-logger --quiet --force
   --lcm-url URL LOG` (then the supervisor publishes probe messages on channel `SIL_PROBE`
   until the log file grows). lcm-logger (LCM 1.3.1) was seen to drop bursts of messages
   on a loaded 2-core machine, inside the library (no kernel drop counted); see
   `run_processes`;
3. starts the other processes in order, each in its own process group with
   PR_SET_PDEATHSIG = SIGKILL (a process never outlives the supervisor), each optionally
   followed by a readiness wait (a fixed delay, or the first message on a channel);
4. waits for the main process (bounded by the run's timeout), then for the others (bounded:
   `grace_s`, then SIGTERM, then SIGKILL), then stops the logger with SIGINT by PID so that it
   flushes;
5. writes one JSON object on stdout: the isolation check, exit codes, wall times, whether a
   process had to be killed, the last lines of each process's stderr.

Lines of the main process's stderr of the form `progress K N` are forwarded to the
supervisor's stderr, where `run_processes` turns them into a progress callback (see
`ProgressBar`). Every process's stdout and stderr also go to files in the run folder.

On any exception, SIGTERM, SIGINT or SIGHUP the supervisor kills every process group it
created (SIGTERM, then SIGKILL) and still reports. On the outer side, `run_processes` ends the
supervisor by its PID on an exception or Ctrl-C (and the children then die with it).

When the namespace cannot be made, `NetnsError` is raised, unless the caller gave an explicit
LCM URL: then the supervisor runs in the current namespace with that URL (the caller's
responsibility, docs/sil.md "Network isolation").

Also here: a pair of dummy LCM processes (`dummy-driver`, `dummy-echo`) that mimic the
lockstep exchange of the plant and the flight software with raw byte messages, to test the
runner without the C programs.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from .progress import ProgressBar

NETNS_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
PROBE_CHANNEL = "SIL_PROBE"
PROGRESS_RE = re.compile(r"^progress\s+(\d+)\s+(\d+)\s*$")
STDERR_TAIL_LINES = 20
PR_SET_PDEATHSIG = 1

__all__ = [
    "NETNS_LCM_URL",
    "NetnsError",
    "Proc",
    "ProcResult",
    "RunOutcome",
    "ProgressBar",
    "netns_available",
    "unshare_argv",
    "run_processes",
]


class NetnsError(RuntimeError):
    """The private network namespace cannot be made (and no explicit LCM URL was given)."""


@dataclass
class Proc:
    """One process of a run.

    argv: the command line; env: extra environment; ready: None, {"delay_s": S} (sleep after
    the start) or {"channel": C, "timeout_s": S} (wait for the first message on channel C, at
    most S seconds, then go on); main: the run ends when this process ends (exactly one of
    the processes is main; by default the last one); grace_s: after the main process ended,
    how long to wait for this one before SIGTERM. kill_at_progress: fault injection: the
    supervisor sends SIGKILL to this process (its group) as soon as the main process reports
    `progress K N` with K >= kill_at_progress. restart_argv: restart test: after that kill
    the supervisor starts this command line in its place (named NAME.2) once restart_delay_s
    has passed; a restarted main process is then the one the run waits for.
    """

    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    ready: dict | None = None
    main: bool = False
    grace_s: float = 10.0
    kill_at_progress: int | None = None  # fault injection: SIGKILL when main reports >= K
    restart_argv: list[str] | None = None  # restart after the kill with this command line
    restart_delay_s: float = 0.5


@dataclass
class ProcResult:
    name: str
    pid: int | None
    rc: int | None  # exit status; -N when ended by signal N
    killed: bool  # the supervisor had to end it (SIGTERM/SIGKILL, or SIGINT for the logger)
    fault_injected: bool  # ended on purpose by kill_at_progress
    start_s: float  # wall time from the supervisor's start
    end_s: float | None
    stderr_tail: list[str]
    stdout_path: str
    stderr_path: str


@dataclass
class RunOutcome:
    ok: bool  # the supervisor completed its sequence (exit codes may still be non-zero)
    isolated: bool  # ran inside a private namespace
    lcm_url: str
    links: list[str]  # `ip -o link` inside the namespace (names only)
    procs: dict[str, ProcResult]
    logger: ProcResult | None
    wall_s: float
    error: str | None
    timed_out: bool
    supervisor_rc: int | None = None
    supervisor_stderr: list[str] = field(default_factory=list)
    udp: dict[str, int] = field(default_factory=dict)  # namespace UDP counters over the run

    @property
    def udp_drops(self) -> int | None:
        """Datagrams the namespace dropped for want of receive buffer (RcvbufErrors)."""
        return self.udp.get("RcvbufErrors") if self.udp else None

    def rc(self, name: str) -> int | None:
        p = self.procs.get(name)
        return None if p is None else p.rc


# ---------------------------------------------------------------------------------------------
# outer side


def unshare_argv() -> list[str]:
    """`unshare -n` (plus `-r` when not root) and the separator."""
    argv = ["unshare", "-n"]
    if os.geteuid() != 0:
        argv.append("-r")
    return argv + ["--"]


_NETNS_OK: bool | None = None
_NETNS_WHY: str = ""


def netns_available() -> tuple[bool, str]:
    """Whether `unshare -n` works here (and the `ip` tool is there); (ok, reason)."""
    global _NETNS_OK, _NETNS_WHY
    if _NETNS_OK is not None:
        return _NETNS_OK, _NETNS_WHY
    if shutil.which("unshare") is None:
        _NETNS_OK, _NETNS_WHY = False, "the unshare program (util-linux) is not installed"
    elif shutil.which("ip") is None:
        _NETNS_OK, _NETNS_WHY = False, "the ip program (iproute2) is not installed"
    else:
        try:
            r = subprocess.run(unshare_argv() + ["ip", "link", "set", "lo", "up"],
                               capture_output=True, text=True, timeout=20)
            _NETNS_OK = r.returncode == 0
            _NETNS_WHY = "" if _NETNS_OK else (
                f"`{' '.join(unshare_argv())} ip link set lo up` failed with status "
                f"{r.returncode}: {r.stderr.strip()}")
        except (OSError, subprocess.TimeoutExpired) as e:
            _NETNS_OK, _NETNS_WHY = False, f"unshare failed: {e}"
    return _NETNS_OK, _NETNS_WHY


def _nice(n: int | None) -> list[str]:
    """`nice -n N` prefix (a negative N needs root or CAP_SYS_NICE; then it is skipped)."""
    if n is None or n == 0 or shutil.which("nice") is None:
        return []
    if n < 0 and os.geteuid() != 0:
        return []
    return ["nice", "-n", str(int(n))]


def _logger_spec(kind: str, url: str, log: Path, run_dir: Path, logger_bin: str,
                 recv_buf: int | None, nice: int | None) -> dict:
    if kind == "udp":
        ready = run_dir / ".logger-ready"
        return {"argv": _nice(nice) + [sys.executable, "-m", "ctfsil.netns", "udp-logger",
                                       "--lcm-url", url, "--out", str(log),
                                       "--ready-file", str(ready)],
                "log": str(log), "ready_file": str(ready), "kind": kind}
    if kind == "lcm-logger":
        return {"argv": _nice(nice) + [logger_bin, "--quiet", "--force",
                                       f"--lcm-url={with_recv_buf(url, recv_buf or rmem_max())}",
                                       str(log)],
                "log": str(log), "kind": kind}
    raise ValueError(f"logger {kind!r}: expected 'udp' or 'lcm-logger'")


def _harness_dir() -> str:
    return str(Path(__file__).resolve().parent.parent)


def run_processes(procs: Sequence[Proc], run_dir: str | os.PathLike, *,
                  log_path: str | os.PathLike | None = None,
                  lcm_url: str | None = None,
                  timeout_s: float | None = None,
                  progress: Callable[[int, int], None] | None = None,
                  echo_stderr: bool = False,
                  logger: str = "udp",
                  logger_bin: str = "lcm-logger",
                  logger_recv_buf: int | None = None,
                  logger_nice: int | None = None) -> RunOutcome:
    """Runs `procs` (in order; the main one last by default) with a logger writing
    `log_path` (None: no logger), inside a private network namespace, and returns the
    outcome. Each argv may contain the placeholder "{LCM_URL}", replaced by the URL used.

    lcm_url: None -> a private namespace with NETNS_LCM_URL (NetnsError when it cannot be
    made); a URL -> the namespace if it can be made (with that URL), else the current
    namespace with that URL.
    timeout_s: wall-clock bound on the main process (then everything is killed; the outcome
    has timed_out = True). progress: called with (K, N) for each `progress K N` line of the
    main process's stderr. echo_stderr: copy every stderr line of every process to our stderr.
    logger: "udp" (default): this module's udp-logger, a plain multicast socket with a
    256 MB receive buffer writing the LCM event-log format; "lcm-logger": the LCM tool
    (`lcm-logger --quiet --force`), which on a loaded machine was seen to drop bursts of
    messages inside the LCM 1.3.1 library (its receive thread discards when its 2000 buffers
    are not dispatched in time; the kernel counted no drop). logger_recv_buf (lcm-logger
    only): LCM URL option recv_buf_size (default net.core.rmem_max); logger_nice: a nice
    value for the logger.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    ok, why = netns_available()
    if not ok and lcm_url is None:
        raise NetnsError(
            "cannot create a private network namespace for the SIL run: " + why +
            ". Run as root or allow unprivileged user namespaces "
            "(sysctl kernel.unprivileged_userns_clone=1), or pass --lcm-url URL explicitly "
            "to run in the current network namespace at your own responsibility.")
    isolated = ok
    url = lcm_url if lcm_url is not None else NETNS_LCM_URL
    plist = list(procs)
    if not plist:
        raise ValueError("no processes to run")
    if not any(p.main for p in plist):
        plist[-1].main = True
    if sum(1 for p in plist if p.main) != 1:
        raise ValueError("exactly one process must be main")
    spec = {
        "setup_net": isolated,
        "lcm_url": url,
        "run_dir": str(run_dir.resolve()),
        "logger": None if log_path is None else _logger_spec(
            logger, url, Path(log_path).resolve(), run_dir.resolve(), logger_bin,
            logger_recv_buf, logger_nice),
        "procs": [asdict(p) for p in plist],
        "timeout_s": timeout_s,
        "echo_stderr": echo_stderr,
    }
    for p in spec["procs"]:
        p["argv"] = [a.replace("{LCM_URL}", url) for a in p["argv"]]
        if p.get("restart_argv"):
            p["restart_argv"] = [a.replace("{LCM_URL}", url) for a in p["restart_argv"]]
    spec_path = run_dir / "netns-spec.json"
    spec_path.write_text(json.dumps(spec, indent=1))
    argv = [sys.executable, "-m", "ctfsil.netns", "supervise", str(spec_path)]
    if isolated:
        argv = unshare_argv() + argv
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [_harness_dir()] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env["LCM_DEFAULT_URL"] = url
    t0 = time.monotonic()
    sup = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                           start_new_session=True, text=True, bufsize=1)
    sup_err: list[str] = []

    def read_err() -> None:
        assert sup.stderr is not None
        for line in sup.stderr:
            m = PROGRESS_RE.match(line.strip())
            if m:
                if progress is not None:
                    try:
                        progress(int(m.group(1)), int(m.group(2)))
                    except Exception:  # a broken callback must not stop the run
                        pass
                continue
            sup_err.append(line.rstrip("\n"))
            if echo_stderr:
                sys.stderr.write(line)

    th = threading.Thread(target=read_err, daemon=True)
    th.start()
    out = ""
    try:
        assert sup.stdout is not None
        out = sup.stdout.read()
        sup.wait()
    except BaseException:
        _end_supervisor(sup)
        raise
    finally:
        th.join(timeout=5)
        if sup.poll() is None:  # pragma: no cover - defensive
            _end_supervisor(sup)
    wall = time.monotonic() - t0
    try:
        (run_dir / "netns-report.json").write_text(out)
    except OSError:  # pragma: no cover
        pass
    return _parse_outcome(out, sup.returncode, sup_err, isolated, url, wall)


def _end_supervisor(sup: subprocess.Popen) -> None:
    """SIGTERM to the supervisor (it kills its children), then SIGKILL to its group."""
    if sup.poll() is not None:
        return
    try:
        os.kill(sup.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        sup.wait(timeout=15)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(sup.pid, signal.SIGKILL)  # its own session: pgid == pid
        except ProcessLookupError:
            pass
        sup.wait(timeout=5)


def _parse_outcome(out: str, rc: int | None, sup_err: list[str], isolated: bool, url: str,
                   wall: float) -> RunOutcome:
    doc = None
    for line in reversed(out.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                doc = json.loads(line)
                break
            except json.JSONDecodeError:
                continue
    if doc is None:
        return RunOutcome(ok=False, isolated=isolated, lcm_url=url, links=[], procs={},
                          logger=None, wall_s=wall,
                          error=f"supervisor exited with status {rc} without a report; "
                                f"stderr: {' | '.join(sup_err[-STDERR_TAIL_LINES:])}",
                          timed_out=False, supervisor_rc=rc, supervisor_stderr=sup_err)

    def pr(d: dict | None) -> ProcResult | None:
        return None if d is None else ProcResult(**d)

    return RunOutcome(ok=bool(doc["ok"]), isolated=isolated, lcm_url=url,
                      links=list(doc.get("links", [])),
                      procs={k: pr(v) for k, v in doc.get("procs", {}).items()},  # type: ignore
                      logger=pr(doc.get("logger")), wall_s=wall, error=doc.get("error"),
                      timed_out=bool(doc.get("timed_out", False)), supervisor_rc=rc,
                      supervisor_stderr=sup_err,
                      udp={k: v - doc.get("udp_start", {}).get(k, 0)
                           for k, v in (doc.get("udp_end") or {}).items()})


# ---------------------------------------------------------------------------------------------
# the supervisor (inside the namespace)


class _Stop(Exception):
    """A termination signal reached the supervisor."""


def _preexec() -> None:
    """In the child: own process group, and die when the supervisor dies."""
    os.setpgid(0, 0)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - non-Linux
        pass
    # undo the supervisor's signal dispositions for the child
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


_SETPRIV = shutil.which("setpriv")


class _Child:
    def __init__(self, name: str, argv: list[str], env: dict[str, str], run_dir: Path,
                 t0: float, forward_progress: bool, echo: bool,
                 on_progress: Callable[[int, int], None] | None = None) -> None:
        self.name = name
        self.t0 = t0
        self.start_s = time.monotonic() - t0
        self.end_s: float | None = None
        self.killed = False
        self.stdout_path = str(run_dir / f"{name}.stdout")
        self.stderr_path = str(run_dir / f"{name}.stderr")
        self.tail: list[str] = []
        self._lock = threading.Lock()
        self.out_fh = open(self.stdout_path, "wb")
        full_env = dict(os.environ)
        full_env.update(env)
        if _SETPRIV:
            # own process group; SIGKILL when the supervisor dies (setpriv sets the parent-
            # death signal and execs; no preexec_fn, which is unsafe with threads running)
            self.popen = subprocess.Popen([_SETPRIV, "--pdeathsig", "KILL", "--"] + list(argv),
                                          stdin=subprocess.DEVNULL, stdout=self.out_fh,
                                          stderr=subprocess.PIPE, env=full_env,
                                          process_group=0, close_fds=True)
        else:  # pragma: no cover - util-linux without setpriv
            self.popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=self.out_fh,
                                          stderr=subprocess.PIPE, env=full_env,
                                          preexec_fn=_preexec, close_fds=True)
        self.pid = self.popen.pid
        self.forward_progress = forward_progress
        self.echo = echo
        self.on_progress = on_progress
        self.fault_injected = False
        self.reader = threading.Thread(target=self._read_err, daemon=True)
        self.reader.start()

    def _read_err(self) -> None:
        assert self.popen.stderr is not None
        with open(self.stderr_path, "wb") as fh:
            for raw in self.popen.stderr:
                fh.write(raw)
                fh.flush()
                line = raw.decode("utf-8", "replace").rstrip("\n")
                m = PROGRESS_RE.match(line.strip())
                if m:
                    if self.forward_progress:
                        _err_write(line.strip() + "\n")
                    if self.on_progress is not None:
                        self.on_progress(int(m.group(1)), int(m.group(2)))
                    continue
                with self._lock:
                    self.tail.append(line)
                    if len(self.tail) > STDERR_TAIL_LINES:
                        del self.tail[0]
                if self.echo:
                    _err_write(f"{self.name}: {line}\n")

    def poll(self) -> int | None:
        rc = self.popen.poll()
        if rc is not None and self.end_s is None:
            self.end_s = time.monotonic() - self.t0
        return rc

    def wait(self, timeout: float | None) -> int | None:
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return self.poll()

    def signal_group(self, sig: int) -> None:
        if self.popen.poll() is not None:
            return
        try:
            os.killpg(self.pid, sig)
        except ProcessLookupError:
            pass

    def kill(self, first: int = signal.SIGTERM, wait_s: float = 3.0) -> None:
        """Ends the process group: `first`, then SIGKILL after wait_s."""
        if self.poll() is not None:
            return
        self.killed = True
        self.signal_group(first)
        if self.wait(wait_s) is None:
            self.signal_group(signal.SIGKILL)
            self.wait(5.0)

    def finish(self) -> dict:
        self.poll()
        self.reader.join(timeout=5)
        try:
            self.out_fh.close()
        except OSError:  # pragma: no cover
            pass
        with self._lock:
            tail = list(self.tail)
        return asdict(ProcResult(name=self.name, pid=self.pid, rc=self.popen.returncode,
                                 killed=self.killed, fault_injected=self.fault_injected,
                                 start_s=self.start_s, end_s=self.end_s,
                                 stderr_tail=tail, stdout_path=self.stdout_path,
                                 stderr_path=self.stderr_path))


_ERR_LOCK = threading.Lock()


def _err_write(s: str) -> None:
    with _ERR_LOCK:
        try:
            sys.stderr.write(s)
            sys.stderr.flush()
        except (OSError, ValueError):  # pragma: no cover - the outer side went away
            pass


def _setup_net() -> None:
    for cmd in (["ip", "link", "set", "lo", "up"],
                ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"]):
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"`{' '.join(cmd)}` failed in the namespace: {r.stderr.strip()}")


def _links() -> list[str]:
    r = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True)
    names = []
    for line in r.stdout.splitlines():
        parts = line.split(":")
        if len(parts) >= 2:
            names.append(parts[1].strip().split("@")[0])
    return names


def udp_counters() -> dict[str, int]:
    """The Udp line of /proc/net/snmp (this network namespace's counters)."""
    try:
        lines = [ln.split() for ln in Path("/proc/net/snmp").read_text().splitlines()
                 if ln.startswith("Udp:")]
        if len(lines) >= 2:
            return {k: int(v) for k, v in zip(lines[0][1:], lines[1][1:])}
    except (OSError, ValueError):
        pass
    return {}


def udp_socket_drops() -> list[dict]:
    """Per-socket receive-queue length and drop counters from /proc/net/udp (this network
    namespace): one entry per socket bound to a port, with its inode."""
    out = []
    try:
        lines = Path("/proc/net/udp").read_text().splitlines()[1:]
    except OSError:
        return out
    for ln in lines:
        f = ln.split()
        if len(f) < 13:
            continue
        port = int(f[1].split(":")[1], 16)
        rxq = int(f[4].split(":")[1], 16)
        out.append({"port": port, "rx_queue": rxq, "inode": int(f[9]), "drops": int(f[12])})
    return out


def rmem_max() -> int:
    try:
        return int(Path("/proc/sys/net/core/rmem_max").read_text().strip())
    except (OSError, ValueError):
        return 0


def with_recv_buf(url: str, size: int) -> str:
    """The LCM udpm URL with recv_buf_size=size (an existing setting is kept)."""
    if size <= 0 or not url.startswith("udpm://") or "recv_buf_size=" in url:
        return url
    return url + ("&" if "?" in url else "?") + f"recv_buf_size={size}"


def _wait_logger(lc, log: str, child: _Child, timeout_s: float = 10.0) -> None:
    """Publishes probes until the logger has written something to its file."""
    t_end = time.monotonic() + timeout_s
    n = 0
    while time.monotonic() < t_end:
        if child.poll() is not None:
            raise RuntimeError(f"lcm-logger exited with status {child.popen.returncode} at "
                               f"start: {' | '.join(child.tail)}")
        lc.publish(PROBE_CHANNEL, struct.pack(">q", n))
        n += 1
        time.sleep(0.05)
        try:
            if os.path.getsize(log) > 0:
                return
        except OSError:
            pass
    raise RuntimeError(f"lcm-logger wrote nothing to {log} within {timeout_s:g} s")


def _wait_file(path: str, child: _Child, timeout_s: float = 20.0) -> None:
    t_end = time.monotonic() + timeout_s
    while not os.path.exists(path):
        if child.poll() is not None:
            child.reader.join(timeout=2)
            raise RuntimeError(f"{child.name} exited at start with status "
                               f"{child.popen.returncode}: {' | '.join(child.tail)}")
        if time.monotonic() > t_end:
            raise RuntimeError(f"{child.name} not ready within {timeout_s:g} s")
        time.sleep(0.01)


class _ChannelWait:
    """A subscription made before a process starts, so that its first message is not missed."""

    def __init__(self, lc, channel: str) -> None:
        self.lc = lc
        self.got: list[bytes] = []
        self.sub = lc.subscribe(re.escape(channel), lambda ch, data: self.got.append(data))

    def wait(self, timeout_s: float, child: _Child) -> bool:
        try:
            t_end = time.monotonic() + timeout_s
            while not self.got and time.monotonic() < t_end:
                if child.poll() is not None:
                    return False
                self.lc.handle_timeout(20)
            return bool(self.got)
        finally:
            self.lc.unsubscribe(self.sub)


def supervise(spec: dict) -> dict:
    """The supervisor's sequence (see the module docstring); returns the report."""
    t0 = time.monotonic()
    report: dict = {"ok": False, "links": [], "procs": {}, "logger": None, "error": None,
                    "timed_out": False}
    children: list[_Child] = []
    logger: _Child | None = None
    run_dir = Path(spec["run_dir"])
    url = spec["lcm_url"]
    echo = bool(spec.get("echo_stderr", False))

    def on_signal(signum, frame):  # noqa: ARG001
        raise _Stop(signal.Signals(signum).name)

    for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(s, on_signal)
    os.environ["LCM_DEFAULT_URL"] = url
    lc = None
    try:
        if spec.get("setup_net"):
            _setup_net()
        report["links"] = _links()
        report["udp_start"] = udp_counters()
        lg = spec.get("logger")
        need_lcm = (lg is not None and not lg.get("ready_file")) or any(
            (p.get("ready") or {}).get("channel") for p in spec["procs"])
        if need_lcm:
            import lcm  # noqa: PLC0415

            lc = lcm.LCM(url)
        if lg is not None:
            if lg.get("ready_file"):
                Path(lg["ready_file"]).unlink(missing_ok=True)
            logger = _Child("logger" if lg.get("kind") == "udp" else "lcm-logger", lg["argv"],
                            {}, run_dir, t0, False, echo)
            if lg.get("ready_file"):
                _wait_file(lg["ready_file"], logger)
            else:
                _wait_logger(lc, lg["log"], logger)
        main: _Child | None = None
        main_spec = None
        victims: list[tuple[_Child, int]] = []

        restarts: list[tuple[_Child, dict, float]] = []  # (killed child, spec, when)
        rlock = threading.Lock()

        def inject(k: int, n: int) -> None:  # noqa: ARG001 - fault injection
            for vch, at, vspec in victims:
                if k >= at and not vch.fault_injected and vch.popen.poll() is None:
                    vch.fault_injected = True
                    vch.killed = True
                    vch.signal_group(signal.SIGKILL)
                    if vspec.get("restart_argv"):
                        with rlock:
                            restarts.append((vch, vspec, time.monotonic()))

        for p in spec["procs"]:
            env = dict(p.get("env") or {})
            env.setdefault("LCM_DEFAULT_URL", url)
            ready = p.get("ready") or {}
            cw = _ChannelWait(lc, ready["channel"]) if "channel" in ready else None
            ch = _Child(p["name"], p["argv"], env, run_dir, t0, bool(p.get("main")), echo,
                        on_progress=inject if p.get("main") else None)
            children.append(ch)
            if p.get("kill_at_progress") is not None:
                victims.append((ch, int(p["kill_at_progress"]), p))
            if p.get("main"):
                main, main_spec = ch, p
            if cw is not None:
                cw.wait(float(ready.get("timeout_s", 5.0)), ch)
            if "delay_s" in ready:
                time.sleep(float(ready["delay_s"]))
            if not p.get("main") and ch.poll() is not None:
                ch.reader.join(timeout=2)
                raise RuntimeError(f"{ch.name} exited at start with status {ch.popen.returncode}"
                                   f": {' | '.join(ch.tail[-5:])}")
        assert main is not None and main_spec is not None
        lc = None  # the supervisor's own LCM socket is not needed any more
        tmo = spec.get("timeout_s")
        rc = None
        while True:  # the main process, and the restarts the fault injection asks for
            left = None if tmo is None else tmo - (time.monotonic() - t0)
            if left is not None and left <= 0:
                rc = None
                break
            rc = main.wait(0.05 if left is None else min(0.05, left))
            with rlock:
                due = [r for r in restarts if time.monotonic() - r[2] >= float(
                    r[1].get("restart_delay_s", 0.5))]
                for r in due:
                    restarts.remove(r)
            for old, rspec, _ in due:
                old.wait(5.0)
                env = dict(rspec.get("env") or {})
                env.setdefault("LCM_DEFAULT_URL", url)
                nch = _Child(rspec["name"] + ".2", list(rspec["restart_argv"]), env, run_dir,
                             t0, old is main, echo, on_progress=inject if old is main else None)
                children.append(nch)
                spec["procs"].append({**rspec, "name": nch.name, "kill_at_progress": None})
                if old is main:
                    main = nch
                    rc = None
            with rlock:
                pending = bool(restarts)
            if rc is not None and not pending:
                break
        if rc is None:
            report["timed_out"] = True
            report["error"] = f"{main.name} still running after the timeout of {tmo:g} s"
            main.kill()
        # the others, in reverse start order, each bounded
        for ch in reversed(children):
            if ch is main:
                continue
            grace = next(float(p.get("grace_s", 10.0)) for p in spec["procs"]
                         if p["name"] == ch.name)
            if report["timed_out"]:
                grace = 0.0  # the run is being abandoned: no waiting
            if ch.wait(grace) is None:
                ch.kill()
        report["ok"] = report["error"] is None
    except _Stop as e:
        report["error"] = f"supervisor stopped by {e}"
    except Exception as e:  # noqa: BLE001 - reported, then everything is cleaned up
        report["error"] = f"{type(e).__name__}: {e}"
    finally:
        for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN)  # finish the clean-up whatever arrives now
        for ch in reversed(children):
            ch.kill()
        report["udp_sockets"] = udp_socket_drops()
        if logger is not None:
            if logger.poll() is None:
                time.sleep(0.3)  # let the last messages arrive (the logger flushes every 100 ms)
                logger.killed = True
                logger.signal_group(signal.SIGINT)
                if logger.wait(10.0) is None:
                    logger.kill(signal.SIGKILL, 1.0)
            report["logger"] = logger.finish()
        for ch in children:
            report["procs"][ch.name] = ch.finish()
        report["udp_end"] = udp_counters()
        report["wall_s"] = time.monotonic() - t0
    return report


# ---------------------------------------------------------------------------------------------
# dummy processes (tests of the runner without the C programs)


def _dummy_driver(args: argparse.Namespace) -> int:
    """Plant-like: publishes PING k, waits for PONG k (re-sending up to `retries` times after
    `timeout_ms`), prints `progress k n` lines, then END; exit 3 when a PONG never comes."""
    import lcm  # noqa: PLC0415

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
    import lcm  # noqa: PLC0415

    lc = lcm.LCM(args.lcm_url)
    done = []

    def on_ping(ch, data):  # noqa: ARG001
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


def _parse_udpm(url: str) -> tuple[str, int]:
    rest = url.split("://", 1)[1]
    hostport = rest.split("?", 1)[0]
    host, _, port = hostport.partition(":")
    return host or "239.255.76.67", int(port or 7667)


LOG_MAGIC = 0xEDA1DA01  # LCM event-log sync word


def _udp_logger(args: argparse.Namespace) -> int:
    """A logger that reads the LCM multicast group with a plain socket (receive buffer forced
    to --rcvbuf bytes as root) and writes an LCM event log (the lcm-logger format): a slow
    moment of this process is absorbed by the kernel buffer instead of losing messages.
    LCM short and fragmented messages; event timestamp = receive wall clock [us]. Counts
    gaps in each sender's LCM sequence numbers (kernel-level loss) and reports them on
    stderr at the end. Writes --ready-file once it is a member of the group. Ends on SIGINT
    or SIGTERM after draining what is queued (flushes and closes)."""
    import socket  # noqa: PLC0415

    host, port = _parse_udpm(args.lcm_url)
    sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sk.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if hasattr(socket, "SO_REUSEPORT"):
        sk.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        sk.setsockopt(socket.SOL_SOCKET, 33, args.rcvbuf)  # SO_RCVBUFFORCE (needs root)
    except OSError:
        sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, args.rcvbuf)
    sk.bind(("", port))
    mreq = struct.pack("=4s4s", socket.inet_aton(host), socket.inet_aton("0.0.0.0"))
    sk.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
    sk.settimeout(0.1)
    fh = open(args.out, "wb")
    stop: list[int] = []

    def on_sig(signum, frame):  # noqa: ARG001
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

    while True:
        try:
            data, src = sk.recvfrom(65536)
        except socket.timeout:
            if stop:
                break
            fh.flush()
            continue
        now = time.time_ns() // 1000
        if len(data) < 8:
            continue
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
                continue
            ent[1][off:off + len(body)] = body
            ent[2] -= 1
            if ent[2] == 0:
                write(ent[3], ent[0], bytes(ent[1]))
                del frags[key]
        if time.monotonic() - last_flush > 0.1:
            fh.flush()
            last_flush = time.monotonic()
        if stop:
            sk.settimeout(0.05)
    fh.close()
    sys.stderr.write(f"udp-logger: {n} messages, {gaps} sequence gaps, "
                     f"{len(frags)} incomplete\n")
    return 0


def _dummy_links(args: argparse.Namespace) -> int:  # noqa: ARG001
    print(json.dumps(_links()))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctfsil.netns", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("supervise", help="(internal) run a spec inside the namespace")
    p.add_argument("spec")
    p = sub.add_parser("dummy-driver", help="plant-like dummy LCM process")
    p.add_argument("--lcm-url", default=NETNS_LCM_URL)
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--timeout-ms", type=int, default=200)
    p.add_argument("--retries", type=int, default=3)
    p.add_argument("--sleep-ms", type=float, default=0.0)
    p = sub.add_parser("dummy-echo", help="fsw-like dummy LCM process")
    p.add_argument("--lcm-url", default=NETNS_LCM_URL)
    p.add_argument("--max-s", type=float, default=60.0)
    sub.add_parser("links", help="print the network links seen by this process (JSON)")
    p = sub.add_parser("udp-logger", help="LCM logger on a plain socket with a large buffer")
    p.add_argument("--lcm-url", default=NETNS_LCM_URL)
    p.add_argument("--out", required=True)
    p.add_argument("--rcvbuf", type=int, default=256 * 1024 * 1024)
    p.add_argument("--ready-file", default=None)
    p = sub.add_parser("selftest", help="a dummy run in a private namespace; prints the outcome")
    p.add_argument("--n", type=int, default=200)
    a = ap.parse_args(argv)
    if a.cmd == "supervise":
        spec = json.loads(Path(a.spec).read_text())
        rep = supervise(spec)
        sys.stdout.write(json.dumps(rep) + "\n")
        sys.stdout.flush()
        return 0 if rep["ok"] else 1
    if a.cmd == "dummy-driver":
        return _dummy_driver(a)
    if a.cmd == "dummy-echo":
        return _dummy_echo(a)
    if a.cmd == "links":
        return _dummy_links(a)
    if a.cmd == "udp-logger":
        return _udp_logger(a)
    if a.cmd == "selftest":
        with tempfile.TemporaryDirectory(prefix="ctfsil-netns-") as d:
            py = sys.executable
            bar = ProgressBar("selftest")
            out = run_processes(
                [Proc("echo", [py, "-m", "ctfsil.netns", "dummy-echo", "--lcm-url", "{LCM_URL}"],
                      ready={"channel": "DUMMY_READY", "timeout_s": 5.0}),
                 Proc("driver", [py, "-m", "ctfsil.netns", "dummy-driver", "--lcm-url",
                                 "{LCM_URL}", "--n", str(a.n)], main=True)],
                d, log_path=Path(d) / "selftest.lcmlog", timeout_s=120, progress=bar)
            bar.close()
            print(json.dumps(asdict(out), indent=1, default=str))
            return 0 if out.ok and out.rc("driver") == 0 and out.rc("echo") == 0 else 1
    return 2  # pragma: no cover


if __name__ == "__main__":
    sys.exit(main())
