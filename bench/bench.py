"""`make bench`: the performance figures of docs/performance.md.

Not part of `make test`. Prints a table and writes bench/results.json. Every figure comes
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
   Hamiltonian Schur solve, residual up to ~1e-6); the plant RK4 step (1e5 states);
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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "py"))

from ctfsil import batch, sil  # noqa: E402
from ctfsil.netns import Proc, run_processes  # noqa: E402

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
            "--history", str(hist), "--what", what, "--n", str(n)]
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
            "function": func}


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
    return stats_us(np.array(t))


def _pingpong(out: Path, n: int) -> tuple[dict, bool]:
    pp = str(sil.binary("ctf-lcm-pingpong"))
    procs = [Proc("echo", [pp, "echo", "--lcm-url", "{LCM_URL}"],
                  ready={"channel": "PP_READY", "timeout_s": 10.0}, grace_s=5.0),
             Proc("drive", [pp, "drive", "--lcm-url", "{LCM_URL}", "--n", str(n)],
                  main=True)]
    o = run_processes(procs, out, log_path=out / "pp.lcmlog", timeout_s=600)
    if not o.ok or o.procs["drive"].rc != 0:
        raise RuntimeError(f"ping-pong: {o.error} {o.procs.get('drive')}")
    return (json.loads(Path(o.procs["drive"].stdout_path).read_text().strip().splitlines()[-1]),
            o.isolated)


def sil_vs_pingpong(scn: Path, out: Path, steps: int, pp_n: int, reps: int = 3) -> dict:
    """`reps` pairs of (lockstep SIL run, raw ping-pong) back to back, both with the
    harness's logger listening as in a SIL run; the ratio of each pair, and the medians
    (the machine is shared: pairs taken close in time are compared)."""
    pairs = []
    for i in range(reps):
        res = sil.run(scn, out / f"sil{i}", steps=steps, timeout_s=1800, write_npz=False)
        if res.status != "ok":
            raise RuntimeError(f"SIL run: {res.status}: {res.message}")
        wall = float(res.sim_summary["wall_s"]) if res.sim_summary else res.wall_s
        ppj, iso = _pingpong(out / f"pingpong{i}", pp_n)
        pairs.append({"sil_steps_per_s": steps / wall, "sil_wall_s": wall,
                      "pingpong_hz": ppj["rate_hz"], "ratio": steps / wall / ppj["rate_hz"],
                      "sil_isolated": res.isolated, "pingpong_isolated": iso,
                      "links": res.links})
    med = lambda k: float(np.median([p[k] for p in pairs]))  # noqa: E731
    return {"sil_steps": steps, "pingpong_round_trips": pp_n, "pairs": pairs,
            "sil_steps_per_s": med("sil_steps_per_s"), "sil_wall_s": med("sil_wall_s"),
            "pingpong_hz": med("pingpong_hz"), "sil_over_pingpong": med("ratio"),
            "isolated": all(p["sil_isolated"] and p["pingpong_isolated"] for p in pairs)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "bench" / "results.json"))
    ap.add_argument("--sdre-n", type=int, default=int(os.environ.get("BENCH_SDRE_N", 5000)))
    ap.add_argument("--py-n", type=int, default=int(os.environ.get("BENCH_PY_N", 2000)))
    ap.add_argument("--sil-steps", type=int, default=int(os.environ.get("BENCH_SIL_STEPS", 3000)))
    ap.add_argument("--cg-n", type=int, default=2000)
    ap.add_argument("--scenario", default=str(REPO / "harness" / "scenarios" / "paper-tuned.json"),
                    help="the scenario whose closed-loop path the steps are timed along "
                         "(default: the default design, paper-tuned.json)")
    a = ap.parse_args(argv)
    b = sil.build_dir() / "bin"
    work = Path(tempfile.mkdtemp(prefix="ctf-bench-"))
    scn = Path(a.scenario)
    res: dict = {"machine": {"cpu": platform.processor() or platform.machine(),
                             "nproc": os.cpu_count(), "python": platform.python_version(),
                             "loadavg_1_5_15_start": list(os.getloadavg())},
                 "scenario": str(scn.relative_to(REPO) if scn.is_absolute() and
                                 REPO in scn.parents else scn)}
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
              "thetad_step_min_of_reps", "dense_thetad_step_min_of_reps", "sdre_step", "sdre_min_step", "plant_rk4", "sdre_newton_steps_mean",
              "sdre_min_residual_max", "sdre_min_residual_mean", "sdre_min_vs_refined_U_rel_max"):
        res[k] = c[k]
    # 3. Python reference
    res["python_step"] = python_reference(scn, hist, a.py_n)
    fm = res["fsw_step"]["median_us"]
    res["ratios"] = {"sdre_min_over_fsw_median": res["sdre_min_step"]["median_us"] / fm,
                     "sdre_refined_over_fsw_median": res["sdre_step"]["median_us"] / fm,
                     "python_over_fsw_median": res["python_step"]["median_us"] / fm}
    # 4. callgrind
    res["callgrind_fsw"] = callgrind(b / "ctf-bench", "fsw", scn, hist_p, a.cg_n, "ctf_app_update", work)
    res["callgrind_dense"] = callgrind(b / "ctf-bench", "dense", scn, hist_p, a.cg_n,
                                       "ctf_tref_thetad_step", work)
    res["callgrind_sdre"] = callgrind(b / "ctf-bench", "sdre", scn, hist_p, max(50, a.cg_n // 20),
                                      "ctf_gen_sdre", work)
    res["callgrind_sdre_min"] = callgrind(b / "ctf-bench", "sdre_min", scn, hist_p,
                                          max(50, a.cg_n // 20), "sdre_min_step", work)
    # 5. batch 2 days
    runs = [batch.run(scn, sets=["sim.duration_days=2"]) for _ in range(3)]
    two = sorted(runs, key=lambda r: r["wall_s"])[1]  # the median of three runs
    res["batch_2days"] = {k: two[k] for k in ("steps", "wall_s", "steps_per_s", "exit")}
    res["batch_2days"]["real_time_factor"] = two["t_s"] / two["wall_s"]
    res["batch_2days"]["steps_per_s_runs"] = [r["steps_per_s"] for r in runs]
    res["batch_2days"]["steps_per_s_best"] = max(r["steps_per_s"] for r in runs)
    # 6. SIL vs raw LCM
    res["sil"] = sil_vs_pingpong(scn, work, a.sil_steps, a.sil_steps)
    res["sil"]["real_time_factor"] = a.sil_steps * 10.0 / res["sil"]["sil_wall_s"]
    res["targets"] = {
        "fsw_median_le_5us": res["fsw_step"]["median_us"] <= 5.0,
        "fsw_median_fastest_of_3_le_5us": res["fsw_step_min_of_reps"]["median_us"] <= 5.0,
        "sdre_ratio_ge_20": res["ratios"]["sdre_refined_over_fsw_median"] >= 20.0,
        "sdre_one_schur_ratio_ge_20": res["ratios"]["sdre_min_over_fsw_median"] >= 20.0,
        "python_ratio_ge_1000": res["ratios"]["python_over_fsw_median"] >= 1000.0,
        "batch_ge_1e5_steps_per_s": res["batch_2days"]["steps_per_s"] >= 1e5,
        "paper_length_le_10s": res["batch_paper_length"]["wall_s"] <= 10.0,
        "sil_ge_80pct_pingpong": res["sil"]["sil_over_pingpong"] >= 0.8,
    }
    res["work_dir"] = str(work)
    res["machine"]["loadavg_1_5_15_end"] = list(os.getloadavg())
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    f, s, p, pl = res["fsw_step"], res["sdre_step"], res["python_step"], res["plant_rk4"]
    rows = [
        ("theta-D flight step (ctf_app_update)", f),
        ("  the same, fastest of 3 passes per state", res["fsw_step_min_of_reps"]),
        ("theta-D controller (ctf_thetad_step)", res["thetad_step"]),
        ("dense theta-D (pre-issue-7 reference)", res["dense_thetad_step"]),
        ("  the same, fastest of 3 passes per state", res["dense_thetad_step_min_of_reps"]),
        ("SDRE step, one scaled Schur solve", res["sdre_min_step"]),
        ("SDRE step, ground tool (+ Newton)", s),
        ("Python reference controller", p),
        ("plant RK4 step (one 1 s sub-step)", pl),
    ]
    print(f"{'step':40s} {'n':>7s} {'median us':>10s} {'p99 us':>10s} {'max us':>10s}")
    for name, d in rows:
        print(f"{name:40s} {d['n']:7d} {d['median_us']:10.3f} {d['p99_us']:10.3f} {d['max_us']:10.1f}")
    r = res["ratios"]
    print(f"ratios (median): SDRE (one Schur solve) / theta-D {r['sdre_min_over_fsw_median']:.1f}x, "
          f"SDRE (ground tool) / theta-D {r['sdre_refined_over_fsw_median']:.1f}x, "
          f"Python / theta-D {r['python_over_fsw_median']:.0f}x")
    print(f"  (one-Schur SDRE: Riccati residual max {res['sdre_min_residual_max']:.1e}, U within "
          f"{res['sdre_min_vs_refined_U_rel_max']:.1e} of the refined one)")
    print(f"callgrind: ctf_app_update {res['callgrind_fsw']['instructions_per_call']:.0f} instr/step, "
          f"dense theta-D {res['callgrind_dense']['instructions_per_call']:.0f} instr/step, "
          f"SDRE one Schur {res['callgrind_sdre_min']['instructions_per_call']:.0f} instr/step, "
          f"SDRE ground tool {res['callgrind_sdre']['instructions_per_call']:.0f} instr/step "
          f"(mean Newton steps {res['sdre_newton_steps_mean']:.2f})")
    bp, b2 = res["batch_paper_length"], res["batch_2days"]
    print(f"batch closed loop (2 days, {b2['steps']} steps, median of 3 runs): "
          f"{b2['steps_per_s']:.0f} steps/s (best {b2['steps_per_s_best']:.0f}), "
          f"real-time factor {b2['real_time_factor']:.3g}")
    print(f"batch paper length ({bp['steps']} steps, 54.6 days, history every 4th step): "
          f"{bp['wall_s']:.2f} s, real-time factor {bp['real_time_factor']:.3g}")
    sl = res["sil"]
    print(f"lockstep SIL over LCM ({sl['sil_steps']} steps, median of {len(sl['pairs'])}): "
          f"{sl['sil_steps_per_s']:.0f} steps/s (real-time factor {sl['real_time_factor']:.3g}); "
          f"raw LCM round trip {sl['pingpong_hz']:.0f}/s; SIL / raw = "
          f"{100 * sl['sil_over_pingpong']:.0f} % (pairs: "
          + ", ".join(f"{100 * p['ratio']:.0f} %" for p in sl["pairs"]) + ")")
    print("targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in res["targets"].items()))
    print(f"load average (1, 5, 15 min) at start {res['machine']['loadavg_1_5_15_start']}, "
          f"at end {res['machine']['loadavg_1_5_15_end']} on {res['machine']['nproc']} cores")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
