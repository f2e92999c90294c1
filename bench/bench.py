"""`make bench`: the performance figures of docs/performance.md.

Not part of `make test`. Writes bench/results.json and its tables bench/results.md (printed;
`--render` re-writes the tables from an existing results.json). Every figure comes
from this one run (ratios from the same run). Steps:

1. the state path: `ctf-batch run` of the default design, harness/scenarios/paper-tuned.json
   (--scenario for another; the paper-literal weights diverge after ~135 steps; the
   default design evaluates F_e about the target, docs/design.md) over the paper's length,
   54.6372 days = 472065 control steps, with the
   history of every 4th step (118017 states) - this is also the "paper-length batch run";
2. `ctf-bench steps` on that path: the flight-software step, the controller alone and the
   dense reference controller (every state, three passes: the first pass and the fastest
   of the three per state), two SDRE steps
   (BENCH_SDRE_N states evenly spread): the project's SDRE baseline ctf_gen_sdre (residual
   ~1e-12: Schur solves and Newton refinement) and a stripped one (a single scaled
   Hamiltonian Schur solve, residual up to ~1e-6); the flight step and the one-Schur SDRE
   step again in 50 alternating blocks (the paired ratio of the targets: both see the same
   machine load); the plant RK4 step (1e5 states);
3. the Python reference controller (harness/ctfsil/control.py, ReferenceController.control)
   on BENCH_PY_N states evenly spread;
4. callgrind instructions per call of the flight entry point ctf_app_update and of the
   SDRE step;
5. batch closed loop of 2 days (17280 steps), three runs: the median and the best steps/s,
   real-time factor;
6. lockstep SIL over LCM (ctf-sim + ctf-fsw in the private network namespace of
   ctfsil.netns) for BENCH_SIL_STEPS steps, and the raw LCM round trip (ctf-lcm-pingpong,
   same namespace set-up, same message size order) right after it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "py"))

from ctfsil import batch, logio, runstats, sil  # noqa: E402 - after the sys.path set-up
from ctfsil.scenario import load_scenario  # noqa: E402 - after the sys.path set-up
from ctfsil.netns import Proc, run_processes  # noqa: E402 - after the sys.path set-up

PAPER_DAYS = 54.6372


def stats_us(t: np.ndarray) -> dict:
    t = np.sort(np.asarray(t, dtype=float))
    return {"n": int(t.size), "median_us": float(np.median(t)),
            "p99_us": float(t[max(0, int(np.ceil(0.99 * t.size)) - 1)]),
            "max_us": float(t[-1]), "mean_us": float(t.mean())}


def run_json(argv: list[str], timeout: float = 1800) -> dict:
    r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"{argv[0]} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return json.loads(r.stdout)


def callgrind(bin_: Path, what: str, scn: Path, hist: Path, n: int, func: str,
              out: Path) -> dict:
    """Instructions per call of `func` (inclusive) over n calls, from callgrind's totals
    with collection switched on only inside `func`."""
    cg = out / f"callgrind.{what}.out"
    argv = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
            f"--toggle-collect={func}", str(bin_), "callgrind", "--scenario", str(scn),
            "--history", str(hist), "--what", what.split("_paper")[0], "--n", str(n)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=1800)
    if r.returncode != 0:
        raise RuntimeError(f"callgrind {what}: {r.stderr[-500:]}")
    total = None
    for line in cg.read_text().splitlines():
        if line.startswith("totals:") or line.startswith("summary:"):
            total = int(line.split()[1])
    if total is None:
        raise RuntimeError("callgrind: no totals line")
    return {"calls": n, "instructions": total, "instructions_per_call": total / n,
            "function": func, "out": str(cg)}


# the parts of the flight step whose inclusive cost the split reports (docs/performance.md §1)
SPLIT_FUNCS = ("ctf_thetad_step", "ctf_lyap_solve_qt_sym", "ctf_sdc_design_checked",
               "probe_residual", "ctf_la_mul_rows")
# the flight step's instruction budget and the SDRE ratio (docs/performance.md §1)
FSW_INSN_MAX = 60000
SDRE_RATIO_MIN = 20.0


def callgrind_split(cg: Path, calls: int, funcs: tuple[str, ...] = SPLIT_FUNCS) -> dict:
    """Inclusive instructions per flight step of each function in `funcs`, from
    `callgrind_annotate --inclusive=yes` of a callgrind output collected over `calls` steps."""
    r = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(cg)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"callgrind_annotate {cg}: {r.stderr[-500:]}")
    out: dict[str, float] = {}
    for line in r.stdout.splitlines():
        m = re.match(r"\s*([\d,]+)\s+(?:\([^)]*\)\s+)?\S*:(\w+)", line)
        if m and m.group(2) in funcs and m.group(2) not in out:
            out[m.group(2)] = int(m.group(1).replace(",", "")) / calls
    missing = [f for f in funcs if f not in out]
    if missing:
        raise RuntimeError(f"callgrind_annotate {cg}: no inclusive count for {missing}")
    return out


def python_reference(scn: Path, hist: dict, n: int) -> dict:
    from ctfsil.control import ReferenceController

    ctrl = ReferenceController(str(scn))
    idx = np.linspace(0, hist["records"] - 1, n).astype(int)
    t = []
    for k in idx:
        tau, X = float(hist["tau"][k]), np.array(hist["X"][k])
        t0 = time.perf_counter_ns()
        ctrl.control(tau, X)
        t.append((time.perf_counter_ns() - t0) / 1e3)
    # what a call is made of: Python-level function calls per step (cProfile, 20 states),
    # each with the interpreter's and numpy's per-call overhead (docs/performance.md §1)
    import cProfile  # noqa: PLC0415 - only this measurement needs it
    import pstats  # noqa: PLC0415 - only this measurement needs it

    prof = cProfile.Profile()
    prof.enable()
    for k in idx[:20]:
        ctrl.control(float(hist["tau"][k]), np.array(hist["X"][k]))
    prof.disable()
    out = stats_us(np.array(t))
    out["python_calls_per_step"] = pstats.Stats(prof).total_calls / min(20, len(idx))
    return out


def _pingpong(out: Path, n: int, cpus: str | None = None) -> tuple[dict, bool]:
    pp = sil.cpu_prefix(cpus) + [str(sil.binary("ctf-lcm-pingpong"))]
    procs = [Proc("echo", pp + ["echo", "--lcm-url", "{LCM_URL}"],
                  ready={"channel": "PP_READY", "timeout_s": 10.0}, grace_s=5.0),
             Proc("drive", pp + ["drive", "--lcm-url", "{LCM_URL}", "--n", str(n)],
                  main=True)]
    o = run_processes(procs, out, log_path=out / "pp.lcmlog", timeout_s=600)
    if not o.ok or o.procs["drive"].rc != 0:
        raise RuntimeError(f"ping-pong: {o.error} {o.procs.get('drive')}")
    return (json.loads(Path(o.procs["drive"].stdout_path).read_text().strip().splitlines()[-1]),
            o.isolated)


def pil_insn(scn: Path, out: Path, steps: int) -> dict:
    """The flight step on the emulated Cortex-M7 in the loop (`python -m ctfsil pil`,
    docs/pil.md): emulated instructions per ctf_app_update (QEMU -icount) over `steps` steps
    of the scenario's own closed loop, and whether its commands equal the host's."""
    r = subprocess.run([sys.executable, "-m", "ctfsil", "pil", "--scenario", str(scn), "--steps",
                        str(steps), "--out", str(out), "--quiet"], capture_output=True, text=True,
                       timeout=1800, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                           [str(REPO / "harness")] + sys.path)})
    summ = out / "summary.json"
    if not summ.exists():
        raise RuntimeError(f"ctfsil pil {scn.name}: exit {r.returncode}: {r.stderr[-500:]}")
    d = json.loads(summ.read_text())
    ins = d["insn_per_step"]
    return {"scenario": scn.name, "steps": ins["steps"], "median": ins["median"],
            "p99": ins["p99"], "max": ins["max"], "commands_equal_host": bool(d["ok"]),
            "max_rel_diff": float((d.get("max_rel_diff") or {}).get("overall", float("nan")))}


def _pingpong_hops(log: Path) -> tuple[float, float]:
    """Median one-way hops of the ping-pong from its log [us]: ping k -> pong k and pong k ->
    ping k + 1, by the logger's receive times (the kernel's: udp-logger, SO_TIMESTAMPNS). The
    SIL's are runstats.timing's state -> command and command -> next state, the same way."""
    raw = logio.read_raw(log, ["PP_PING", "PP_PONG"])
    ot, bt = raw["PP_PING"][1], raw["PP_PONG"][1]
    n = min(len(ot), len(bt)) - 1
    return float(np.median(bt[:n] - ot[:n])), float(np.median(ot[1:n + 1] - bt[:n]))


def _sil_hops(res: sil.RunResult, period_s: float) -> tuple[float, float]:
    t = runstats.timing(logio.read_log(res.log, run_id=res.run_id), {"mode": "lockstep"},
                        period_s)
    return (t["latency_state_to_command_us"]["median"],
            t["plant_step_command_to_next_state_us"]["median"])


def sil_vs_pingpong(scn: Path, out: Path, steps: int, pp_n: int, reps: int = 5,
                    cpus: str | None = None) -> dict:
    """`reps` pairs of (lockstep SIL run, raw ping-pong) back to back, both with the
    harness's logger listening as in a SIL run; the ratio of each pair, and the medians
    (the machine is shared: pairs taken close in time are compared)."""
    pairs = []
    period_s = float(json.loads(scn.read_text())["control"]["period_s"])
    for i in range(reps):
        res = sil.run(scn, out / f"sil{i}", steps=steps, timeout_s=1800, write_npz=False,
                      cpus=cpus)
        if res.status != "ok":
            raise RuntimeError(f"SIL run: {res.status}: {res.message}")
        wall = float(res.sim_summary["wall_s"]) if res.sim_summary else res.wall_s
        ppj, iso = _pingpong(out / f"pingpong{i}", pp_n, cpus)
        # the same loop without the truth message (ctf-sim --no-truth): what the third
        # message per step costs against the round trip's two
        nt = sil.run(scn, out / f"sil-no-truth{i}", steps=steps, timeout_s=1800,
                     write_npz=False, sim_args=["--no-truth"], cpus=cpus)
        if nt.status != "ok":
            raise RuntimeError(f"SIL run without truth: {nt.status}: {nt.message}")
        wall_nt = float(nt.sim_summary["wall_s"]) if nt.sim_summary else nt.wall_s
        sil_hops = _sil_hops(res, period_s)
        pp_hops = _pingpong_hops(out / f"pingpong{i}" / "pp.lcmlog")
        pairs.append({"sil_hops_us": sil_hops, "pingpong_hops_us": pp_hops,
                      "sil_steps_per_s": steps / wall, "sil_wall_s": wall,
                      "sil_no_truth_steps_per_s": steps / wall_nt,
                      "ratio_no_truth": steps / wall_nt / ppj["rate_hz"],
                      "pingpong_hz": ppj["rate_hz"], "ratio": steps / wall / ppj["rate_hz"],
                      "sil_isolated": res.isolated, "pingpong_isolated": iso,
                      "links": res.links})
    med = lambda k: float(np.median([p[k] for p in pairs]))  # noqa: E731 - a one-line local formula
    return {"sil_steps": steps, "pingpong_round_trips": pp_n, "pairs": pairs, "cpus": cpus,
            "sil_steps_per_s": med("sil_steps_per_s"), "sil_wall_s": med("sil_wall_s"),
            "pingpong_hz": med("pingpong_hz"), "sil_over_pingpong": med("ratio"),
            "sil_no_truth_steps_per_s": med("sil_no_truth_steps_per_s"),
            "sil_no_truth_over_pingpong": med("ratio_no_truth"),
            "sil_hops_us": [float(np.median([p["sil_hops_us"][j] for p in pairs]))
                            for j in (0, 1)],
            "pingpong_hops_us": [float(np.median([p["pingpong_hops_us"][j] for p in pairs]))
                                 for j in (0, 1)],
            "isolated": all(p["sil_isolated"] and p["pingpong_isolated"] for p in pairs)}


STEP_ROWS = (
    ("fsw_step", "θ–D flight step `ctf_app_update` (checks, modes, controller, residual check, "
                 "limits, charges)"),
    ("fsw_step_min_of_reps", "the same, fastest of 3 passes per state"),
    ("thetad_step", "θ–D controller alone `ctf_thetad_step`"),
    ("thetad_step_min_of_reps", "the same, fastest of 3 passes per state"),
    ("dense_thetad_step", "dense θ–D (the test reference, tests/oracle)"),
    ("dense_thetad_step_min_of_reps", "the same, fastest of 3 passes per state"),
    ("sdre_min_step", "SDRE, one scaled Hamiltonian Schur solve + law"),
    ("sdre_step", "SDRE, the ground tool's `ctf_gen_sdre` (+ Newton refinement) + law"),
    ("paired_fsw_step", "paired: the flight step `ctf_app_update`, in {blocks} blocks alternating "
                        "with the next row's"),
    ("paired_sdre_min_step", "paired: SDRE, one scaled Schur solve + law, in the same {blocks} "
                             "blocks"),
    ("python_step", "Python reference controller (numpy/scipy)"),
    ("plant_rk4", "plant RK4 sub-step `ctf_plant_rk4` (sim.rk4_step_s = {rk4} s)"),
)


def _load(res: dict, when: str) -> str:
    return ", ".join(f"{v:.2f}" for v in res["machine"][f"loadavg_1_5_15_{when}"])


def _sil_rows(sl: dict, where: str) -> list[str]:
    """results.md's rows of one sil_vs_pingpong measurement."""
    L = [f"| lockstep SIL over LCM, {where} ({sl['sil_steps']} steps, median of "
         f"{len(sl['pairs'])}) | {sl['sil_steps_per_s']:.0f} steps/s, real-time factor "
         f"{sl['real_time_factor']:.3g} |",
         f"| raw LCM round trip (ctf-lcm-pingpong, same namespace, logger and placement) | "
         f"{sl['pingpong_hz']:.0f} /s |",
         "| SIL / raw round trip (median of the pair ratios: "
         + ", ".join(f"{100 * p['ratio']:.0f} %" for p in sl["pairs"]) + f") | "
         f"**{100 * sl['sil_over_pingpong']:.0f} %** |",
         "| the same loop without its truth message (`ctf-sim --no-truth`) / raw round trip "
         "(median of: " + ", ".join(f"{100 * p['ratio_no_truth']:.0f} %" for p in sl["pairs"])
         + f") | {100 * sl['sil_no_truth_over_pingpong']:.0f} % |"]
    (a, b), (c, d) = sl["sil_hops_us"], sl["pingpong_hops_us"]
    L += [f"| one-way hops, median over the pairs (the logger's kernel receive times): SIL "
          f"state → command, command → next state | {a:.0f} µs, {b:.0f} µs (sum {a + b:.0f} µs) |",
          f"| the same for the round trip: ping → pong, pong → ping | {c:.0f} µs, {d:.0f} µs "
          f"(sum {c + d:.0f} µs; ratio of the sums {100 * (c + d) / (a + b):.0f} %) |"]
    return L


