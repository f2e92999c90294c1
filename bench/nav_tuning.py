"""The onboard filter's tuning and its robustness (docs/navigation.md §3.5).

Each case is one `ctf-batch run` of a scenario (default harness/scenarios/paper-tuned-nav.json)
with overrides (K=V as ctf-batch's --set, applied to a copy of the file), its filter history
(--nav-history) and truth (--history) every N steps, and the statistics of the report's
navigation section (ctfsil.navstats.section: the window starts one OD interval after the
first accepted OD update). The criterion is the page's §4,
never tuned: the NEES of the 12 states inside the chi-square(12) 95 % band on about 95 % of the
window's steps, the NIS time averages inside their chi-square(m N)/N bands.

  tune:   the TUNING case (seed 1, default noise) with candidate `nav` settings given as
          --case NAME='K=V;K=V' (none: the defaults of config/ctf_nav_defaults.h);
  grid:   the TUNING case with the candidates of tuning_grid (the exploration of §3.5);
  robust: the cases NOT used for tuning (seeds 2 and 3, the noise sweep x0.5, x3, x10 of
          ctfsil.design.NOISE_SWEEP, dispersed starts with nav.p0_sigma to match) with the
          defaults; writes JSON and a markdown table.

  PYTHONPATH=harness:build/gen/py CTF_BUILD=build .venv/bin/python bench/nav_tuning.py \
      robust --days 54.6372 --every 60 --out bench/nav_tuning
  (and `grid ... --out bench/nav_tuning_grid`)
"""

from __future__ import annotations

import argparse
import copy
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "harness"))

from ctfsil import batch, navstats, paths, scenario  # noqa: E402 - after the sys.path set-up

NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
NOISE_FACTORS = (0.5, 3.0, 10.0)  # ctfsil.design.NOISE_SWEEP's factors other than x1


def _noise_sets(k: float) -> list[str]:
    """Every sensor sigma scaled by k (ctfsil.design.NOISE_SWEEP)."""
    d = scenario.nav_defaults()
    od = [d["OD_SIGMA_POS_M"] * k] * 3 + [d["OD_SIGMA_VEL_MPS"] * k] * 3
    return [f"sensors.od.sigma={json.dumps(od)}",
            f"sensors.range.sigma={json.dumps([d['RANGE_SIGMA_M'] * k])}",
            f"sensors.angles.sigma={json.dumps([d['ANGLES_SIGMA_RAD'] * k] * 2)}"]


def _dispersed_sets(doc: dict[str, Any], k: float,
                    sign: float) -> tuple[list[str], list[str]]:
    """A start off the nominal by about k p0_sigma of the defaults in the measured states:
    the true initial position of C moved by k km per axis, alpha, beta by k 1e-3 rad, Ld by
    k cm, the velocity by k mm/s (docs/navigation.md §3.5 table), and nav.p0_sigma set to
    k times the defaults so the filter's initial covariance matches the dispersion. Returns
    the plant's overrides and the table's (the filter starts from the nominal X0)."""
    d = scenario.nav_defaults()
    ini = doc["initial"]
    dpos = [v + sign * k * d["P0_POS_M"] / 1e3 * s for v, s in zip(ini["dpos_km"], (1, -1, 1))]
    vel = [v + sign * k * d["P0_VEL_MPS"] * s for v, s in zip(ini["vel_mps"], (1, 1, -1))]
    p0 = [k * v for v in scenario.Nav().p0_sigma[:12]] + list(scenario.Nav().p0_sigma[12:])
    plant = [f"initial.dpos_km={json.dumps(dpos)}",
             f"initial.alpha={ini['alpha'] + sign * k * d['P0_ANGLE_RAD']!r}",
             f"initial.beta={ini['beta'] - sign * k * d['P0_ANGLE_RAD']!r}",
             f"initial.Ld_m={ini['Ld_m'] + sign * k * d['P0_EPS_M']!r}",
             f"initial.vel_mps={json.dumps(vel)}"]
    return plant, [f"nav.p0_sigma={json.dumps(p0)}"]


