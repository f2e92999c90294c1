"""The truth error of the plant's RK4 sub-step (docs/performance.md §2).

Runs the closed loop of a scenario (`ctf-batch run`, default the default design
harness/scenarios/paper-tuned.json) with sim.rk4_step_s = h for each h of --steps (the
control period fixed), keeps every control step's state, and writes bench/rk4_step.json:
for each h, per state component, max over the run of |X_h - X_ref| / max|X_ref| against the
finest step h_ref = min(--steps) (the estimate of the integration error of X_h: RK4's
global error is O(h^4), so that of X_ref is (h_ref/h)^4 of X_h's when truncation dominates).
What the differences measure when they are all of one size whatever h: the rounding of the
state updates, not the truncation (the truncation is then below it).

    PYTHONPATH=harness CTF_BUILD=build .venv/bin/python bench/rk4_step.py [--days D] \
        [--steps 0.5,1,2.5,5]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

from ctfsil import batch  # noqa: E402 - PYTHONPATH=harness (make bench sets it up the same way)

NAMES = ("x", "y", "z", "alpha", "beta", "eps", "x'", "y'", "z'", "alpha'", "beta'", "eps'")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "harness" / "scenarios" / "paper-tuned.json"))
    ap.add_argument("--days", type=float, default=54.6372, help="run length (default: the paper's)")
    ap.add_argument("--steps", default="0.5,1,2.5,5",
                    help="the RK4 sub-steps h [s], comma-separated")
    ap.add_argument("--out", default=str(REPO / "bench" / "rk4_step.json"))
    a = ap.parse_args(argv)
    steps = sorted(float(v) for v in a.steps.split(","))
    work = Path(tempfile.mkdtemp(prefix="ctf-rk4-"))
    X: dict[float, np.ndarray] = {}
    runs = {}
    for h in steps:
        hist = work / f"h{h:g}.hist"
        r = batch.run(a.scenario, sets=[f"sim.duration_days={a.days!r}", f"sim.rk4_step_s={h!r}"],
                      history=hist, every=1, timeout_s=3600)
        if r["returncode"] != 0:
            raise RuntimeError(f"ctf-batch with rk4_step_s = {h}: {r}")
        X[h] = np.asarray(batch.read_history(hist)["X"], dtype=float)
        runs[f"{h:g}"] = {"steps": r["steps"], "exit": r["exit"], "wall_s": r["wall_s"]}
    ref = X[steps[0]]
    scale = np.max(np.abs(ref), axis=0)
    res: dict = {"scenario": str(Path(a.scenario).resolve().relative_to(REPO)), "days": a.days,
                 "h_ref_s": steps[0], "runs": runs, "max_rel_diff_vs_ref": {}}
    for h in steps[1:]:
        d = np.max(np.abs(X[h] - ref), axis=0) / scale
        res["max_rel_diff_vs_ref"][f"{h:g}"] = {n: float(v) for n, v in zip(NAMES, d)}
        print(f"h = {h:g} s vs {steps[0]:g} s: max relative difference "
              + ", ".join(f"{n} {v:.2g}" for n, v in zip(NAMES, d)))
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
