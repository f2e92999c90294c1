"""Command line of the harness: ``python -m ctfsil SUB-COMMAND ...``.

Sub-commands register themselves in `COMMANDS` (name -> (help, add_arguments, run)); `run`
receives the parsed arguments and returns the exit status. Exit status 2 is a usage or
scenario error (one line on stderr), as for the C programs.

    propagate   the reference plant (docs/model.md) integrated with DOP853 from a scenario's
                initial state, zero thrust, torques and charges; prints `tau` and the 12
                states (%.17g) at the end (and every --every-s seconds), optionally plots.
    replay      a run's recorded states through the current flight software, every command
                and mode diffed against the recorded ones (ctfsil.replay, docs/tools.md §4).
    export-mcap a run's LCM log as RUN_DIR/run.mcap for Foxglove (ctfsil.mcap_export,
                docs/tools.md §3).
    spy         lcm-spy with the project's types on a paced run in a private network
                namespace, or on a given LCM URL (ctfsil.spy, docs/tools.md §1; make spy).
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import numpy as np

from . import figures, mcap_export, model, replay, sil_cli, spy
from .model import PlantParams
from .scenario import ScenarioError, load_scenario

AddArgs = Callable[[argparse.ArgumentParser], None]
Run = Callable[[argparse.Namespace], int]
COMMANDS: dict[str, tuple[str, AddArgs, Run]] = {}


def command(name: str, help_text: str, add_arguments: AddArgs) -> Callable[[Run], Run]:
    """Decorator registering a sub-command."""
    def deco(fn: Run) -> Run:
        COMMANDS[name] = (help_text, add_arguments, fn)
        return fn
    return deco


def _fmt(v: float) -> str:
    return "%.17g" % v


# --- propagate ---------------------------------------------------------------------------------


def _propagate_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scenario", required=True, help="scenario JSON file")
    ap.add_argument("--duration-s", type=float, default=None,
                    help="length [s] (default: the scenario's sim.duration_days)")
    ap.add_argument("--no-srp", action="store_true", help="switch SRP off")
    ap.add_argument("--rtol", type=float, default=1e-12, help="DOP853 relative tolerance")
    ap.add_argument("--every-s", type=float, default=None,
                    help="also print a line every this many seconds")
    ap.add_argument("--plot", metavar="FILE.png", default=None, help="plot the trajectory")


@command("propagate", "reference free propagation of a scenario (DOP853)", _propagate_args)
def _propagate(a: argparse.Namespace) -> int:
    s = load_scenario(a.scenario)
    p = model.PlantParams.from_scenario(s)
    X0 = model.initial_state(p, s)
    T = a.duration_s if a.duration_s is not None else s.sim.duration_days * 86400.0
    if not T > 0:
        raise ValueError(f"--duration-s {T}: expected a duration > 0")
    tau_end = p.omega * T
    srp = p.srp_enabled and not a.no_srp
    if a.every_s is not None and not a.every_s > 0:
        raise ValueError(f"--every-s {a.every_s}: expected a period > 0")
    printed = np.array([tau_end])
    if a.every_s:
        printed = np.union1d(np.arange(0.0, tau_end, p.omega * a.every_s), printed)
    grid = np.union1d(printed, np.linspace(0.0, tau_end, 401)) if a.plot else printed
    sol = model.propagate(p, X0, tau_end, srp=srp, rtol=a.rtol, t_eval=grid)
    for i in np.flatnonzero(np.isin(sol.t, printed)):
        print(" ".join(_fmt(v) for v in [sol.t[i], *sol.y[:, i]]))
    if a.plot:
        _plot_trajectory(p, sol.t, sol.y, a.plot, f"{a.scenario} (SRP {'on' if srp else 'off'})")
    return 0


def _plot_trajectory(p: object, tau: np.ndarray, Y: np.ndarray, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    assert isinstance(p, PlantParams)
    t_h = figures.hours(tau / p.omega / 86400.0)  # the log-time axis (figures.log_time)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    km = p.l / 1e3
    for i, lab in enumerate(("X - X_L2", "Y", "Z")):
        ax[0, 0].plot(t_h, (Y[i] - (p.x_l2 if i == 0 else 0.0)) * km, label=lab)
    figures.log_time(ax[0, 0], t_h)
    ax[0, 0].set(ylabel="position of C from L2 [km]")
    ax[0, 0].legend()
    ax[0, 1].plot((Y[0] - p.x_l2) * km, Y[1] * km)
    ax[0, 1].plot([0.0], [0.0], "k+")
    ax[0, 1].set(xlabel="X - X_L2 [km]", ylabel="Y [km]", title="C in the XY plane")
    ax[1, 0].plot(t_h, Y[3], label="alpha")
    ax[1, 0].plot(t_h, Y[4], label="beta")
    figures.log_time(ax[1, 0], t_h)
    ax[1, 0].set(ylabel="[rad]")
    ax[1, 0].legend()
    ax[1, 1].plot(t_h, Y[5] * p.l)
    figures.log_time(ax[1, 1], t_h)
    ax[1, 1].set(ylabel="Ld [m]")
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- replay, export-mcap (docs/tools.md) ---------------------------------------------------------


@command("replay", "replay a run's recorded states through the current flight software and "
         "diff every command and mode (exit 0 identical, 1 different, 2 bad input)",
         replay.add_arguments)
def _replay(a: argparse.Namespace) -> int:
    return replay.main(a)


def _export_mcap_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (run.lcmlog)")
    ap.add_argument("--out", default=None, help="output file (default RUN_DIR/run.mcap)")
    ap.add_argument("--scenario", default=None,
                    help="the run's scenario, for the physical-units channel (default: "
                         "run.json's)")


@command("export-mcap", "write a run's LCM log as RUN_DIR/run.mcap (JSON messages with "
         "schemas, for Foxglove)", _export_mcap_args)
def _export_mcap(a: argparse.Namespace) -> int:
    return mcap_export.main(a)


@command("spy", "lcm-spy with the project's types: on a paced run in a private network "
         "namespace, or on --lcm-url URL (make spy)", spy.add_arguments)
def _spy(a: argparse.Namespace) -> int:
    return spy.main(a)


# --- dispatch ----------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ctfsil",
                                 description="Coulomb tether formation SIL harness")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (help_text, add_arguments, _run) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        add_arguments(sp)
    sil_cli.add_commands(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    run = getattr(args, "handler", None) or COMMANDS[args.command][2]
    try:
        return run(args)
    except ScenarioError as e:
        print(e, file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"ctfsil {args.command}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
