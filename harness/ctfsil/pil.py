"""Processor-in-the-loop: a scenario over LCM with the flight software on the Cortex-M7 target
in QEMU, compared step by step with the host SIL run (docs/pil.md).

    python -m ctfsil pil [--scenario S] [--steps N] [--out DIR]      (`make pil`)

Runs the lockstep SIL run of S twice, with `ctf-fsw run` (host) and with `ctf-pil run` (the
target image build/arm/ctf-fsw-cm7.elf on qemu-system-arm -M mps2-an500), each in its own
private network namespace, and writes DIR/summary.json and DIR/summary.md:

- `max_rel_diff`: per command field and overall, the largest |pil - host| / max(|pil|, |host|)
  over the steps and components (0 where both are 0), and the same difference relative to
  the field's largest host magnitude (`max_rel_diff_scaled`); the discrete fields (flags,
  mode, reason, status) must be equal (`discrete_mismatches`);
- `nav` (a scenario with sensors): the same for the navigation filter's output (nav_t), each
  component's difference relative to its largest host magnitude, the discrete fields (status,
  reject_run, resets) and the filter's final health counters, which must be equal;
- `insn_per_step`: emulated instructions per ctf_app_update (median, p99, max) from the PIL
  node's final health message (health_t.insn_*), and the time they take at a stated clock and
  CPI (docs/pil.md §4);
- `footprint`: build/arm/footprint.json (`make fsw-arm`);
- wall time and real-time factor of both runs.
Exit status 0 when both runs ended normally and every discrete field (and the filter's
counters) agrees, 1 otherwise.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from . import sil
from .logio import LogData, read_log
from .pipeline import bar
from .scenario import load_scenario

# the command fields compared (command_t): reals, and the discrete ones that must agree
REAL_FIELDS = ("u", "thrust_N", "torque_Nm", "coulomb_N", "q_C")
DISCRETE_FIELDS = ("flags", "mode", "reason", "status")
# the filter's output compared (nav_t), and its counters in health_t
NAV_REAL_FIELDS = ("tau", "xhat", "p", "scale", "nis", "innov", "innov_sigma")
NAV_DISCRETE_FIELDS = ("status", "reject_run", "resets")
NAV_HEALTH_FIELDS = ("nav_accepted", "nav_rejected", "nav_unmatched_od", "nav_resets")
# time estimate of the instruction counts: an STM32F7-class Cortex-M7 clock, and the CPI
# range of a dual-issue M7 running double-precision code from TCM (docs/pil.md §4)
CLOCK_HZ = 216e6
CPI_NOMINAL = 1.0
CPI_RANGE = (0.7, 1.5)
DAY_STEPS = 8640  # one simulated day at the 10 s control period of the paper scenarios
MACHINE = "mps2-an500"
CPU = "cortex-m7"


def _by_seq(cmd: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Unique command seqs and the index of each one's last message (a re-send is answered
    with the same command, so any copy would do)."""
    seq = np.asarray(cmd["seq"])
    rev = seq[::-1]
    u, first_rev = np.unique(rev, return_index=True)
    return u, len(seq) - 1 - first_rev


Log = str | Path | LogData  # a run's log: its path, or the log already read


def _read(log: Log) -> LogData:
    return log if isinstance(log, LogData) else read_log(log)