def _apply(doc: dict[str, Any], sets: list[str]) -> dict[str, Any]:
    """A copy of the scenario with `K=V` overrides (V JSON; "scale:K" multiplies, as
    ctfsil.design.apply_overrides); objects missing on the path (the `nav` section) are made."""
    out = copy.deepcopy(doc)
    for kv in sets:
        path, raw = kv.split("=", 1)
        keys = path.split(".")
        cur = out
        for k in keys[:-1]:
            cur = cur.setdefault(k, {})
        if raw.startswith("scale:"):
            f = float(raw[len("scale:"):])
            old = cur[keys[-1]]
            cur[keys[-1]] = [float(v) * f for v in old] if isinstance(old, list) \
                else float(old) * f
        else:
            cur[keys[-1]] = json.loads(raw)
    return out


def evaluate(name: str, sets: list[str], days: float, every: int,
             scn: Path = NAV_SCENARIO, table_sets: list[str] | None = None) -> dict[str, Any]:
    """One case: run, then the navigation section's NEES, NIS and error statistics. With
    `table_sets` the flight software's table is generated (ctf-gen) from the scenario with
    those overrides instead of `sets`: the plant flies `sets` (e.g. a dispersed true start)
    while the filter starts from the table's nominal X0 (docs/navigation.md §3.2)."""
    base = json.loads(scn.read_text())
    dur = [f"sim.duration_days={days!r}"]
    doc = _apply(base, [*dur, *sets])
    tdoc = doc if table_sets is None else _apply(base, [*dur, *table_sets])
    with tempfile.TemporaryDirectory(prefix="navtune-") as tmp:
        f, ft = Path(tmp) / "scenario.json", Path(tmp) / "table-scenario.json"
        f.write_text(json.dumps(doc))
        ft.write_text(json.dumps(tdoc))
        table = Path(tmp) / "table.bin"
        gen_bin = str(paths.binary("ctf-gen"))
        subprocess.run([gen_bin, "--scenario", str(ft), "--out", str(table), "--quiet"],
                       capture_output=True, text=True, check=True)
        h, nh, m = Path(tmp) / "h", Path(tmp) / "n", Path(tmp) / "m.json"
        res = batch.run(f, table=table, history=h, nav_history=nh, every=every,
                        metrics_json=m, timeout_s=None)
        if res["returncode"] != 0:
            return {"case": name, "sets": sets, "error": res["stderr"][-400:]}
        hist = batch.read_history(h)
        nrec = batch.read_nav_history(nh)
        metrics = json.loads(m.read_text())
        gen = subprocess.run([gen_bin, "--scenario", str(ft), "--nav-json"],
                             capture_output=True, text=True, check=True)
    block = json.loads(gen.stdout)
    H = navstats.from_records(nrec, scale=np.asarray(block["p0_sigma"], float))
    sec = navstats.section(H, hist["X"], hist["l_m"], hist["omega"], block["od_interval"])
    nis = {r["group"]: r for r in sec["nis"]}
    err = sec["errors"]
    return {"case": name, "sets": sets, "days": days, "every": every,
            "window_days": [sec["window"]["start_days"], sec["window"]["end_days"]],
            "nees_inside": sec["nees"]["fraction_inside"], "nees_mean": sec["nees"]["mean"],
            "nees_median": sec["nees"]["median"], "nees_max": sec["nees"]["max"],
            "nis_mean": {g: r.get("mean") for g, r in nis.items()},
            "nis_inside": {g: r.get("mean_inside") for g, r in nis.items()},
            "nis_band": {g: r.get("band") for g, r in nis.items()},
            "rms_over_sigma": {e["component"]: e["rms"] / e["sigma_mean"] for e in err},
            "rejected": [g["rejected"] for g in sec["gates"]],
            "resets": sec["resets"], "safe_steps": metrics.get("safe_steps"),
            "hold_steps": metrics.get("hold_steps"), "exit": metrics.get("exit")}


Case = tuple[str, list[str], "list[str] | None"]


def robust_cases() -> list[Case]:
    """The cases not used for tuning (docs/navigation.md §3.5): name, the plant's overrides,
    the table's (None: the same)."""
    doc = json.loads(NAV_SCENARIO.read_text())
    cases: list[Case] = [("tuning: seed 1", [], None)]
    cases += [(f"seed {s}", [f"sensors.seed={s}"], None) for s in (2, 3)]
    cases += [(f"noise x{k:g}", _noise_sets(k), None) for k in NOISE_FACTORS]
    for k, sign in ((3.0, 1.0), (10.0, -1.0)):
        plant, table = _dispersed_sets(doc, k, sign)
        cases.append((f"dispersed start {k:g} sigma ({'+' if sign > 0 else '-'})", plant,
                      table))
    return cases


