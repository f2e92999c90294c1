"""Command line of the SIL runs: `python -m ctfsil run|reference|compare|report|run-default`.

`add_commands(sub)` adds the five sub-commands to an argparse sub-parser set; each parser
gets `handler` (and `func`) = a function(args) -> exit status. Standalone:
`python -m ctfsil.sil_cli COMMAND ...`.

    run          one SIL run (lockstep, or paced with --speed N) of a scenario in a private
                 network namespace: OUT/run.lcmlog, run.npz, run.json (+ report with --report).
                 Exit status: 0 normal end, else the plant's (3 lost commands, 4 divergence
                 guard, 2 bad input) or 1.
    reference    the Python reference closed loop (ctfsil.closedloop) of a scenario over
                 --steps/--days (default 2 days): an npz with the same arrays as a SIL log.
    compare      two LCM logs: identical message contents ignoring wall_ns/compute_ns? (exit 0
                 identical, 1 different); or a SIL run (folder, log or npz) against a reference
                 npz: the largest per-component difference (exit 0 within --tol, else 1).
    report       figures (the paper's Figs. 4-12), summary.json and report.md of a run folder;
                 prints the path of report.md.
    run-default  what `make run` calls: runs/<scenario>-<UTC time>/ with the full lockstep SIL
                 run, the reference closed loop over the window (default the first 2 days, or
                 the whole run if shorter) and the report; prints the path of report.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable, Sequence

from . import campaign, design, flood, logio, pil, pipeline, report, study
from .closedloop import ClosedLoopResult
from .netns import NetnsError
from .scenario import ScenarioError, load_scenario

Handler = Callable[[argparse.Namespace], int]

__all__ = ["add_commands", "main"]


def _err(msg: str) -> None:
    print(msg, file=sys.stderr)


# --- run ----------------------------------------------------------------------------------------


def _add_node_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--speed", type=float, default=None,
                   help="paced mode: N simulated seconds per wall second (default: lockstep)")
    p.add_argument("--steps", type=int, default=None,
                   help="control steps to run (default: the scenario's duration)")
    p.add_argument("--lcm-url", default=None,
                   help="LCM URL; given explicitly, the run may use the current network "
                        "namespace when a private one cannot be made (your responsibility)")
    p.add_argument("--timeout-ms", type=int, default=None,
                   help="plant: wait this long for a command before re-sending the state")
    p.add_argument("--retries", type=int, default=None,
                   help="plant: re-sends of a state before it stops with status 3")
    p.add_argument("--slow-us", type=int, default=None,
                   help="flight software: extra busy time per step [us] (overrun tests)")
    p.add_argument("--timeout-s", type=float, default=None,
                   help="wall-clock bound on the whole run (then everything is stopped)")
    p.add_argument("--sim-arg", action="append", default=[], metavar="ARG",
                   help="extra argument for ctf-sim run (repeatable)")
    p.add_argument("--fsw-arg", action="append", default=[], metavar="ARG",
                   help="extra argument for ctf-fsw run (repeatable)")
    p.add_argument("--fsw", choices=("host", "pil"), default="host",
                   help="flight node: ctf-fsw on the host, or ctf-pil (the Cortex-M7 target in "
                        "QEMU, docs/pil.md)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--echo", action="store_true", help="copy the nodes' stderr to ours")
    p.add_argument("--logger", choices=("udp", "lcm-logger"), default="udp",
                   help="udp: the harness's socket logger (default); lcm-logger: the LCM tool")
    p.add_argument("--faults", default=None, metavar="JSON",
                   help="fault injection (docs/robustness.md): a JSON object or a file holding "
                        "one, e.g. '{\"seed\": 1, \"state\": {\"drop\": 0.1, \"delay_ms\": 20}}'")
    p.add_argument("--restart-fsw-at", type=int, default=None, metavar="K",
                   help="kill the flight software at step K and restart it")
    p.add_argument("--restart-sim-at", type=int, default=None, metavar="K",
                   help="kill the plant at step K and restart it from the run log")
    p.add_argument("--valgrind", action="store_true",
                   help="run both nodes under valgrind memcheck (slow; short runs)")


def _sil_run(a: argparse.Namespace, out: Path):
    return pipeline.sil_run(a.scenario, out, quiet=a.quiet, speed=a.speed, lcm_url=a.lcm_url,
                            steps=a.steps, timeout_ms=a.timeout_ms, retries=a.retries,
                            slow_us=a.slow_us, sim_args=a.sim_arg, fsw_args=a.fsw_arg,
                            timeout_s=a.timeout_s, echo=a.echo, logger=a.logger,
                            faults=pipeline.faults_arg(a.faults),
                            restart_fsw_at=a.restart_fsw_at, restart_sim_at=a.restart_sim_at,
                            valgrind=a.valgrind, fsw=a.fsw)


def cmd_run(a: argparse.Namespace) -> int:
    """`run`: one SIL run; prints the outcome; --report also makes the report."""
    load_scenario(a.scenario)  # a usage error (exit 2) before anything starts
    out = Path(a.out) if a.out else pipeline.default_out(a.scenario)
    res = _sil_run(a, out)
    pipeline.print_run(res)
    if a.report:
        print(report.make_report(out))
    return pipeline.exit_status(res)


def _args_run(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, help="scenario JSON file")
    p.add_argument("--out", default=None, help="run folder (default runs/<scenario>-<UTC time>)")
    p.add_argument("--report", action="store_true", help="make the report afterwards")
    _add_node_args(p)


# --- reference ----------------------------------------------------------------------------------


def cmd_reference(a: argparse.Namespace) -> int:
    """`reference`: the Python reference closed loop into an npz."""
    s = load_scenario(a.scenario)
    if a.steps is not None:
        steps = a.steps
    else:
        days = a.days if a.days is not None else min(2.0, s.sim.duration_days)
        steps = int(round(days * 86400.0 / s.control.period_s))
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    r = pipeline.reference(a.scenario, out, steps, a.integrator, a.plant, a.rtol, a.quiet)
    print(f"reference closed loop {out}: {r.status} after {r.steps} steps"
          + (f" ({r.guard})" if r.guard else "") + f", {r.wall_s:.1f} s wall "
          f"({1e3 * r.wall_s / max(1, r.steps):.2f} ms per step), integrator {r.integrator}, "
          f"plant {r.plant}")
    return 0


def _args_reference(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, help="scenario JSON file")
    p.add_argument("--out", required=True, help="output .npz")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--steps", type=int, default=None, help="control steps")
    g.add_argument("--days", type=float, default=None,
                   help="simulated days (default 2, or the scenario's length if shorter)")
    p.add_argument("--integrator", choices=("rk4", "dop853"), default="rk4",
                   help="rk4: the plant's fixed step (default); dop853: adaptive at --rtol")
    p.add_argument("--plant", choices=("fast", "model"), default="fast",
                   help="fast: scalar transcription checked against model.deriv (default); "
                        "model: ctfsil.model.deriv itself (slow)")
    p.add_argument("--rtol", type=float, default=1e-12, help="DOP853 relative tolerance")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# --- compare ------------------------------------------------------------------------------------


def _is_log(p: Path) -> bool:
    return p.is_file() and p.suffix not in (".npz", ".json")


def _load_sil(p: Path):
    if p.is_dir():
        if (p / "run.npz").exists():
            return logio.load_npz(p / "run.npz"), p
        return logio.read_log(p / "run.lcmlog"), p
    if p.suffix == ".npz":
        return logio.load_npz(p), p.parent
    return logio.read_log(p), p.parent


def cmd_compare(a: argparse.Namespace) -> int:
    """`compare`: two logs (contents) or a SIL run against a reference closed loop."""
    A, B = Path(a.a), Path(a.b)
    if A.is_dir() and (A / "run.lcmlog").exists() and (B.is_dir() or _is_log(B)):
        A = A / "run.lcmlog"
    if B.is_dir() and (B / "run.lcmlog").exists():
        B = B / "run.lcmlog"
    if _is_log(A) and _is_log(B):
        d = logio.compare_logs(A, B)
        print(d)
        return 0 if d.identical else 1
    # SIL vs reference
    sil_log, folder = _load_sil(A)
    ref = ClosedLoopResult.load(B)
    scn = a.scenario
    if scn is None and (folder / "run.json").exists():
        scn = json.loads((folder / "run.json").read_text()).get("scenario")
    if scn is None:
        _err("compare: --scenario is needed (no run.json beside the SIL data)")
        return 2
    s = load_scenario(scn)
    win = None if a.window_days is None else int(round(a.window_days * 86400 / s.control.period_s))
    acc = report.accuracy(sil_log, ref, s, window_steps=win, tol=a.tol)
    if not acc.get("steps"):
        print(f"no comparison: {acc.get('note')}")
        return 1
    print(f"SIL vs reference over {acc['steps']} steps: max relative difference "
          f"{acc['max_rel']:.3g} (tolerance {a.tol:g}: "
          f"{'met' if acc['within_tol'] else 'NOT met'})")
    for k, v in acc["components"].items():
        print(f"  {k:7s} max |diff| {v['max_abs']:.3g}  scale {v['scale']:.3g}  "
              f"rel {v['max_rel']:.3g} at step {v['at_step']}")
    for k, v in (acc.get("commands") or {}).items():
        print(f"  command {k:9s} max |diff| {v['max_abs']:.3g}  rel {v['max_rel']:.3g}")
    return 0 if acc["within_tol"] else 1


def _args_compare(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", help="LCM log, or SIL run folder / run.npz")
    p.add_argument("b", help="LCM log (contents compared), or a reference .npz")
    p.add_argument("--scenario", default=None, help="scenario (default: from run.json)")
    p.add_argument("--tol", type=float, default=1e-6,
                   help="relative tolerance of SIL vs reference (default 1e-6)")
    p.add_argument("--window-days", type=float, default=None,
                   help="compare only the first D days (default: all common steps)")


# --- report -------------------------------------------------------------------------------------


def cmd_report(a: argparse.Namespace) -> int:
    """`report`: figures, summary.json and report.md of a run folder."""
    ref = None if a.reference == "none" else a.reference
    diag = True if a.diagnostics else (False if a.no_diagnostics else None)
    p = report.make_report(a.run_dir, reference=ref, window_days=a.window_days,
                           scenario=a.scenario, diagnostics=diag)
    print(p)
    return 0


def _args_report(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", help="run folder (run.json, run.npz or run.lcmlog)")
    p.add_argument("--reference", default="auto",
                   help="reference npz; 'auto' = RUN_DIR/reference.npz if present; 'none'")
    p.add_argument("--window-days", type=float, default=2.0,
                   help="window of the accuracy comparison (default 2 days)")
    p.add_argument("--scenario", default=None, help="scenario (default: from run.json)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--diagnostics", action="store_true",
                   help="divergence diagnostics even for a run that did not diverge")
    g.add_argument("--no-diagnostics", action="store_true", help="no divergence diagnostics")


# --- run-default --------------------------------------------------------------------------------


def cmd_run_default(a: argparse.Namespace) -> int:
    """`run-default`: full lockstep SIL run, reference over the window, report."""
    code, _out = pipeline.run_default(a.scenario, a.out, a.runs_dir, steps=a.steps,
                                      window_days=a.window_days, no_reference=a.no_reference,
                                      timeout_ms=a.timeout_ms, retries=a.retries,
                                      lcm_url=a.lcm_url, quiet=a.quiet, echo=a.echo,
                                      logger=a.logger)
    return code


def _args_run_default(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, help="scenario JSON file")
    p.add_argument("--runs-dir", default="runs", help="parent of the run folder (default runs)")
    p.add_argument("--out", default=None, help="run folder (default RUNS_DIR/<name>-<UTC time>)")
    p.add_argument("--steps", type=int, default=None,
                   help="control steps (default: the whole scenario)")
    p.add_argument("--window-days", type=float, default=2.0,
                   help="reference closed loop and accuracy window (default 2 days)")
    p.add_argument("--no-reference", action="store_true", help="skip the reference closed loop")
    p.add_argument("--timeout-ms", type=int, default=None, help="plant re-send timeout [ms]")
    p.add_argument("--retries", type=int, default=None, help="plant re-sends before exit 3")
    p.add_argument("--lcm-url", default=None, help="explicit LCM URL (see `run --help`)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--echo", action="store_true", help="copy the nodes' stderr to ours")
    p.add_argument("--logger", choices=("udp", "lcm-logger"), default="udp",
                   help="udp: the harness's socket logger (default); lcm-logger: the LCM tool")


# --- bryson -------------------------------------------------------------------------------------


def cmd_bryson(a: argparse.Namespace) -> int:
    """`bryson`: the weights of ctfsil.design.BRYSON_SCALES for a scenario's constants, and
    the physical lower bound on the thrust from its start."""
    s = load_scenario(a.scenario)
    print(design.bryson_table(s))
    b = design.thrust_lower_bound(s)
    print(f"\nunstable L2 eigenvalue {b.lam:.6f} (doubling {b.doubling_days:.3f} days); "
          f"mode at X0 {b.mode0:.6e}; least thrust per axis at t = 0: "
          f"{b.per_axis_N * 1e3:.4f} mN")
    return 0


def _args_bryson(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="harness/scenarios/paper-tuned.json",
                   help="scenario for the constants and the start (default paper-tuned.json)")


# --- registration -------------------------------------------------------------------------------

SUBCOMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Handler]] = {
    "run": ("one SIL run of a scenario (lockstep or paced) in a private network namespace",
            _args_run, cmd_run),
    "reference": ("the Python reference closed loop of a scenario (npz)", _args_reference,
                  cmd_reference),
    "compare": ("compare two logs' contents, or a SIL run with a reference closed loop",
                _args_compare, cmd_compare),
    "report": ("figures, summary.json and report.md of a run folder", _args_report, cmd_report),
    "run-default": ("full SIL run + reference window + report into runs/<name>-<UTC time>/",
                    _args_run_default, cmd_run_default),
    "bryson": ("the Bryson weights of the default design from their physical scales, and the "
               "thrust bound (docs/design.md)", _args_bryson, cmd_bryson),
    "study": ("the paper study of make run: paper.json and paper-tuned.json over LCM, the "
              "sweep and the controller comparison (docs/design.md)",
              study.args_study, study.cmd_study),
    "robustness": ("the tuning and held-out robustness sets alone (batch closed loops; the "
                   "study's exit status for them, docs/design.md)", study.args_robustness,
                   study.cmd_robustness),
    "claims": ("one ctf-batch closed loop of a scenario and its claims table, strict and "
               "physical verdicts (docs/claims.md)", study.args_claims, study.cmd_claims),
    "campaign": ("a Monte Carlo campaign of dispersed ctf-batch runs on Dask; `campaign rerun "
                 "RESULTS_DIR RUN_ID` re-runs one run alone (docs/montecarlo.md)",
                 campaign.args_campaign, campaign.cmd_campaign),
    "pil": ("processor-in-the-loop: a scenario with the flight software on the Cortex-M7 "
            "target in QEMU against its host SIL run; runs/pil-<UTC time>/summary.json "
            "(docs/pil.md)", pil.args_pil, pil.cmd_pil),
    "flood": ("the load test: lockstep and paced runs with a flooder of garbage on the bus "
              "(docs/robustness.md, Load); OUT/flood.json, flood.md", flood.args_flood,
              flood.cmd_flood),
}


def _guarded(fn: Handler) -> Handler:
    """The handler with the harness's own errors turned into one line and an exit status:
    no network namespace or a missing program (2), Ctrl-C (130). Scenario errors are left
    to the caller (ctfsil.__main__ prints them and returns 2)."""
    def run(a: argparse.Namespace) -> int:
        try:
            return fn(a)
        except (NetnsError, FileNotFoundError) as e:
            _err(f"ctfsil {a.command}: {e}")
            return 2
        except KeyboardInterrupt:
            _err(f"ctfsil {a.command}: interrupted; the run's processes were stopped")
            return 130

    run.__doc__ = fn.__doc__
    run.__name__ = fn.__name__
    return run


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Adds run, reference, compare, report and run-default to `sub`; each parser gets
    `handler` and `func` (args -> exit status)."""
    for name, (help_text, add_args, fn) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=(fn.__doc__ or help_text))
        add_args(p)
        h = _guarded(fn)
        p.set_defaults(handler=h, func=h)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ctfsil.sil_cli",
                                 description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    add_commands(sub)
    a = ap.parse_args(argv)
    try:
        return a.handler(a)
    except ScenarioError as e:
        _err(str(e))
        return 2


if __name__ == "__main__":
    sys.exit(main())