def _diffs(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|x - y|, that relative to max(|x|, |y|) (0 where both are 0) and relative to the
    largest |y| of each component over the rows (0 where it is 0); rows are steps."""
    d = np.abs(x - y)
    m = np.maximum(np.abs(x), np.abs(y))
    rel = np.divide(d, m, out=np.zeros_like(d), where=m > 0)
    scale = np.max(np.abs(y), axis=0)
    scaled = np.divide(d, scale, out=np.zeros_like(d), where=scale > 0)
    return d, rel, scaled


def compare_commands(pil_log: Log, host_log: Log) -> dict[str, Any]:
    """Step-by-step comparison of the commands of two runs of one scenario (module doc)."""
    a, b = _read(pil_log).command, _read(host_log).command
    sa, ia = _by_seq(a)
    sb, ib = _by_seq(b)
    if len(sa) != len(sb) or not np.array_equal(sa, sb):
        common = np.intersect1d(sa, sb)
        raise RuntimeError(f"the runs answered different steps: {len(sa)} vs {len(sb)} "
                           f"commands, {len(common)} in common")
    out: dict[str, Any] = {"steps_compared": int(len(sa)), "max_rel_diff": {},
                           "max_rel_diff_scaled": {}, "max_abs_diff": {},
                           "discrete_mismatches": {}, "worst": {}}
    for f in REAL_FIELDS:
        x = np.asarray(a[f], dtype=float)[ia].reshape(len(ia), -1)
        y = np.asarray(b[f], dtype=float)[ib].reshape(len(ib), -1)
        d, rel, scaled = _diffs(x, y)
        k = np.unravel_index(int(np.argmax(rel)), rel.shape)
        out["max_rel_diff"][f] = float(rel.max())
        out["max_rel_diff_scaled"][f] = float(scaled.max())
        out["max_abs_diff"][f] = float(d.max())
        out["worst"][f] = {"seq": int(sa[k[0]]), "component": int(k[1]),
                           "pil": float(x[k]), "host": float(y[k])}
    for f in DISCRETE_FIELDS:
        out["discrete_mismatches"][f] = int(np.sum(np.asarray(a[f])[ia] != np.asarray(b[f])[ib]))
    out["max_rel_diff"]["overall"] = max(out["max_rel_diff"][f] for f in REAL_FIELDS)
    out["max_rel_diff_scaled"]["overall"] = max(out["max_rel_diff_scaled"][f]
                                                for f in REAL_FIELDS)
    return out


def compare_nav(pil_log: Log, host_log: Log) -> dict[str, Any] | None:
    """Step-by-step comparison of the navigation filter's output (nav_t) of two runs, or None
    when neither run flew the filter: per real field the largest |pil - host| relative to
    that component's largest host magnitude over the run (`max_rel_diff_scaled`; components
    are of very different sizes, and a covariance entry can pass through zero), the discrete
    fields' mismatches, and the filter's final health counters of each run."""
    la, lb = _read(pil_log), _read(host_log)
    a, b = la.nav, lb.nav
    sa, sb = np.asarray(a.get("state_seq", [])), np.asarray(b.get("state_seq", []))
    if sa.size == 0 and sb.size == 0:
        return None
    if not np.array_equal(sa, sb):
        raise RuntimeError(f"the runs' filters ran on different steps: {sa.size} vs {sb.size} "
                           f"nav messages, {np.intersect1d(sa, sb).size} in common")
    out: dict[str, Any] = {"steps_compared": int(sa.size), "max_rel_diff_scaled": {},
                           "max_abs_diff": {}, "discrete_mismatches": {}, "health": {}}
    for f in NAV_REAL_FIELDS:
        x = np.asarray(a[f], dtype=float).reshape(sa.size, -1)
        y = np.asarray(b[f], dtype=float).reshape(sb.size, -1)
        d, _rel, scaled = _diffs(x, y)
        out["max_rel_diff_scaled"][f] = float(scaled.max())
        out["max_abs_diff"][f] = float(d.max())
    for f in NAV_DISCRETE_FIELDS:
        x, y = np.asarray(a[f]).reshape(sa.size, -1), np.asarray(b[f]).reshape(sb.size, -1)
        out["discrete_mismatches"][f] = int(np.sum(np.any(x != y, axis=1)))
    out["max_rel_diff_scaled"]["overall"] = max(out["max_rel_diff_scaled"][f]
                                                for f in NAV_REAL_FIELDS)
    for k, log in (("pil", la), ("host", lb)):
        out["health"][k] = {f: np.asarray(log.health[f])[-1].tolist() for f in NAV_HEALTH_FIELDS}
    return out


def final_health(log: Log) -> dict[str, int]:
    """The last health message's fields (the FINAL one after END_OF_RUN) as ints."""
    h = _read(log).health
    if len(h["seq"]) == 0:
        where = "the log" if isinstance(log, LogData) else str(log)
        raise RuntimeError(f"{where}: no health message")
    return {k: int(np.asarray(v)[-1]) for k, v in h.items() if np.asarray(v).ndim == 1
            and np.issubdtype(np.asarray(v).dtype, np.integer)}


