"""lcm-spy with the project's types on the bus of a run (docs/tools.md §1).

    python -m ctfsil spy [--scenario S] [--speed N] [--steps K]     (make spy)
        a paced run of S inside a private network namespace (ctfsil.netns) and lcm-spy in
        the same namespace, on the run's LCM URL; the run folder is runs/spy-<UTC time>/
        (its log is recorded as for any run). Closing lcm-spy ends the run.
    python -m ctfsil spy --log RUN_DIR/run.lcmlog [--log-speed N]   (make spy LOG=...)
        a recorded log played back by lcm-logplayer inside a private network namespace, at
        N times the recorded pace, and lcm-spy in the same namespace.
    python -m ctfsil spy --lcm-url URL                              (make spy LCM_URL=URL)
        lcm-spy alone on that bus, in the current namespace.

lcm-spy is the one in lcm.jar of the pinned lcm Python package (its wheel ships
share/java/lcm.jar); the message classes are build/java/ctf_types.jar, made by `make spy-jar`
(mk/spy.mk: lcm-gen --java of lcm_types/*.lcm, javac against that lcm.jar). Its charts use
jchart2d (Debian's libjchart2d-java, on the class path when installed). Java: Debian's
openjdk-17 headless JRE and JDK (the Makefile's package list). The run's processes share the
machine's file system, so lcm-spy inside the namespace reaches an X11 or Wayland display
through its socket file (DISPLAY / WAYLAND_DISPLAY as in the calling shell).

`viewer` replaces lcm-spy by another command line (with {LCM_URL}); tests/py/test_spy.py
uses it to run a headless decoder (harness/java/CtfDump.java) on a paced run's bus.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys
from pathlib import Path
from typing import Sequence

import lcm

from . import sil
from .netns import Proc, RunOutcome, run_processes
from .paths import REPO, build_dir

SPY_MAIN = "lcm.spy.Spy"
# the charts of lcm-spy (Debian's libjchart2d-java; its manifest names jide-oss and
# xmlgraphics-commons)
JCHART2D_JAR = Path("/usr/share/java/jchart2d.jar")

__all__ = ["lcm_jar", "types_jar", "classpath", "spy_argv", "live", "playback",
           "add_arguments", "main"]


def lcm_jar() -> Path:
    """lcm.jar of the installed lcm Python package (its wheel's share/java)."""
    p = Path(lcm.__file__).resolve().parents[1] / "share" / "java" / "lcm.jar"
    if not p.is_file():
        raise FileNotFoundError(f"{p}: the lcm Python package ships no lcm.jar here")
    return p


def types_jar() -> Path:
    """build/java/ctf_types.jar (make spy-jar)."""
    return build_dir() / "java" / "ctf_types.jar"


def classpath() -> str:
    """lcm.jar, the project's types and, when installed, jchart2d."""
    parts = [lcm_jar(), types_jar()]
    if JCHART2D_JAR.is_file():
        parts.append(JCHART2D_JAR)
    return os.pathsep.join(str(p) for p in parts)


def spy_argv(lcm_url: str) -> list[str]:
    """The lcm-spy command line on lcm_url."""
    if not types_jar().is_file():
        raise FileNotFoundError(f"{types_jar()}: build it with `make spy-jar`")
    return ["java", "-Djava.net.preferIPv4Stack=true", "-Xmx256m", "-cp", classpath(), SPY_MAIN,
            f"--lcm-url={lcm_url}"]


def live(scenario: str | os.PathLike, out_dir: str | os.PathLike, *, speed: float = 100.0,
         steps: int | None = None, viewer: Sequence[str] | None = None,
         viewer_timeout_s: float | None = None) -> RunOutcome:
    """A paced run of `scenario` in a private network namespace with the viewer (lcm-spy by
    default) in the same one, on the run's URL. The viewer is the run's main process: the
    run lasts until it ends; the plant and the flight software end by themselves at the
    scenario's (or `steps`') end, or are stopped then. NetnsError if no namespace can be
    made."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = sil.make_table(scenario, out / "table.bin")
    view = list(viewer) if viewer is not None else spy_argv("{LCM_URL}")
    fsw = [str(sil.binary("ctf-fsw")), "run", "--table", str(table), "--lcm-url", "{LCM_URL}",
           "--speed", f"{speed:.17g}"]
    sim = [str(sil.binary("ctf-sim")), "run", "--scenario", str(Path(scenario).resolve()),
           "--lcm-url", "{LCM_URL}", "--speed", f"{speed:.17g}"]
    if steps is not None:
        sim += ["--steps", str(int(steps))]
    procs = [Proc("viewer", view, ready={"delay_s": 1.0}, main=True),
             Proc("fsw", fsw, ready={"channel": "CTF_HEALTH", "timeout_s": 1.0}, grace_s=2.0),
             Proc("sim", sim, grace_s=2.0)]
    return run_processes(procs, out, log_path=out / "run.lcmlog", lcm_url=None,
                         timeout_s=viewer_timeout_s)


def playback(log: str | os.PathLike, out_dir: str | os.PathLike, *, speed: float = 1.0,
             viewer: Sequence[str] | None = None,
             viewer_timeout_s: float | None = None) -> RunOutcome:
    """The LCM log played back by lcm-logplayer (at `speed` times the recorded pace) in a
    private network namespace, the viewer (lcm-spy by default) in the same one; the viewer
    is the main process. NetnsError if no namespace can be made."""
    log_p = Path(log).resolve()
    if not log_p.is_file():
        raise FileNotFoundError(f"{log_p}: no such LCM log")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    view = list(viewer) if viewer is not None else spy_argv("{LCM_URL}")
    player = ["lcm-logplayer", f"--speed={speed:.17g}", "--lcm-url={LCM_URL}", str(log_p)]
    procs = [Proc("viewer", view, ready={"delay_s": 1.0}, main=True),
             Proc("player", player, grace_s=2.0)]
    return run_processes(procs, out, log_path=None, lcm_url=None, timeout_s=viewer_timeout_s)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--lcm-url", default=None,
                    help="watch this bus (no run is started); default: start a paced run in "
                         "a private network namespace and watch it")
    ap.add_argument("--log", default=None,
                    help="play this LCM log back (lcm-logplayer) instead of starting a run")
    ap.add_argument("--log-speed", type=float, default=1.0,
                    help="playback pace, times the recorded one (with --log)")
    ap.add_argument("--scenario", default=str(REPO / "harness" / "scenarios" /
                                              "paper-tuned.json"), help="scenario of the run")
    ap.add_argument("--speed", type=float, default=100.0,
                    help="pace of the run (simulated seconds per wall second)")
    ap.add_argument("--steps", type=int, default=None, help="control steps of the run")
    ap.add_argument("--out", default=None, help="run folder (default runs/spy-<UTC time>)")


def main(a: argparse.Namespace) -> int:
    try:
        if a.lcm_url:
            argv = spy_argv(a.lcm_url)
            os.execvp(argv[0], argv)  # lcm-spy in this process: its exit status is ours
        if not a.speed > 0 or not a.log_speed > 0:
            raise ValueError(f"--speed {a.speed}, --log-speed {a.log_speed}: expected > 0")
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        out = Path(a.out) if a.out else REPO / "runs" / f"spy-{stamp}"
        if a.log:
            print(f"spy: {a.log} played back at {a.log_speed:g}x; close lcm-spy to end "
                  f"(process logs in {out})", file=sys.stderr)
            o = playback(a.log, out, speed=a.log_speed)
        else:
            print(f"spy: paced run of {a.scenario} at {a.speed:g}x in {out}; close lcm-spy to "
                  f"end", file=sys.stderr)
            o = live(a.scenario, out, speed=a.speed, steps=a.steps)
    except (FileNotFoundError, RuntimeError) as e:
        print(f"ctfsil spy: {e}", file=sys.stderr)
        return 2
    viewer = o.procs.get("viewer")
    if not o.ok or viewer is None:
        print(f"ctfsil spy: {o.error or 'the run did not complete'}", file=sys.stderr)
        return 1
    if viewer.rc not in (0, None):
        print(f"ctfsil spy: lcm-spy exited with status {viewer.rc}: "
              + " | ".join(viewer.stderr_tail[-3:]), file=sys.stderr)
    return 0 if viewer.rc in (0, None) else 1
