"""Run a set of processes inside a private network namespace made for the run (docs/sil.md).

LCM's default transport is UDP multicast; no SIL traffic may leave the machine or meet
another run. `run_processes` therefore re-executes a small supervisor inside a fresh network
namespace:

    unshare -n [-r] -- python -m ctfsil.netns_supervisor supervise SPEC.json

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
`ctfsil.progress.ProgressBar`). Every process's stdout and stderr also go to files in the run
folder.

On any exception, SIGTERM, SIGINT or SIGHUP the supervisor kills every process group it
created (SIGTERM, then SIGKILL) and still reports. On the outer side, `run_processes` ends the
supervisor by its PID on an exception or Ctrl-C (and the children then die with it).

When the namespace cannot be made, `NetnsError` is raised, unless the caller gave an explicit
LCM URL: then the supervisor runs in the current namespace with that URL (the caller's
responsibility, docs/sil.md "Network isolation").

Parts: this module is the host side (`run_processes` and its types); the supervisor that runs
inside the namespace is ctfsil.netns_supervisor, the default logger ctfsil.udplogger. The
dummy LCM processes that test the runner without the C programs are test doubles
(tests/py/netns_doubles.py).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence


NETNS_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
PROBE_CHANNEL = "SIL_PROBE"
PROGRESS_RE = re.compile(r"^progress\s+(\d+)\s+(\d+)\s*$")
STDERR_TAIL_LINES = 20
PR_SET_PDEATHSIG = 1
UDPM_DEFAULT_GROUP, UDPM_DEFAULT_PORT = "239.255.76.67", 7667  # LCM's, for a bare udpm://


def parse_udpm(url: str) -> tuple[str, int, str]:
    """(group, port, options) of an udpm:// LCM URL, LCM's defaults where it leaves them out
    ("udpm://239.1.2.3:9000?ttl=0" -> ("239.1.2.3", 9000, "ttl=0")); ValueError if it is not
    one."""
    if not url.startswith("udpm://"):
        raise ValueError(f"LCM URL {url!r}: expected an udpm:// URL")
    hostport, _, opts = url[len("udpm://"):].partition("?")
    host, _, port = hostport.partition(":")
    return host or UDPM_DEFAULT_GROUP, int(port or UDPM_DEFAULT_PORT), opts


def truth_bus_url(url: str) -> str:
    """The truth bus of a run on LCM URL `url` (docs/sil.md §2.4): the same udpm group and
    options, the next port. Truth is for the log only; on a port of its own, the flight node
    never receives it. Only udpm:// URLs have one (ValueError otherwise)."""
    host, p, opts = parse_udpm(url)
    if not 0 < p < 65535:
        raise ValueError(f"LCM URL {url!r}: port {p}: expected 1..65534")
    return f"udpm://{host}:{p + 1}" + (f"?{opts}" if opts else "")

__all__ = [
    "NETNS_LCM_URL",
    "parse_udpm",
    "truth_bus_url",
    "NetnsError",
    "Proc",
    "ProcResult",
    "RunOutcome",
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
        return {"argv": _nice(nice) + [sys.executable, "-m", "ctfsil.udplogger",
                                       "--lcm-url", url, "--lcm-url", truth_bus_url(url),
                                       "--out", str(log),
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
    outcome. Each argv may contain the placeholders "{LCM_URL}", replaced by the URL used,
    and "{TRUTH_URL}", replaced by its truth bus (truth_bus_url; the udp logger records
    both, lcm-logger only the first).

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
    subst = {"{LCM_URL}": url, "{TRUTH_URL}": truth_bus_url(url) if url.startswith("udpm://")
             else url}

    def fill(argv: list[str]) -> list[str]:
        out = []
        for a in argv:
            for k, v in subst.items():
                a = a.replace(k, v)
            out.append(a)
        return out

    for p in spec["procs"]:
        p["argv"] = fill(p["argv"])
        if p.get("restart_argv"):
            p["restart_argv"] = fill(p["restart_argv"])
    spec_path = run_dir / "netns-spec.json"
    spec_path.write_text(json.dumps(spec, indent=1))
    argv = [sys.executable, "-m", "ctfsil.netns_supervisor", "supervise", str(spec_path)]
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
                    except Exception:  # noqa: BLE001 - a broken callback must not stop the run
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