def insn_summary(health: dict[str, int]) -> dict[str, Any]:
    """insn_per_step of summary.json from a health message, with the time estimate."""
    med, p99, mx = health["insn_median"], health["insn_p99"], health["insn_max"]
    per = {"steps": health["insn_steps"], "median": med, "p99": p99, "max": mx,
           "unit": "emulated instructions (QEMU -icount), not cycles"}
    per["time_estimate"] = {
        "clock_hz": CLOCK_HZ, "cpi": CPI_NOMINAL, "cpi_range": list(CPI_RANGE),
        "median_us": med * CPI_NOMINAL / CLOCK_HZ * 1e6,
        "max_us": mx * CPI_NOMINAL / CLOCK_HZ * 1e6,
        "max_us_range": [mx * c / CLOCK_HZ * 1e6 for c in CPI_RANGE],
    }
    return per


def qemu_version(qemu: str = "qemu-system-arm") -> str:
    r = subprocess.run([qemu, "--version"], capture_output=True, text=True, timeout=30)
    return r.stdout.splitlines()[0].strip() if r.returncode == 0 and r.stdout else "unknown"


def _period_s(scenario: str) -> float:
    """The control period of the scenario (the table's period_s)."""
    return float(load_scenario(scenario).control.period_s)


def args_pil(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="harness/scenarios/paper-tuned.json")
    p.add_argument("--steps", type=int, default=DAY_STEPS,
                   help=f"control steps (default {DAY_STEPS}: one simulated day)")
    p.add_argument("--out", default=None, help="output folder (default runs/pil-<UTC time>)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _run(label: str, scenario: str, out: Path, steps: int, fsw: str,
         quiet: bool) -> sil.RunResult:
    b = bar(label, quiet)
    try:
        return sil.run(scenario, out, steps=steps, progress=b, fsw=fsw)
    finally:
        if b is not None:
            b.close()


def cmd_pil(a: argparse.Namespace) -> int:
    """`pil`: the PIL run of a scenario against its host SIL run (module doc)."""
    ts = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = Path(a.out) if a.out else Path("runs") / f"pil-{ts}"
    out.mkdir(parents=True, exist_ok=True)
    pil_res = _run("PIL", a.scenario, out / "pil", a.steps, "pil", a.quiet)
    host_res = _run("SIL", a.scenario, out / "host", a.steps, "host", a.quiet)
    summary: dict[str, Any] = {
        "scenario": str(a.scenario), "steps": int(a.steps),
        "target": {"emulator": qemu_version(), "program": "qemu-system-arm",
                   "machine": MACHINE, "cpu": CPU,
                   "image": str(sil.build_dir() / "arm" / "ctf-fsw-cm7.elf"),
                   "icount": "shift=6,sleep=off (64 ns of virtual time per instruction)"},
        "runs": {"pil": {"status": pil_res.status, "message": pil_res.message,
                         "wall_s": pil_res.wall_s, "dir": str(out / "pil")},
                 "host": {"status": host_res.status, "message": host_res.message,
                          "wall_s": host_res.wall_s, "dir": str(out / "host")}},
    }
    ok = pil_res.status == "ok" and host_res.status == "ok"
    if ok:
        pil_log, host_log = read_log(pil_res.log), read_log(host_res.log)  # each read once
        cmp = compare_commands(pil_log, host_log)
        summary.update(cmp)
        h = final_health(pil_log)
        summary["insn_per_step"] = insn_summary(h)
        period = _period_s(a.scenario)
        sim_s = a.steps * period
        for k, r in (("pil", pil_res), ("host", host_res)):
            summary["runs"][k]["real_time_factor"] = sim_s / r.wall_s
        summary["simulated_s"] = sim_s
        ok = all(v == 0 for v in cmp["discrete_mismatches"].values()) and \
            cmp["steps_compared"] == a.steps
        nav = compare_nav(pil_log, host_log)
        summary["nav"] = nav
        if nav is not None:
            ok = ok and all(v == 0 for v in nav["discrete_mismatches"].values()) and \
                nav["health"]["pil"] == nav["health"]["host"]
    fp = sil.build_dir() / "arm" / "footprint.json"
    if fp.exists():
        f = json.loads(fp.read_text())
        summary["footprint"] = {k: f[k] for k in ("text_bytes", "rodata_bytes", "data_bytes",
                                                  "bss_bytes", "ram_static_bytes",
                                                  "stack_worst_bytes", "heap_symbols")}
        summary["footprint"]["table_bytes"] = f["sections"].get(".table", 0)
    else:
        summary["footprint"] = None
    summary["ok"] = bool(ok)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    (out / "summary.md").write_text(render(summary))
    print(render(summary))
    print(f"pil: wrote {out / 'summary.json'}")
    return 0 if ok else 1