def tuning_grid() -> list[Case]:
    """The TUNING case (seed 1) with the candidates of docs/navigation.md §3.5: tau_a of a
    day, a week, 1 / ws (ws = omega - omega_B, docs/model.md §5), 30 days, 2 / (ws^2 T_od),
    1 / omega_B; at the last-but-one also q / 100 and sigma_a x 1.5 (with the acceleration
    entries of p0_sigma, which are sigma_a)."""
    doc = json.loads(NAV_SCENARIO.read_text())
    ws = doc["omega"] - doc["omega_B"]
    t_od = scenario.nav_defaults()["OD_INTERVAL_S"]
    derived = 2.0 / (ws * ws * t_od)
    taus = [("1 day", 86400.0), ("7 days", 604800.0), ("1 / ws", 1.0 / ws),
            ("30 days", 2592000.0), ("2 / (ws^2 T_od)", derived),
            ("1 / omega_B", 1.0 / doc["omega_B"])]
    cases: list[Case] = [(f"tau_a = {n} ({t / 86400:.3g} d)", [f"nav.tau_a_s={t!r}"], None)
                         for n, t in taus]
    nav = scenario.Nav()
    q = [v / 100.0 for v in nav.q]
    sa = [v * 1.5 for v in nav.sigma_a]
    cases.append(("2 / (ws^2 T_od), q / 100", [f"nav.tau_a_s={derived!r}",
                                               f"nav.q={json.dumps(q)}"], None))
    cases.append(("2 / (ws^2 T_od), sigma_a x 1.5",
                  [f"nav.tau_a_s={derived!r}", f"nav.sigma_a={json.dumps(sa)}",
                   f"nav.p0_sigma={json.dumps(list(nav.p0_sigma[:12]) + sa)}"], None))
    return cases


def markdown(rows: list[dict[str, Any]]) -> str:
    L = ["| case | window (days) | NEES inside [4.404, 23.34] | NEES mean | NIS mean OD / range "
         "/ angles | all NIS means in band | rates' rms / sigma |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            L.append(f"| {r['case']} | run failed: {r['error'][-80:]!r} | | | | | |")
            continue
        nm = r["nis_mean"]
        rates = [r["rms_over_sigma"][c] for c in ("x'", "y'", "z'", "alpha'", "beta'", "eps'")]
        L.append(f"| {r['case']} | {r['window_days'][0]:.3g}-{r['window_days'][1]:.3g} | "
                 f"{100 * r['nees_inside']:.1f} % | {r['nees_mean']:.2f} | "
                 f"{nm['od']:.2f} / {nm['range']:.3f} / {nm['angles']:.3f} | "
                 f"{'yes' if all(r['nis_inside'].values()) else 'no'} | "
                 f"{min(rates):.2f}-{max(rates):.2f} |")
    return "\n".join(L) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("tune", "grid", "robust"))
    ap.add_argument("--days", type=float, default=54.6372)
    ap.add_argument("--every", type=int, default=60)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--case", action="append", default=[],
                    help="tune: NAME='K=V;K=V' (--set overrides of the tuning case)")
    ap.add_argument("--out", type=Path, help="writes OUT.json and OUT.md")
    a = ap.parse_args(argv)
    cases: list[Case]
    if a.mode == "tune":
        cases = [(c.split("=", 1)[0], [v for v in c.split("=", 1)[1].split(";") if v], None)
                 for c in a.case] or [("defaults", [], None)]
    elif a.mode == "grid":
        cases = tuning_grid()
    else:
        cases = robust_cases()
    with ThreadPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(lambda c: evaluate(c[0], c[1], a.days, a.every, table_sets=c[2]),
                           cases))
    for r in rows:
        print(json.dumps(r))
    cmd = " ".join(["bench/nav_tuning.py", *(argv if argv is not None else sys.argv[1:])])
    md = (f"Written by `{cmd}` (docs/navigation.md §3.5); every statistic over the window "
          "of ctfsil.navstats.section.\n\n" + markdown(rows))
    print(md)
    if a.out is not None:
        a.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
        a.out.with_suffix(".md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
