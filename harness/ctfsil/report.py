"""The report of a SIL run: its histories, and report.md / summary.json from the parts
(ctfsil.claims, ctfsil.runstats, ctfsil.diagnostics, ctfsil.figures).

    make_report("runs/paper-20250101T000000Z")     # -> runs/.../report.md (prints nothing)
    python -m ctfsil report RUN_DIR [--reference ref.npz] [--window-days 2]

Inputs in the run folder: run.json (ctfsil.sil.RunResult), run.npz (the log as arrays,
ctfsil.logio; made from run.lcmlog when missing), the scenario named in run.json, and
optionally reference.npz (a ctfsil.closedloop.ClosedLoopResult over a window).

Outputs in the run folder: fig04_srp.png ... fig12_charge.png, summary.json, report.md:
(a) the paper's claims (docs/model.md §7), each with a numerical criterion (`CRITERIA`), the
    paper's value, ours, reproduced or not; a run stopped early (divergence guard, lost,
    timeout, ...) reports every claim as not reproduced, with the reason, and so does a NaN
    sample in a claim's window; a run without a status (no run.json) has status "unknown"
    and reproduces no claim;
(b) timing: controller compute time (command compute_ns), latency state -> command and plant
    step command -> next state (logger receive times; the messages carry no receive time),
    loop period (state wall_ns, plant CLOCK_MONOTONIC), real-time factor (distinct state
    seqs x period over wall time, docs/sil.md), re-sends and the flight software's health
    counters;
(c) accuracy: SIL against the reference closed loop over the window, per state component
    relative to the component's scale (its largest excursion from the target);
(d) for a diverged run: closed-loop eigenvalues at X0, the eps weight (Q66 e6^2 against the
    other terms), the SRP torque against the gravity-gradient torque at X0, and
    ||T1||/||T0||, ||T2||/||T0|| along the run (ctfsil.control).
(e) for a run with sensors (CTF_NAV records): the navigation section of ctfsil.navstats and
    ctfsil.navfigures (docs/navigation.md §4: errors, NEES, NIS, whiteness, gates).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import design, logio, model, navstats, transient
from .claims import (
    CRITERIA,
    PERIOD_DAYS,
    Claim,
    claim_dict,
    claims_rows,
    evaluate_claims,
    hold_histories,
    metrics,
    orbital_period_days,
    scenario_limits,
)
from .closedloop import ClosedLoopResult, trajectory
from .diagnostics import divergence_diagnostics
from .figures import figures
from .navfigures import navigation_section
from .runstats import ACCURACY_TOL, accuracy, timing
from .scenario import NX, STATE_NAMES, load_scenario

__all__ = ["PERIOD_DAYS", "orbital_period_days", "CRITERIA", "STATE_NAMES", "Claim", "histories",
           "evaluate_claims", "hold_histories", "claim_dict", "claims_rows", "scenario_limits",
           "metrics", "timing", "accuracy", "ACCURACY_TOL", "divergence_diagnostics",
           "figures", "make_report"]


# ---------------------------------------------------------------------------------------------
# histories


def histories(src: Any, scenario: Any) -> dict[str, np.ndarray]:
    """Time histories for figures and claims from the truth arrays of a SIL log
    (logio.LogData) or a closedloop.ClosedLoopResult. Keys: t_days, X (K, 12), pos_km
    (K, 3: C from L2), pos_err_km, alpha, beta, Ld_m, thrust_N (K, 3), torque_Nm (K, 2),
    transverse_N (K, 2: T_alpha/(Ld/2) cos beta... see below), coulomb_N, q1_C, q2_C,
    srp1_N, srp2_N, srp_diff_N (K, 3), period_days (one orbital period 2 pi / omega of the
    scenario, docs/model.md §7), target_Ld_m (the scenario's target length) and
    x_final/t_final_days (the END_OF_RUN state)."""
    p = model.PlantParams.from_scenario(scenario)
    tr = src.truth
    t_s = np.asarray(tr["t_s"], dtype=float)
    X = np.asarray(tr["x"], dtype=float).reshape(-1, NX)
    h: dict[str, np.ndarray] = {}
    h["t_days"] = t_s / 86400.0
    h["period_days"] = np.asarray(orbital_period_days(p.omega))
    h["target_Ld_m"] = np.asarray(float(scenario.target.Ld_m))
    h["X"] = X
    pos = np.c_[X[:, 0] - p.x_l2, X[:, 1], X[:, 2]] * p.l / 1e3
    h["pos_km"] = pos
    h["pos_err_km"] = np.linalg.norm(pos, axis=1)
    h["alpha"] = X[:, 3]
    h["beta"] = X[:, 4]
    Ld = X[:, 5] * p.l
    h["Ld_m"] = Ld
    h["thrust_N"] = np.asarray(tr["thrust_N"], dtype=float).reshape(-1, 3)
    tq = np.asarray(tr["torque_Nm"], dtype=float).reshape(-1, 2)
    h["torque_Nm"] = tq
    # the libration torques as transverse forces at the arm Ld/2 (a pair of micro-thrusters)
    with np.errstate(divide="ignore", invalid="ignore"):
        h["transverse_N"] = tq / (Ld[:, None] / 2.0)
    h["coulomb_N"] = np.asarray(tr["coulomb_N"], dtype=float).reshape(-1)
    q = np.asarray(tr["q_C"], dtype=float).reshape(-1, 2)
    h["q1_C"], h["q2_C"] = q[:, 0], q[:, 1]
    F1 = np.asarray(tr["srp1_N"], dtype=float).reshape(-1, 3)
    F2 = np.asarray(tr["srp2_N"], dtype=float).reshape(-1, 3)
    h["srp1_N"], h["srp2_N"] = F1, F2
    h["srp_diff_N"] = (p.m2 / p.m) * F1 - (p.m1 / p.m) * F2
    seq, tau, Xs = trajectory(src)
    if len(seq):
        h["x_final"] = Xs[-1]
        h["t_final_days"] = np.asarray(float(tau[-1] / p.omega / 86400.0))
    return h


# ---------------------------------------------------------------------------------------------
# the report


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{nd}g}"
    return str(v)


def _stat_row(name: str, s: Mapping[str, float] | None, unit: str) -> str:
    if not s:
        return f"| {name} | - | - | - | - |"
    return (f"| {name} [{unit}] | {_fmt(s['median'])} | {_fmt(s['p99'])} | {_fmt(s['max'])} | "
            f"{s['n']} |")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, complex):
        return [o.real, o.imag]
    return str(o)


def make_report(run_dir: str | os.PathLike, *, reference: str | os.PathLike | None = "auto",
                window_days: float = 2.0, scenario: str | os.PathLike | None = None,
                diagnostics: bool | None = None) -> Path:
    """Figures, summary.json and report.md in `run_dir`; returns the path of report.md.

    reference: a closedloop npz, "auto" (run_dir/reference.npz if present) or None.
    diagnostics: the Sec. (d) diagnostics; default: when the run stopped at a guard.

    The status is run.json's; without run.json (or a status in it) it is "unknown" and no
    claim is reported reproduced. Any status but "ok" and "unknown" (guard, lost, timeout,
    ...) is a run stopped early: every claim not reproduced, with the reason. A thrust bound
    that cannot be computed (no stabilising Riccati solution, invalid design matrices) is
    left out with its reason in summary.json and report.md."""
    rd = Path(run_dir)
    run: dict[str, Any] = {}
    unknown = None  # why the run's outcome is not known
    if (rd / "run.json").exists():
        run = json.loads((rd / "run.json").read_text())
        if "status" not in run:
            unknown = "run.json has no status"
    else:
        unknown = "no run.json in the run folder"
    scn_path = scenario or run.get("scenario")
    if scn_path is None:
        raise FileNotFoundError(f"{rd}: no run.json naming the scenario; pass scenario=")
    s = load_scenario(scn_path)
    if (rd / "run.npz").exists():
        log = logio.load_npz(rd / "run.npz")
    elif (rd / "run.lcmlog").exists():
        log = logio.read_log(rd / "run.lcmlog")
        logio.save_npz(log, rd / "run.npz")
    else:
        raise FileNotFoundError(f"{rd}: neither run.npz nor run.lcmlog")
    period_s = s.control.period_s
    h = histories(log, s)
    ref = None
    ref_path = None
    if reference == "auto":
        ref_path = rd / "reference.npz" if (rd / "reference.npz").exists() else None
    elif reference is not None:
        ref_path = Path(reference)
    if ref_path is not None:
        ref = ClosedLoopResult.load(ref_path)
    href = histories(ref, s) if ref is not None else None

    status = "unknown" if unknown else str(run["status"])
    message = run.get("message")
    if unknown:
        message = unknown + (f"; {message}" if message else "")
    guard = run.get("guard")
    stopped = None
    if status == "guard":
        stopped = (f"divergence guard at step {guard['step']} (t = {guard['t_days']:.6g} days): "
                   f"{guard['reason']}" if guard else "divergence guard")
    elif status not in ("ok", "unknown"):
        stopped = f"run status {status}: {run.get('message', '')}"
    bound = None
    bound_unavailable = None
    try:
        bound = design.thrust_lower_bound(s)
    except (np.linalg.LinAlgError, ValueError) as e:  # the design of the bound cannot be made
        bound_unavailable = f"{type(e).__name__}: {e}"
    hh = dict(h)
    if bound is not None:
        hh.update(hold_histories(h, s))
    claims = evaluate_claims(hh, target_Ld_m=s.target.Ld_m, stopped=stopped,
                             planned_days=s.sim.duration_days,
                             thrust_bound_N=bound.per_axis_N if bound else None,
                             unconfirmed=unknown,
                             thrust_catch_N=(bound.catch_N(CRITERIA["thrust_max"]["catch_days"])
                                             if bound else None),
                             limits=scenario_limits(s))
    tim = timing(log, run, period_s)
    acc = None
    window_steps = int(round(window_days * 86400.0 / period_s))
    if s.has_sensors:  # no like-for-like reference (runstats.NO_ACCURACY_WITH_SENSORS)
        acc = accuracy(log, None, s)
    elif ref is not None:
        acc = accuracy(log, ref, s, window_steps=window_steps)
        acc["reference"] = {"path": str(ref_path), "integrator": ref.integrator,
                            "plant": ref.plant, "steps": ref.steps, "status": ref.status,
                            "wall_s": ref.wall_s}
    want_diag = (status == "guard") if diagnostics is None else diagnostics
    diag = None
    if want_diag:
        _, taus, Xs = trajectory(log)
        diag = divergence_diagnostics(s, taus, Xs)
    title = f"{Path(scn_path).name}: {run.get('mode', '?')} SIL, {status}"
    figs = figures(h, rd, title=title, ref=href, diag=diag)
    # a run with sensors: the navigation section (docs/navigation.md §4)
    nav = navigation_section(log, s, rd, title) if navstats.has_nav(log) else None

    summary = {
        "run_dir": str(rd), "scenario": str(scn_path), "status": status,
        "message": message, "guard": guard, "mode": run.get("mode"),
        "steps": int(len(h["t_days"])), "planned_steps": int(round(
            s.sim.duration_days * 86400.0 / period_s)),
        "t_end_days": float(h["t_days"][-1]) if len(h["t_days"]) else 0.0,
        "period_days": float(h["period_days"]),
        "sim_rc": run.get("sim_rc"), "fsw_rc": run.get("fsw_rc"),
        "isolated": run.get("isolated"), "links": run.get("links"),
        "claims": [claim_dict(c) for c in claims],
        "metrics": metrics(h, target_Ld_m=s.target.Ld_m),
        "transient": transient.metrics(h, target_Ld_m=s.target.Ld_m),
        "thrust_bound": asdict(bound) if bound else None,
        "thrust_bound_unavailable": bound_unavailable,
        "criteria": CRITERIA, "timing": tim, "accuracy": acc, "diagnostics": diag,
        "figures": [f.name for f in figs], "navigation": nav,
    }
    (rd / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    md = _markdown(summary, claims, s)
    p = rd / "report.md"
    p.write_text(md)
    return p


def _transient_rows(tr: Mapping[str, Any], s: Any) -> list[str]:
    """The transient (ctfsil.transient, docs/claims.md §9) as a table, times in hours."""
    if not tr:
        return []
    c = CRITERIA

    def g(k: str, nd: int = 4) -> str:
        return _fmt(tr.get(k), nd)

    L = ["### The transient (docs/claims.md §9)", "",
         "The first hours of the reconfiguration: the length's extremes until it settles, the "
         "angles' peaks after the start, the settling times to the claims' strict bands (the "
         "error stays inside from then on; '-' or nan: not within the run) and the first "
         "day's peaks. Times in hours from the first sample.", "",
         "| quantity | value | at [h] |", "|---|---|---|",
         f"| Ld max during the reconfiguration [m] | {g('Ld_max_m')} | {g('Ld_max_t_h')} |",
         f"| Ld min during the reconfiguration [m] | {g('Ld_min_m')} | |",
         f"| Ld overshoot over the {s.target.Ld_m:g} m target [m] | {g('Ld_overshoot_m')} "
         f"({g('Ld_overshoot_pct', 3)} % of the change) | |",
         f"| peak abs(alpha) after the start [rad] | {g('alpha_peak_rad')} | "
         f"{g('alpha_peak_t_h')} |",
         f"| peak abs(beta) after the start [rad] | {g('beta_peak_rad')} | {g('beta_peak_t_h')} |",
         f"| swing of alpha, beta past zero [rad] | {g('alpha_swing_rad')}, "
         f"{g('beta_swing_rad')} | |",
         f"| position settles within {c['position']['max_km']:.4g} km [h] | "
         f"{g('settle_pos_h')} | |",
         f"| angles settle within {c['attitude']['max_rad']:g} rad [h] | "
         f"{g('settle_angles_h')} | |",
         f"| Ld settles within {c['length']['tol_m']:g} m [h] | {g('settle_length_h')} | |",
         f"| peak thrust (largest axis), first day [mN] | {g('thrust_peak_day1_mN')} | |",
         f"| peak abs(q1), first day [uC] | {g('charge_peak_day1_uC')} | |", ""]
    return L


def _markdown(sm: Mapping[str, Any], claims: Sequence[Claim], s: Any) -> str:
    L: list[str] = []
    L.append(f"# SIL report: {Path(sm['scenario']).name}")
    L.append("")
    L.append(f"- run folder: `{sm['run_dir']}`")
    L.append(f"- scenario: `{sm['scenario']}` (design {s.control.design}, sdc {s.control.sdc}, "
             f"feed-forward {s.control.feedforward}, period {s.control.period_s:g} s, "
             f"RK4 step {s.sim.rk4_step_s:g} s)")
    L.append(f"- mode: {sm.get('mode')}; status: **{sm['status']}** ({sm.get('message')}); "
             f"ctf-sim exit {sm.get('sim_rc')}, ctf-fsw exit {sm.get('fsw_rc')}")
    L.append(f"- steps: {sm['steps']} of {sm['planned_steps']} planned "
             f"({sm['t_end_days']:.6g} of {s.sim.duration_days:g} days)")
    net = ("private namespace, links " + str(sm.get("links")) if sm.get("isolated")
           else "current namespace (explicit LCM URL)")
    L.append(f"- network: {net}")
    L.append("")
    L.append("## (a) The paper's claims (docs/claims.md)")
    L.append("")
    L.append("Strict: the paper's words with a derived tolerance; physical: the reading that "
             "physics and the other claims allow (docs/claims.md). Only \"reproduced\" is a "
             "pass.")
    L.append("")
    L += claims_rows([claim_dict(c) for c in claims])
    L.append("")
    if sm.get("thrust_bound"):
        b = sm["thrust_bound"]
        L.append(f"- thrust bound (docs/design.md §4): any controller needs >= "
                 f"{b['per_axis_N'] * 1e3:.3g} mN per axis at t = 0 (unstable eigenvalue "
                 f"{b['lam']:.5g}, doubling in {b['doubling_days']:.3g} days)")
    else:
        L.append(f"- thrust bound (docs/design.md §4): not available "
                 f"({sm.get('thrust_bound_unavailable')})")
    L.append("")
    L += _transient_rows(sm.get("transient") or {}, s)
    t = sm["timing"]
    L.append("## (b) Timing")
    L.append("")
    L.append("| quantity | median | p99 | max | n |")
    L.append("|---|---|---|---|---|")
    L.append(_stat_row("controller step compute_ns", t.get("compute_us"), "us"))
    L.append(_stat_row("latency state -> command (logger clock)",
                       t.get("latency_state_to_command_us"), "us"))
    L.append(_stat_row("plant step: command k -> state k+1 (logger clock)",
                       t.get("plant_step_command_to_next_state_us"), "us"))
    if t.get("round_trip_state_to_next_state_us"):
        L.append(_stat_row("round trip state k -> state k+1 (logger clock)",
                           t.get("round_trip_state_to_next_state_us"), "us"))
    L.append(_stat_row("state publish interval (plant wall_ns)",
                       t.get("state_publish_interval_us"), "us"))
    if t.get("command_interval_us"):
        L.append(_stat_row("command interval (paced)", t.get("command_interval_us"), "us"))
        L.append(_stat_row("command jitter |interval - dt/N| (paced)",
                           t.get("command_jitter_us"), "us"))
    L.append("")
    rtf = t.get("real_time_factor")
    L.append(f"- real-time factor: {_fmt(rtf)} simulated s per wall s "
             f"({_fmt(t.get('simulated_s'))} s simulated, {t.get('simulated_steps')} distinct "
             f"steps of {s.control.period_s:g} s, in {_fmt(t.get('wall_s'))} s)")
    L.append(f"- state messages {t.get('states')} ({t.get('simulated_steps')} distinct steps), "
             f"re-sent states {t.get('state_resends')}, commands {t.get('commands')}, "
             f"END_OF_RUN messages {t.get('end_of_run_messages')}")
    if t.get("plant_summary"):
        ps = t["plant_summary"]
        L.append(f"- plant: {ps.get('resends')} re-sends, {ps.get('commands')} commands received, "
                 f"{ps.get('undecodable')} undecodable")
    if t.get("health"):
        hh = t["health"]
        L.append("- flight software health (last message): " +
                 ", ".join(f"{k} {v}" for k, v in hh.items()))
    else:
        L.append("- flight software health: no health message in the log")
    if t.get("command_flags"):
        L.append("- command flags (count of commands): " +
                 ", ".join(f"{k} {v}" for k, v in t["command_flags"].items()))
    if t.get("latency_note"):
        L.append(f"- note: latencies are {t['latency_note']}.")
    L.append("")
    L.append("## (c) Accuracy: SIL against the reference closed loop")
    L.append("")
    a = sm.get("accuracy")
    if not a:
        L.append("No reference closed loop was given (python -m ctfsil reference ...).")
    elif not a.get("steps"):
        L.append(f"No comparison: {a.get('note')}")
    else:
        r = a.get("reference", {})
        L.append(f"Reference: `{r.get('path')}` (integrator {r.get('integrator')}, plant "
                 f"{r.get('plant')}, {r.get('steps')} steps, {r.get('status')}); window: "
                 f"{a['steps']} steps. Scale of a component: its largest excursion from the "
                 f"target over the window. Tolerance {a['tol']:g}: "
                 f"**{'met' if a['within_tol'] else 'NOT met'}** (max {a['max_rel']:.3g}"
                 + (f", first over at step {a['first_step_over_tol']}"
                    if a.get('first_step_over_tol') is not None else "")
                 + ").")
        if sm.get("status") == "guard":
            L.append("")
            L.append("The run diverged: near its end both loops blow up and the differences "
                     "measure the amplification of rounding differences by the unstable loop, not "
                     "an implementation error; see the step where the tolerance was first "
                     "exceeded.")
        L.append("")
        L.append("| component | max abs diff | scale | max rel | at step |")
        L.append("|---|---|---|---|---|")
        for k, v in a["components"].items():
            L.append(f"| {k} | {v['max_abs']:.3g} | {v['scale']:.3g} | {v['max_rel']:.3g} | "
                     f"{v['at_step']} |")
        if a.get("commands"):
            L.append("")
            L.append("| command | max abs diff | scale | max rel |")
            L.append("|---|---|---|---|")
            for k, v in a["commands"].items():
                L.append(f"| {k} | {v['max_abs']:.3g} | {v['scale']:.3g} | {v['max_rel']:.3g} |")
    L.append("")
    d = sm.get("diagnostics")
    if d:
        L.append("## (d) Why the run diverged (docs/control.md §8)")
        L.append("")
        if d.get("error"):
            L.append(d["error"])
        else:
            ev = d.get("eig_Acl", [])
            if ev:
                L.append(f"- design closed loop Acl = A0 - G0 T0 at X0 (with the auxiliary v): "
                         f"Hurwitz {d.get('hurwitz')}, fastest time constant "
                         f"{_fmt(d.get('tconst_fastest_s'))} s, slowest "
                         f"{_fmt(d.get('tconst_slowest_s'))} s; eigenvalues (per unit tau): "
                         + ", ".join(f"{z[0]:.3g}{z[1]:+.3g}j" for z in ev))
            eu = d.get("eig_applied_U_only", [])
            if eu:
                L.append("- applied loop at X0 without v (A0 - B R_u^-1 B^T T0): max real part "
                         f"{max(z[0] for z in eu):.3g}; eigenvalues: "
                         + ", ".join(f"{z[0]:.3g}{z[1]:+.3g}j" for z in eu))
            w = d.get("weights_at_X0", {})
            if w:
                L.append(f"- eps weight at X0: eps = {w['eps']:.3g}, Q66 e6^2 = "
                         f"{w['eps_term']:.3g} against {w['others_sum']:.3g} for the other "
                         f"eleven terms (share {_fmt(w.get('eps_share'))}); M^T R M at X0 = "
                         f"{w['M_R_M']:.3g}")
            c0 = d.get("command_at_X0")
            if c0:
                L.append(f"- command at X0: thrust "
                         f"{np.round(np.array(c0['thrust_N']), 6).tolist()} N, "
                         f"torques {[f'{v:.3g}' for v in c0['torque_Nm']]} N m, T_L "
                         f"{c0['coulomb_N']:.3g} N, q {[f'{v:.3g}' for v in c0['q_C']]} C, "
                         f"flags {c0['flags']}")
            tq = d.get("torques_at_X0")
            if tq:
                L.append(f"- torques at X0: SRP {[f'{v:.3g}' for v in tq['srp_Nm']]} N m, gravity "
                         f"gradient {[f'{v:.3g}' for v in tq['gravity_gradient_Nm']]} N m, "
                         f"gravity-gradient stiffness "
                         f"{[f'{v:.3g}' for v in tq['gravity_gradient_per_rad_Nm']]} N m/rad; "
                         f"SRP / (stiffness x 1 rad) = "
                         f"{[_fmt(v, 3) for v in tq['srp_over_gg_per_rad']]}")
            se = d.get("series")
            if se:
                L.append(f"- theta-D series along the run (spectral norms, zeta(tau) of the "
                         f"step): max ||T1||/||T0|| = {_fmt(se.get('max_T1/T0'))}, max "
                         f"||T2||/||T0|| = {_fmt(se.get('max_T2/T0'))} (fig13_series.png); "
                         f"at the last state: {_fmt(se['T1/T0'][-1])}, {_fmt(se['T2/T0'][-1])}, "
                         f"eps'/eps = {_fmt(se['eps_rate_ratio'][-1])}")
        L.append("")
    if sm.get("navigation"):
        L += navstats.markdown(sm["navigation"])
    L.append("## Figures")
    L.append("")
    for f in sm.get("figures", []) + (sm.get("navigation") or {}).get("figures", []):
        L.append(f"![{f}]({f})")
        L.append("")
    return "\n".join(L) + "\n"
