"""One scenario end to end, as library functions: the SIL run, the reference closed loop over
a window, the report (`run_default`, what `make run SCENARIO=...` and the study call), and the
pieces the command line shares with it (ctfsil.sil_cli is its command-line face).

    code, out = run_default("harness/scenarios/paper-tuned.json", window_days=2.0)
"""

from __future__ import annotations

import datetime as _dt
import json
import shutil
from pathlib import Path
from typing import Any, Mapping, Sequence

from . import closedloop, report, sil
from .progress import ProgressBar
from .scenario import load_scenario

__all__ = ["bar", "faults_arg", "sil_run", "print_run", "exit_status", "default_out",
           "reference", "run_default"]


def bar(label: str, quiet: bool) -> ProgressBar | None:
    return None if quiet else ProgressBar(label)


def faults_arg(text: str | None) -> dict | None:
    """A fault-injection specification: a JSON object, or a file holding one."""
    if text is None:
        return None
    p = Path(text)
    doc = json.loads(p.read_text() if not text.lstrip().startswith("{") and p.exists() else text)
    if not isinstance(doc, dict):
        raise ValueError("--faults: expected a JSON object")
    return doc


def sil_run(scenario: str, out: Path, *, quiet: bool = False, speed: float | None = None,
            lcm_url: str | None = None, steps: int | None = None,
            timeout_ms: int | None = None, retries: int | None = None,
            slow_us: int | None = None, sim_args: Sequence[str] = (),
            fsw_args: Sequence[str] = (), timeout_s: float | None = None, echo: bool = False,
            logger: str = "udp", faults: Mapping[str, Any] | None = None,
            restart_fsw_at: int | None = None, restart_sim_at: int | None = None,
            valgrind: bool = False, fsw: str = "host") -> sil.RunResult:
    """One SIL run (ctfsil.sil.run) with a progress bar unless quiet; fsw: the flight node
    (ctfsil.sil.run)."""
    b = bar("SIL", quiet)
    try:
        return sil.run(scenario, out, speed=speed, lcm_url=lcm_url, steps=steps,
                       timeout_ms=timeout_ms, retries=retries, slow_us=slow_us,
                       sim_args=list(sim_args), fsw_args=list(fsw_args), progress=b,
                       timeout_s=timeout_s, echo_stderr=echo, logger=logger,
                       faults=dict(faults) if faults is not None else None,
                       restart_fsw_at_step=restart_fsw_at, restart_sim_at_step=restart_sim_at,
                       valgrind=valgrind, fsw=fsw)
    finally:
        if b is not None:
            b.close()


def print_run(res: sil.RunResult) -> None:
    print(f"SIL run {res.out_dir}: {res.status} ({res.message}); ctf-sim exit {res.sim_rc}, "
          f"ctf-fsw exit {res.fsw_rc}; {res.wall_s:.1f} s wall; messages {res.counts}")
    if res.faults:
        for ch, f in res.faults.items():
            print(f"  faults {ch}: " + ", ".join(f"{k} {v}" for k, v in f.items()))
    if res.restarted:
        print(f"  restarted: {', '.join(res.restarted)}")
    if res.status not in ("ok",):
        for line in res.sim_stderr_tail[-5:]:
            print(f"  ctf-sim: {line}")
        for line in res.fsw_stderr_tail[-5:]:
            print(f"  ctf-fsw: {line}")
    if res.error:
        print(f"  error: {res.error}")


def exit_status(res: sil.RunResult) -> int:
    """0 for a normal end, else the plant's exit status (3 lost commands, 4 divergence guard,
    2 bad input), else 1."""
    if res.status == "ok":
        return 0
    return res.sim_rc if isinstance(res.sim_rc, int) and res.sim_rc > 0 else 1


def default_out(scenario: str, runs_dir: str = "runs") -> Path:
    ts = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return Path(runs_dir) / f"{Path(scenario).stem}-{ts}"


def reference(scenario: str, out: Path, steps: int, integrator: str = "rk4",
              plant: str = "fast", rtol: float = 1e-12, quiet: bool = False
              ) -> closedloop.ClosedLoopResult:
    """The Python reference closed loop of a scenario over `steps`, saved to `out` (npz)."""
    b = bar("reference", quiet)
    try:
        r = closedloop.run_closed_loop(scenario, steps=steps, integrator=integrator,
                                       plant=plant, rtol=rtol, progress=b)
    finally:
        if b is not None:
            b.close()
    r.save(out)
    return r


def run_default(scenario: str, out: str | Path | None = None, runs_dir: str = "runs", *,
                steps: int | None = None, window_days: float = 2.0,
                no_reference: bool = False, timeout_ms: int | None = None,
                retries: int | None = None, lcm_url: str | None = None, quiet: bool = False,
                echo: bool = False, logger: str = "udp") -> tuple[int, Path]:
    """The full lockstep SIL run of a scenario, the reference closed loop over the first
    `window_days` (or the steps the run made, if fewer), and the report, into `out` (default
    RUNS_DIR/<scenario>-<UTC time>). Returns (exit status, run folder): 0 when the run ended
    normally or at its divergence guard (the report then explains it), else exit_status."""
    s = load_scenario(scenario)
    folder = Path(out) if out else default_out(scenario, runs_dir)
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy2(scenario, folder / "scenario.json")
    print(f"run folder: {folder}")
    res = sil_run(scenario, folder, quiet=quiet, steps=steps, timeout_ms=timeout_ms,
                  retries=retries, lcm_url=lcm_url, echo=echo, logger=logger)
    print_run(res)
    done = res.sim_summary["steps"] if res.sim_summary else None
    if s.has_sensors and not no_reference:
        print("reference closed loop: not run (the scenario has sensors; the report's "
              "accuracy section says why)")
    elif not no_reference:
        win = int(round(window_days * 86400.0 / s.control.period_s))
        planned = steps if steps is not None else int(round(
            s.sim.duration_days * 86400.0 / s.control.period_s))
        n = min(win, planned)
        if done is not None and done < n:
            n = done  # the SIL run ended early (guard): the reference over the same steps
        try:
            r = reference(scenario, folder / "reference.npz", n, quiet=quiet)
            print(f"reference closed loop: {r.status} after {r.steps} steps, {r.wall_s:.1f} s")
        except Exception as e:  # noqa: BLE001 - any failure: the report says there is no reference
            print(f"reference closed loop not available: {type(e).__name__}: {e}")
            (folder / "reference-error.txt").write_text(f"{type(e).__name__}: {e}\n")
    p = report.make_report(folder, reference="auto", window_days=window_days)
    print(p)
    return (0 if res.status in ("ok", "guard") else exit_status(res)), folder
