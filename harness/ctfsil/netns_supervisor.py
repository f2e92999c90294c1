"""The supervisor of a SIL run, inside its private network namespace (ctfsil.netns describes
the whole): `python -m ctfsil.netns_supervisor supervise SPEC.json` brings the loopback up,
starts the logger and the processes, waits, stops them, and prints one JSON report;
`... links` prints the network links this process sees (the isolation check of the tests).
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
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable, Sequence

from .netns import PR_SET_PDEATHSIG, PROBE_CHANNEL, PROGRESS_RE, STDERR_TAIL_LINES, ProcResult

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

    def on_signal(signum, frame):  # noqa: ARG001 - the signature the caller requires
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
            import lcm  # noqa: PLC0415 - the LCM bindings are needed only by the processes that talk LCM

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


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctfsil.netns_supervisor",
                                 description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("supervise", help="(internal) run a spec inside the namespace")
    p.add_argument("spec")
    sub.add_parser("links", help="print the network links seen by this process (JSON)")
    a = ap.parse_args(argv)
    if a.cmd == "links":
        print(json.dumps(_links()))
        return 0
    spec = json.loads(Path(a.spec).read_text())
    rep = supervise(spec)
    sys.stdout.write(json.dumps(rep) + "\n")
    sys.stdout.flush()
    return 0 if rep["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