def render(s: dict[str, Any]) -> str:
    """summary.md: the summary as a short table."""
    t = s["target"]
    lines = [f"# PIL run of {s['scenario']}, {s['steps']} steps", "",
             f"Target: {t['emulator']}, -M {t['machine']} -cpu {t['cpu']}, -icount {t['icount']}",
             ""]
    for k, r in s["runs"].items():
        rtf = r.get("real_time_factor")
        lines.append(f"- {k}: {r['status']} ({r['message']}), {r['wall_s']:.1f} s wall"
                     + (f", real-time factor {rtf:.0f}" if rtf else ""))
    if "max_rel_diff" in s:
        lines += ["", f"Commands compared step by step: {s['steps_compared']}", "",
                  "| field | max rel diff | max diff / field scale | max abs diff |",
                  "|---|---|---|---|"]
        for f in REAL_FIELDS:
            lines.append(f"| {f} | {s['max_rel_diff'][f]:.3g} | "
                         f"{s['max_rel_diff_scaled'][f]:.3g} | {s['max_abs_diff'][f]:.3g} |")
        lines.append(f"| overall | {s['max_rel_diff']['overall']:.3g} | "
                     f"{s['max_rel_diff_scaled']['overall']:.3g} | |")
        lines += ["", "Discrete fields differing: " + ", ".join(
            f"{k} {v}" for k, v in s["discrete_mismatches"].items())]
        i = s["insn_per_step"]
        e = i["time_estimate"]
        lines += ["", f"Emulated instructions per ctf_app_update ({i['steps']} steps): median "
                  f"{i['median']}, p99 {i['p99']}, max {i['max']}; at {e['clock_hz'] / 1e6:.0f} "
                  f"MHz and CPI {e['cpi']}: median {e['median_us']:.0f} us, max "
                  f"{e['max_us']:.0f} us (CPI {e['cpi_range'][0]}..{e['cpi_range'][1]}: "
                  f"{e['max_us_range'][0]:.0f}..{e['max_us_range'][1]:.0f} us)"]
    n = s.get("nav")
    if n:
        lines += ["", f"Navigation filter output (nav_t) compared step by step: "
                  f"{n['steps_compared']}", "",
                  "| field | max diff / component scale | max abs diff |", "|---|---|---|"]
        for k in NAV_REAL_FIELDS:
            lines.append(f"| {k} | {n['max_rel_diff_scaled'][k]:.3g} | "
                         f"{n['max_abs_diff'][k]:.3g} |")
        lines += ["", "Discrete fields differing: " + ", ".join(
            f"{k} {v}" for k, v in n["discrete_mismatches"].items()),
            "", "Filter counters (final health): " + "; ".join(
                f"{k} {n['health'][k]}" for k in ("pil", "host"))]
    f = s.get("footprint")
    if f:
        lines += ["", f"Footprint: .text {f['text_bytes']} B, .rodata {f['rodata_bytes']} B "
                  f"(table {f['table_bytes']} B), .data + .bss {f['ram_static_bytes']} B, "
                  f"stack {f['stack_worst_bytes']} B, heap symbols {f['heap_symbols'] or 'none'}"]
    lines.append(f"\nVerdict: {'ok' if s['ok'] else 'FAILED'}")
    return "\n".join(lines) + "\n"
