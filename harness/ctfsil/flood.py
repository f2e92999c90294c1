"""The load test of docs/robustness.md ("Load"): runs of a scenario with a flooder on the bus.

    python -m ctfsil flood [--scenario S] [--days 2] [--rate 12000] [--paced-steps 600]
                           [--out runs/flood-UTC]

1. a clean lockstep run of `days`;
2. the same run with the flooder (ctfsil.flooder: random bytes, wrong fingerprints, right
   fingerprints with a wrong CRC, valid messages of old sequence numbers, on CTF_STATE and
   CTF_COMMAND) publishing at `rate`; its state, command and truth messages must equal the
   clean run's field for field (logio.first_content_difference);
3. a paced run at `speed` x real time for `paced_steps` steps under the same flood: no
   overruns.
Writes OUT/flood.json and OUT/flood.md; exit 0 iff the flood reached 10 000 messages per
second in both runs, the lockstep run is identical and the paced run has no overrun.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import logio, sil
from .netns import Proc
from .paths import REPO
from .scenario import load_scenario

RATE_MIN_HZ = 10_000.0  # the load a run must hold (docs/robustness.md, "Load")
DEFAULT_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned.json"


def flooder_proc(run_id: int, rate: float, seed: int = 1) -> Proc:
    """The flooder as a process of a run's namespace, ended (SIGTERM) when the run ends."""
    return Proc("flooder", [sys.executable, "-m", "ctfsil.flooder", "--lcm-url", "{LCM_URL}",
                            "--truth-url", "{TRUTH_URL}", "--run-id", str(run_id),
                            "--rate", f"{rate:g}", "--seed", str(seed)],
                ready={"delay_s": 0.3}, grace_s=0.5)


def flooder_report(res: sil.RunResult) -> dict[str, Any]:
    """The flooder's JSON line (its stdout) of a run."""
    p = Path(res.out_dir) / "flooder.stdout"
    lines = p.read_text().strip().splitlines() if p.exists() else []
    if not lines:
        raise RuntimeError(f"the flooder of {res.out_dir} reported nothing")
    return json.loads(lines[-1])


@dataclass
class FloodResult:
    steps: int
    rate_requested_hz: float
    lockstep: dict[str, Any]
    paced: dict[str, Any]

    @property
    def ok(self) -> bool:
        return bool(self.lockstep["identical"] and self.paced["overruns"] == 0 and
                    self.lockstep["flood"]["rate_hz"] >= RATE_MIN_HZ and
                    self.paced["flood"]["rate_hz"] >= RATE_MIN_HZ and self.paced["ok"])


def _counts(res: sil.RunResult, log: logio.LogData) -> dict[str, Any]:
    return {"status": res.status, "message": res.message, "fsw": res.fsw_summary,
            "sim": res.sim_summary, "log_corrupt": dict(log.corrupt),
            "log_other_run": dict(log.other_run)}


def run_flood(scenario: str | Path, out: str | Path, *, steps: int, rate: float,
              paced_steps: int, speed: float = 100.0, realtime: int | None = None
              ) -> FloodResult:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clean = sil.run(scenario, out / "clean", steps=steps)
    if not clean.ok:
        raise RuntimeError(f"clean run: {clean.status}: {clean.message}")
    rid = 0x5EED_F100D
    flooded = sil.run(scenario, out / "lockstep", steps=steps, run_id=rid,
                      extra=[flooder_proc(rid, rate)])
    la, lb = logio.load_npz(clean.npz), logio.load_npz(flooded.npz)
    diff = logio.first_content_difference(la, lb) if flooded.ok else flooded.message
    lock = {"ok": flooded.ok, "identical": flooded.ok and diff is None, "difference": diff,
            "flood": flooder_report(flooded), **_counts(flooded, lb)}
    rid2 = rid + 1
    paced = sil.run(scenario, out / "paced", steps=paced_steps, speed=speed, run_id=rid2,
                    realtime=realtime, extra=[flooder_proc(rid2, rate, seed=2)])
    lp = logio.load_npz(paced.npz)
    pc = {"ok": paced.ok, "speed": speed, "steps": paced_steps,
          "overruns": (paced.fsw_summary or {}).get("overruns"),
          "deadline_slips": (paced.fsw_summary or {}).get("deadline_slips"),
          "stale_inputs": (paced.fsw_summary or {}).get("stale_inputs"),
          "flood": flooder_report(paced), **_counts(paced, lp)}
    return FloodResult(steps=steps, rate_requested_hz=rate, lockstep=lock, paced=pc)


def write(fr: FloodResult, out: str | Path, scenario: str | Path) -> tuple[Path, Path]:
    out = Path(out)
    js = out / "flood.json"
    js.write_text(json.dumps({"scenario": str(scenario), "steps": fr.steps,
                              "rate_requested_hz": fr.rate_requested_hz,
                              "lockstep": fr.lockstep, "paced": fr.paced, "ok": fr.ok},
                             indent=1, default=str))
    L, P = fr.lockstep, fr.paced
    md = out / "flood.md"
    md.write_text("\n".join([
        "# Load test: a flooder on the bus", "",
        f"Scenario {Path(scenario).name}; `python -m ctfsil flood` (harness/ctfsil/flood.py).",
        "",
        "| run | flood rate [msg/s] | per kind | result |", "|---|---|---|---|",
        f"| lockstep, {fr.steps} steps | {L['flood']['rate_hz']:.0f} | {L['flood']['per_kind']} | "
        f"{'identical to the clean run' if L['identical'] else 'DIFFERS: ' + str(L['difference'])}"
        f"; flight node: {L['fsw']} |",
        f"| paced {P['speed']:g}x, {P['steps']} steps | {P['flood']['rate_hz']:.0f} | "
        f"{P['flood']['per_kind']} | overruns {P['overruns']}, deadline slips "
        f"{P['deadline_slips']}, stale inputs {P['stale_inputs']} |", "",
        f"Verdict: {'held' if fr.ok else 'NOT held'} (criterion: flood >= {RATE_MIN_HZ:.0f} "
        "msg/s, lockstep identical, paced without overrun).", ""]))
    return js, md


def args_flood(p: Any) -> None:
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO))
    p.add_argument("--days", type=float, default=2.0, help="length of the lockstep runs")
    p.add_argument("--rate", type=float, default=12000.0,
                   help="messages per second the flooder aims at (the criterion is 10 000)")
    p.add_argument("--paced-steps", type=int, default=600,
                   help="steps of the paced run (default 600: one minute at 100x)")
    p.add_argument("--speed", type=float, default=100.0)
    p.add_argument("--realtime", type=int, default=None, metavar="PRIO",
                   help="both nodes under SCHED_FIFO PRIO (as the paced tests)")
    p.add_argument("--out", default=None, help="default runs/flood-<UTC time>")


def cmd_flood(a: Any) -> int:
    """The load test (docs/robustness.md, "Load"): a clean and a flooded lockstep run that must
    be identical, and a flooded paced run that must have no overrun; OUT/flood.json, flood.md.
    Exit 0 iff held."""
    s = load_scenario(a.scenario)
    out = Path(a.out or REPO / "runs" / time.strftime("flood-%Y%m%dT%H%M%SZ", time.gmtime()))
    steps = int(round(a.days * 86400.0 / s.control.period_s))
    fr = run_flood(a.scenario, out, steps=steps, rate=a.rate, paced_steps=a.paced_steps,
                   speed=a.speed, realtime=a.realtime)
    js, md = write(fr, out, a.scenario)
    print(md.read_text())
    print(f"wrote {js} and {md}")
    return 0 if fr.ok else 1