def render(res: dict) -> str:
    """bench/results.md: the tables of docs/performance.md from one results.json."""
    L = ["# make bench results", "",
         f"Written by `make bench` (bench/bench.py) with bench/results.json; scenario "
         f"`{res['scenario']}`; {res['machine']['nproc']} cores, load average (1, 5, 15 min) "
         f"{_load(res, 'start')} at the start and "
         f"{_load(res, 'end')} at the end. What each figure is: "
         f"docs/performance.md.", "",
         "## Steps (wall time, CLOCK_MONOTONIC per call)", "",
         "| step | n | median µs | p99 µs | max µs |", "|---|---:|---:|---:|---:|"]
    for k, name in STEP_ROWS:
        if k not in res:  # (a results.json written before the paired rows)
            continue
        d = res[k]
        name = name.format(rk4=f"{res.get('rk4_step_s', 1):g}", blocks=res.get("paired_blocks"))
        L.append(f"| {name} | {d['n']} | {d['median_us']:.3f} | {d['p99_us']:.3f} | "
                 f"{d['max_us']:.1f} |")
    r = res["ratios"]
    L += ["", f"Ratios of the medians to the flight step's: SDRE (one Schur solve) "
          f"{r['sdre_min_over_fsw_median']:.1f}×, SDRE (`ctf_gen_sdre`) "
          f"{r['sdre_refined_over_fsw_median']:.1f}×, Python {r['python_over_fsw_median']:.0f}×"
          + (f" (the Python step makes {res['python_step']['python_calls_per_step']:.0f} "
             f"Python-level function calls, cProfile)"
             if "python_calls_per_step" in res["python_step"] else "") + ". "
          + (f"Paired (the two steps in {res['paired_blocks']} alternating blocks on the same "
             f"states): SDRE (one Schur solve) / flight step "
             f"{r['sdre_min_over_fsw_paired_median']:.1f}× (ratio of the medians), "
             f"{r['sdre_min_over_fsw_paired_block_median']:.1f}× (median of the blocks' "
             f"ratios of medians). " if "sdre_min_over_fsw_paired_median" in r else "") +
          f"One-Schur SDRE: Riccati residual max {res['sdre_min_residual_max']:.1e}, U within "
          f"{res['sdre_min_vs_refined_U_rel_max']:.1e} of the refined one; mean Newton steps "
          f"of `ctf_gen_sdre` {res['sdre_newton_steps_mean']:.2f}.", "",
          "## Instructions per call (callgrind, collection inside the function only)", "",
          "| step | calls | instructions per call |", "|---|---:|---:|"]
    for k in ("callgrind_fsw", "callgrind_fsw_paper_table", "callgrind_dense",
              "callgrind_sdre_min", "callgrind_sdre"):
        if k not in res:
            continue
        d = res[k]
        what = f" ({d['table']})" if "table" in d else ""
        L.append(f"| `{d['function']}`{what} | {d['calls']} | {d['instructions_per_call']:.0f} |")
    fs = res["callgrind_fsw"]["instructions_per_call"]
    L += ["", f"By instructions: SDRE (one Schur solve) / flight step "
          f"{res['callgrind_sdre_min']['instructions_per_call'] / fs:.1f}×, `ctf_gen_sdre` / "
          f"flight step {res['callgrind_sdre']['instructions_per_call'] / fs:.1f}×, dense / "
          f"fast θ–D {res['callgrind_dense']['instructions_per_call'] / fs:.1f}×.", ""]
    if "pil" in res:
        L += ["On the target: `ctf_app_update` on the emulated Cortex-M7 in the loop (`python -m "
              "ctfsil pil`, QEMU mps2-an500, emulated instructions per update; docs/pil.md):", "",
              "| scenario (its own closed loop) | steps | median | p99 | max | commands equal "
              "the host's |", "|---|---:|---:|---:|---:|---|"]
        for r in res["pil"]:
            L.append(f"| {r['scenario']} | {r['steps']} | {r['median']} | {r['p99']} | "
                     f"{r['max']} | {'yes' if r['commands_equal_host'] else '**no**'} "
                     f"(max rel. difference {r['max_rel_diff']:.1e}) |")
        L.append("")
    if "callgrind_fsw_split" in res:
        L += ["Where the flight step's instructions go (inclusive counts per step):", "",
              "| function | instructions per step | share |", "|---|---:|---:|"]
        sp = res["callgrind_fsw_split"]
        for fn, v in sp.items():
            L.append(f"| `{fn}` | {v:.0f} | {100 * v / fs:.1f} % |")
        own = sp["ctf_thetad_step"] - sum(v for k, v in sp.items() if k != "ctf_thetad_step")
        L.append(f"| `ctf_thetad_step`'s own code and the rest of its callees | {own:.0f} | "
                 f"{100 * own / fs:.1f} % |")
        L.append(f"| outside `ctf_thetad_step` (checks, modes, limits, charges, health) | "
                 f"{fs - sp['ctf_thetad_step']:.0f} | "
                 f"{100 * (fs - sp['ctf_thetad_step']) / fs:.1f} % |")
        L.append("")
    bp, b2, sl = res["batch_paper_length"], res["batch_2days"], res["sil"]
    L += ["## Closed loop", "", "| figure | value |", "|---|---|",
          f"| batch, 2 days ({b2['steps']} steps), median of 3 runs | {b2['steps_per_s']:.0f} "
          f"steps/s (runs " + ", ".join(f"{v:.0f}" for v in b2["steps_per_s_runs"])
          + f"), real-time factor {b2['real_time_factor']:.3g} |",
          "| the same per second of CPU time the process got (user + system, "
          "includes its start-up) | "
          + (", ".join(f"{v:.0f}" for v in b2["steps_per_cpu_s_runs"]) + " steps/s"
             if "steps_per_cpu_s_runs" in b2 else "not measured") + " |",
          f"| batch, paper length ({bp['steps']} steps, history of every 4th step) | "
          f"{bp['wall_s']:.2f} s ({bp['steps_per_s']:.0f} steps/s), real-time factor "
          f"{bp['real_time_factor']:.3g} |",
          ]
    L += _sil_rows(sl, "both nodes of each loop on CPU " + str(sl["cpus"]))
    if "sil_unpinned" in res:
        L += _sil_rows(res["sil_unpinned"], "placed by the scheduler")
    L += ["",
          "## Targets", "", "| target | result |", "|---|---|"]
    for k, v in res["targets"].items():
        L.append(f"| {k} | {'met' if v else '**not met**'} |")
    L.append("")
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "bench" / "results.json"))
    ap.add_argument("--sdre-n", type=int, default=int(os.environ.get("BENCH_SDRE_N", 5000)))
    ap.add_argument("--py-n", type=int, default=int(os.environ.get("BENCH_PY_N", 2000)))
    # 10 000 steps (about a second of each loop) and 5 pairs: at 3000 steps and 3 pairs the
    # pair ratios spread over tens of per cent from scheduling alone
    ap.add_argument("--sil-steps", type=int, default=int(os.environ.get("BENCH_SIL_STEPS", 10000)))
    ap.add_argument("--pil-steps", type=int, default=int(os.environ.get("BENCH_PIL_STEPS", 1000)))
    ap.add_argument("--sil-reps", type=int, default=int(os.environ.get("BENCH_SIL_REPS", 5)))
    # both nodes of each loop on one CPU (the last this process may use), the SIL and the
    # round trip alike: unpinned, the same ping-pong binary ran at 21 or 38 us per hop from
    # one run to the next, by where the scheduler put its threads (docs/performance.md §2)
    ap.add_argument("--sil-cpus", default=os.environ.get(
        "BENCH_SIL_CPUS", str(max(os.sched_getaffinity(0)))))
    ap.add_argument("--cg-n", type=int, default=2000)
    ap.add_argument("--scenario", default=str(REPO / "harness" / "scenarios" / "paper-tuned.json"),
                    help="the scenario whose closed-loop path the steps are timed along "
                         "(default: the default design, paper-tuned.json)")
    ap.add_argument("--render", action="store_true",
                    help="only write the markdown of an existing --out file (bench/results.md)")
    a = ap.parse_args(argv)
    if a.render:
        res = json.loads(Path(a.out).read_text())
        Path(a.out).with_suffix(".md").write_text(render(res))
        print(f"wrote {Path(a.out).with_suffix('.md')}")
        return 0
    b = sil.build_dir() / "bin"
    work = Path(tempfile.mkdtemp(prefix="ctf-bench-"))
    scn = Path(a.scenario)
    res: dict = {"machine": {"cpu": platform.processor() or platform.machine(),
                             "nproc": os.cpu_count(), "python": platform.python_version(),
                             "loadavg_1_5_15_start": list(os.getloadavg())},
                 "scenario": str(scn.relative_to(REPO) if scn.is_absolute() and
                                 REPO in scn.parents else scn),
                 "rk4_step_s": json.loads(scn.read_text())["sim"]["rk4_step_s"]}
    # 1. the paper-length path (also the full-length batch figure)
    hist_p = work / "path.hist"
    full = batch.run(scn, sets=[f"sim.duration_days={PAPER_DAYS}"], history=hist_p, every=4,
                     timeout_s=1800)
    if full["returncode"] != 0:
        raise RuntimeError(f"ctf-batch: {full}")
    res["batch_paper_length"] = {k: full[k] for k in ("steps", "wall_s", "steps_per_s", "exit")}
    res["batch_paper_length"]["real_time_factor"] = full["t_s"] / full["wall_s"]
    hist = batch.read_history(hist_p)
    # 2. C step timings
    c = run_json([str(b / "ctf-bench"), "steps", "--scenario", str(scn), "--history",
                  str(hist_p), "--sdre-n", str(a.sdre_n), "--plant-n", "100000"])
    for k in ("fsw_step", "thetad_step", "dense_thetad_step", "fsw_step_min_of_reps",
              "thetad_step_min_of_reps", "dense_thetad_step_min_of_reps", "sdre_step",
              "sdre_min_step", "plant_rk4", "sdre_newton_steps_mean",
              "sdre_min_residual_max", "sdre_min_residual_mean", "sdre_min_vs_refined_U_rel_max",
              "paired_fsw_step", "paired_sdre_min_step", "paired_blocks",
              "paired_sdre_min_over_fsw_median", "paired_sdre_min_over_fsw_block_median"):
        res[k] = c[k]
    # 3. Python reference
    res["python_step"] = python_reference(scn, hist, a.py_n)
    fm = res["fsw_step"]["median_us"]
    res["ratios"] = {"sdre_min_over_fsw_median": res["sdre_min_step"]["median_us"] / fm,
                     # the same two steps timed in alternating blocks (ctf-bench --pair-blocks)
                     "sdre_min_over_fsw_paired_median": res["paired_sdre_min_over_fsw_median"],
                     "sdre_min_over_fsw_paired_block_median":
                         res["paired_sdre_min_over_fsw_block_median"],
                     "sdre_refined_over_fsw_median": res["sdre_step"]["median_us"] / fm,
                     "python_over_fsw_median": res["python_step"]["median_us"] / fm}
    # 4. callgrind
    res["callgrind_fsw"] = callgrind(b / "ctf-bench", "fsw", scn, hist_p, a.cg_n,
                                     "ctf_app_update", work)
    res["callgrind_fsw_split"] = callgrind_split(Path(res["callgrind_fsw"]["out"]), a.cg_n)
    # the same path with the paper.json table (its own closed loop leaves the model's domain
    # after ~135 steps, so its states are the default design's): the Moon SDC F, other weights
    paper_scn = REPO / "harness" / "scenarios" / "paper.json"
    res["callgrind_fsw_paper_table"] = callgrind(b / "ctf-bench", "fsw_paper", paper_scn, hist_p,
                                                 a.cg_n, "ctf_app_update", work)
    res["callgrind_fsw_paper_table"]["table"] = "paper.json table"
    res["callgrind_dense"] = callgrind(b / "ctf-bench", "dense", scn, hist_p, a.cg_n,
                                       "ctf_tref_thetad_step", work)
    res["callgrind_sdre"] = callgrind(b / "ctf-bench", "sdre", scn, hist_p, max(50, a.cg_n // 20),
                                      "ctf_gen_sdre", work)
    res["callgrind_sdre_min"] = callgrind(b / "ctf-bench", "sdre_min", scn, hist_p,
                                          max(50, a.cg_n // 20), "sdre_min_step", work)
    # 5. batch 2 days
    runs = []
    for _ in range(3):
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = batch.run(scn, sets=["sim.duration_days=2"])
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        # the CPU time the run got (user + system of the finished child): on a shared machine
        # the wall time also holds the time other processes had the core
        r["cpu_s"] = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
        runs.append(r)
    two = sorted(runs, key=lambda r: r["wall_s"])[1]  # the median of three runs
    res["batch_2days"] = {k: two[k] for k in ("steps", "wall_s", "steps_per_s", "exit")}
    res["batch_2days"]["real_time_factor"] = two["t_s"] / two["wall_s"]
    res["batch_2days"]["steps_per_s_runs"] = [r["steps_per_s"] for r in runs]
    res["batch_2days"]["steps_per_s_best"] = max(r["steps_per_s"] for r in runs)
    res["batch_2days"]["steps_per_cpu_s_runs"] = [r["steps"] / r["cpu_s"] for r in runs]
    # 5b. the same step on the target (PIL): paper-tuned's loop, and paper.json's own loop up
    # to its divergence guard (step 135; the host figure flies the paper.json table on the
    # paper-tuned path, which the target run cannot)
    res["pil"] = [pil_insn(scn, work / "pil-tuned", a.pil_steps),
                  pil_insn(REPO / "harness" / "scenarios" / "paper.json", work / "pil-paper", 130)]
    # 6. SIL vs raw LCM
    res["sil"] = sil_vs_pingpong(scn, work / "pinned", a.sil_steps, a.sil_steps,
                                 reps=a.sil_reps, cpus=a.sil_cpus)
    res["sil_unpinned"] = sil_vs_pingpong(scn, work / "unpinned", a.sil_steps, a.sil_steps,
                                          reps=a.sil_reps)
    period_s = load_scenario(scn).control.period_s  # simulated time per SIL step
    for k in ("sil", "sil_unpinned"):
        res[k]["real_time_factor"] = a.sil_steps * period_s / res[k]["sil_wall_s"]
    fs_insn = res["callgrind_fsw"]["instructions_per_call"]
    res["ratios"]["sdre_min_over_fsw_instructions"] = (
        res["callgrind_sdre_min"]["instructions_per_call"] / fs_insn)
    res["targets"] = {
        "fsw_insn_le_60000": fs_insn <= FSW_INSN_MAX,
        "fsw_insn_paper_table_le_60000":
            res["callgrind_fsw_paper_table"]["instructions_per_call"] <= FSW_INSN_MAX,
        "sdre_one_schur_insn_ratio_ge_20":
            res["ratios"]["sdre_min_over_fsw_instructions"] >= SDRE_RATIO_MIN,
        "fsw_median_le_5us": res["fsw_step"]["median_us"] <= 5.0,
        "fsw_median_fastest_of_3_le_5us": res["fsw_step_min_of_reps"]["median_us"] <= 5.0,
        "sdre_ratio_ge_20": res["ratios"]["sdre_refined_over_fsw_median"] >= 20.0,
        # by wall time in the same run: the paired measurement (both steps in alternating
        # blocks, so both see the same load of the shared machine)
        "sdre_one_schur_ratio_ge_20":
            res["ratios"]["sdre_min_over_fsw_paired_median"] >= SDRE_RATIO_MIN,
        "python_ratio_ge_1000": res["ratios"]["python_over_fsw_median"] >= 1000.0,
        "pil_insn_le_60000": all(r["median"] <= FSW_INSN_MAX and r["commands_equal_host"]
                                 for r in res["pil"]),
        "batch_ge_1e5_steps_per_s": res["batch_2days"]["steps_per_s"] >= 1e5,
        "paper_length_le_5s": res["batch_paper_length"]["wall_s"] <= 5.0,
        # both loops placed the same way (--sil-cpus); unpinned beside it
        "sil_ge_80pct_pingpong": res["sil"]["sil_over_pingpong"] >= 0.8,
        "sil_ge_80pct_pingpong_unpinned": res["sil_unpinned"]["sil_over_pingpong"] >= 0.8,
    }
    res["work_dir"] = str(work)
    res["machine"]["loadavg_1_5_15_end"] = list(os.getloadavg())
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    md = render(res)
    md_path = Path(a.out).with_suffix(".md")
    md_path.write_text(md)
    print(md)
    print(f"wrote {a.out} and {md_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
