"""Figures and report of a SIL run (the paper's Figs. 4-12, its claims, timing, accuracy).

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
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import control, design, logio, model
from .closedloop import ClosedLoopResult, trajectory
from .scenario import NX, load_scenario

_PAPER_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.json"


def orbital_period_days(omega: float) -> float:
    """One orbital period 2 pi / omega of the scenario's omega [rad/s], in days (docs/model.md
    §7: 27.3186 days for the paper's omega)."""
    return 2.0 * math.pi / float(omega) / 86400.0


def _paper_omega() -> float:
    with open(_PAPER_SCENARIO, encoding="utf-8") as f:
        return float(json.load(f)["omega"])


# One orbital period of the paper's scenario (harness/scenarios/paper.json), the period the
# "within one period" criteria below are stated in; a scenario at hand gives its own
# (orbital_period_days, histories' "period_days").
PERIOD_DAYS = orbital_period_days(_paper_omega())
STATE_NAMES = ("x", "y", "z", "alpha", "beta", "eps", "x'", "y'", "z'", "alpha'", "beta'",
               "eps'")

def _paper_start() -> dict[str, float]:
    """The paper's start and target (harness/scenarios/paper.json, docs/model.md §7): the
    spans the paper's figures plot, from which the tolerances below are derived."""
    with open(_PAPER_SCENARIO, encoding="utf-8") as f:
        d = json.load(f)
    ini = d["initial"]
    return {"pos_km": float(np.linalg.norm(np.asarray(ini["dpos_km"], dtype=float))),
            "angle_rad": max(abs(float(ini["alpha"])), abs(float(ini["beta"]))),
            "dLd_m": abs(float(d["target"]["Ld_m"]) - float(ini["Ld_m"]))}


_START = _paper_start()
# "Goes to zero" in a figure: below what the figure can show. A plotted line is 0.5-1 pt
# (0.18-0.35 mm) on a journal panel's axis of ~50 mm, 0.4-0.7 % of the axis span; a
# deviation under one per cent of the span the figure must plot (the claim's own initial
# excursion, `_START`) is indistinguishable from zero (docs/claims.md §2).
FIG_RESOLUTION = 0.01
# "Near zero" is weaker than "zero": one order of magnitude below the amplitude the same
# paragraph states (1.5 mN), the same order-of-magnitude notion as "of the order of"
# (docs/claims.md §5).
NEAR_ZERO = 0.1
# "Of the order of X": the order of magnitude of a value is round(log10 v), so the band of X
# is [X / sqrt(10), X sqrt(10)) (docs/claims.md §6).
ORDER_FACTOR = math.sqrt(10.0)

# The criteria of the paper's claims (docs/claims.md; docs/model.md §7), the one place they
# are defined. Each entry: the paper's sentence (ref, quote), the numbers of the STRICT
# reading with its derivation (strict), and of the PHYSICAL reading where physics or another
# claim rules the strict one out (physical; else "as strict"). Carried into summary.json.
CRITERIA: dict[str, dict[str, Any]] = {
    "position": {
        "from_day": 30.0, "span_km": _START["pos_km"],
        "max_km": FIG_RESOLUTION * _START["pos_km"],
        "ref": "Sec. 4, Fig. 6",
        "quote": "after about 30 days, the position error goes to zero",
        "strict": "|r - r_L2| below the figure resolution (1 % of the initial error plotted "
                  "in Fig. 6) from day 30 on",
        "physical": "as strict"},
    "attitude": {
        "from_day": PERIOD_DAYS, "span_rad": _START["angle_rad"],
        "max_rad": FIG_RESOLUTION * _START["angle_rad"],
        "ref": "Sec. 4, Fig. 7",
        "quote": "alpha and beta asymptomatically converge to zero in less than one orbit "
                 "period (27.3186 days)",
        "strict": "|alpha|, |beta| below the figure resolution (1 % of the initial 0.1 rad of "
                  "Fig. 7) from one period on",
        "physical": "as strict: holding the angles against the SRP torque takes transverse "
                    "forces of a few uN (design.hold_forces), well inside the limits"},
    "length": {
        "from_day": PERIOD_DAYS, "span_m": _START["dLd_m"],
        "tol_m": FIG_RESOLUTION * _START["dLd_m"],
        "ref": "Sec. 4, Fig. 8",
        "quote": "the separation distance Ld between the satellites expands from an initial "
                 "25 m to a final 35 m. The reconfiguration is also finished in one orbit",
        "strict": "|Ld - 35 m| below the figure resolution (1 % of the 10 m change of Fig. 8) "
                  "from one period on",
        "physical": "as strict"},
    "thrust_max": {
        "max_mN": 1.5, "catch_days": 5.0,
        "ref": "Sec. 4, Fig. 9",
        "quote": "The amplitude of thrusts required by the controller is less than 1.5 mN",
        "strict": "max |T_axis| < 1.5 mN over the run, as printed",
        "physical": "max |T_axis| <= max(1.5 mN, the least peak that nulls the unstable L2 "
                    "mode from the start within the 5 days of Fig. 9's drop, "
                    "design.ThrustBound.catch_N(5)): no controller can stay below the bound "
                    "at t = 0 (design.thrust_lower_bound)"},
    "thrust_late": {
        "from_day": 5.0, "max_mN": NEAR_ZERO * 1.5, "physical_from_day": 30.0,
        "ref": "Sec. 4, Fig. 9",
        "quote": "the thrusts along the X, Y, and Z directions drop quickly on the first 5 days "
                 "due to the initial position errors and eventually remain near zero",
        "strict": "max |T_axis| <= 0.15 mN (near zero: a tenth of the 1.5 mN amplitude) from "
                  "day 5 on",
        "physical": "max |T_axis| <= 0.15 mN from day 30 on, once the position has converged "
                    "(the position claim; 'They decrease rapidly after the desired position and "
                    "attitude are achieved'): at day 5 the formation is still off L2 and "
                    "holding it against the unstable mode needs design.hold_thrust"},
    "micro_forces": {
        "from_day": 5.0, "min_uN": 1.0 / ORDER_FACTOR, "max_uN": ORDER_FACTOR,
        "ref": "Sec. 4, Figs. 10 and 11",
        "quote": "Coulomb control and transverse control (micro-thrusters) forces are on the "
                 "order of uN",
        "strict": "the largest transverse (T/(Ld/2)) and Coulomb force from day 5 on (after "
                  "'the initial control efforts') each of the order of 1 uN: in "
                  "[1/sqrt(10), sqrt(10)) uN",
        "physical": "each of the order of the force that holds the target configuration "
                    "against the SRP (design.hold_forces, its largest value from day 5): in "
                    "[F_hold/sqrt(10), F_hold sqrt(10))"},
    "charge": {
        "min_uC": 2.25, "max_uC": 2.35,
        "ref": "Sec. 4, Fig. 12",
        "quote": "The maximum of charge level is about 2.3 uC",
        "strict": "peak |q1| in [2.25, 2.35) uC: the values printed as 2.3 to the paper's two "
                  "significant figures",
        "physical": "as strict: the peak charge is set by the controller's command and the "
                    "charge limit, not by a bound of physics"},
}
ACCURACY_TOL = 1e-6  # SIL vs reference, relative to each component's scale

__all__ = [
    "PERIOD_DAYS",
    "orbital_period_days",
    "CRITERIA",
    "Claim",
    "histories",
    "evaluate_claims",
    "metrics",
    "timing",
    "accuracy",
    "divergence_diagnostics",
    "figures",
    "make_report",
]


# ---------------------------------------------------------------------------------------------
# histories


def _params(scenario: Any):
    return model.PlantParams.from_scenario(scenario)


def histories(src: Any, scenario: Any) -> dict[str, np.ndarray]:
    """Time histories for figures and claims from the truth arrays of a SIL log
    (logio.LogData) or a closedloop.ClosedLoopResult. Keys: t_days, X (K, 12), pos_km
    (K, 3: C from L2), pos_err_km, alpha, beta, Ld_m, thrust_N (K, 3), torque_Nm (K, 2),
    transverse_N (K, 2: T_alpha/(Ld/2) cos beta... see below), coulomb_N, q1_C, q2_C,
    srp1_N, srp2_N, srp_diff_N (K, 3), period_days (one orbital period 2 pi / omega of the
    scenario, docs/model.md §7) and x_final/t_final_days (the END_OF_RUN state)."""
    p = _params(scenario)
    tr = src.truth
    t_s = np.asarray(tr["t_s"], dtype=float)
    X = np.asarray(tr["x"], dtype=float).reshape(-1, NX)
    h: dict[str, np.ndarray] = {}
    h["t_days"] = t_s / 86400.0
    h["period_days"] = np.asarray(orbital_period_days(p.omega))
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
# claims


@dataclass
class Claim:
    """A claim of the paper under two readings (docs/claims.md §1): the strict one (the
    paper's words with a derived tolerance) and the physical one (the strict reading where
    physics and the other claims allow it, else the physically consistent reading)."""

    key: str
    claim: str  # the paper's statement
    paper: str  # the paper's value
    criterion: str  # the strict numerical criterion
    ours: str  # our value
    reproduced: bool | None  # strict; None: not evaluable (run too short, outcome unknown)
    reason: str = ""
    impossible: str = ""  # why no controller can meet the strict reading (then its verdict)
    ref: str = ""  # where the paper says it (section, figure)
    physical_criterion: str = ""
    physical_reproduced: bool | None = None
    physical_reason: str = ""
    limit: str = ""  # the chosen limit (scenario limits.*) that our value is reached through

    @property
    def verdict(self) -> str:
        """The strict verdict; only "reproduced" is a pass (docs/claims.md §1)."""
        if self.reproduced is None:
            return "not evaluated"
        if self.reproduced:
            return "reproduced"
        return "not physically possible" if self.impossible else "NOT reproduced"

    @property
    def physical_verdict(self) -> str:
        """The physical verdict; only "reproduced" is a pass (docs/claims.md §1)."""
        if self.physical_reproduced is None:
            return "not evaluated"
        return "reproduced" if self.physical_reproduced else "NOT reproduced"


def _after(t: np.ndarray, day: float) -> np.ndarray:
    return t >= day - 1e-9


def _period_scale(h: Mapping[str, np.ndarray], period_days: float | None) -> float:
    """The scenario's orbital period over PERIOD_DAYS: the factor on the from_day of the
    criteria stated in periods ("within one period", docs/model.md §7). period_days: given,
    else h["period_days"] (histories), else PERIOD_DAYS (a factor of 1)."""
    if period_days is None:
        period_days = float(h["period_days"]) if "period_days" in h else PERIOD_DAYS
    return float(period_days) / PERIOD_DAYS


def hold_histories(h: Mapping[str, np.ndarray], scenario: Any) -> dict[str, np.ndarray]:
    """What physics requires along a history (docs/claims.md §3-§6), for evaluate_claims:
    hold_thrust_N (K,), the least per-axis thrust that keeps the unstable L2 mode from growing
    at each state of h["X"] (design.hold_thrust), and hold_transverse_N (K, 2),
    hold_coulomb_N (K,), the forces that hold the target configuration against gravity and
    the SRP at each time (design.hold_forces)."""
    s = scenario
    X = np.asarray(h["X"], dtype=float).reshape(-1, NX)
    tau = np.asarray(h["t_days"], dtype=float) * 86400.0 * float(s.omega)
    tr, cf = design.hold_forces(s, tau)
    return {"hold_thrust_N": design.hold_thrust(design.unstable_mode(s), X),
            "hold_transverse_N": tr, "hold_coulomb_N": cf}


def _at_limit(a: np.ndarray, limit: float | None) -> np.ndarray:
    """Samples (rows) where |a| reaches the chosen limit (to rounding of the float limit)."""
    if limit is None or not limit > 0:
        return np.zeros(len(a), dtype=bool)
    hit = np.abs(a) >= limit * (1.0 - 1e-9)
    return hit.any(axis=1) if hit.ndim > 1 else hit


def evaluate_claims(h: Mapping[str, np.ndarray], *, target_Ld_m: float = 35.0,
                    stopped: str | None = None, planned_days: float | None = None,
                    thrust_bound_N: float | None = None, period_days: float | None = None,
                    unconfirmed: str | None = None, thrust_catch_N: float | None = None,
                    limits: Mapping[str, float] | None = None) -> list[Claim]:
    """The claims of docs/claims.md on histories `h` (keys t_days, pos_err_km, alpha, beta,
    Ld_m, thrust_N (N, 3), transverse_N (N, 2), coulomb_N, q1_C; optional period_days and the
    hold_* keys of `hold_histories`), each under its strict and its physical reading
    (CRITERIA).
    `stopped`: why the run stopped early (a divergence guard, a lost or timed-out run): then
    every claim is not reproduced under both readings, with that reason.
    planned_days: the scenario's length (for the message of a run that ended early).
    thrust_bound_N: the least per-axis thrust any controller needs at t = 0
    (design.thrust_lower_bound); above the claimed peak, the strict peak claim is "not
    physically possible" when missed.
    thrust_catch_N: the least per-axis peak that nulls the unstable mode within
    CRITERIA["thrust_max"]["catch_days"] (design.ThrustBound.catch_N); without it the
    physical peak claim is not evaluated.
    limits: the scenario's limits (thrust_N, charge_C): a peak at a limit is marked as reached
    through that chosen limit (Claim.limit).
    period_days: one orbital period of the scenario (default: h["period_days"], else
    PERIOD_DAYS); the attitude and length claims ("within one period") start at their
    CRITERIA from_day times period_days / PERIOD_DAYS.
    unconfirmed: why the run's outcome is not known (no run.json): a claim the history meets
    is then not evaluated (None), with that reason; a claim it misses stays not reproduced.
    A NaN sample in a claim's window makes the claim not reproduced, with the count. Without
    the hold_* keys the physical readings that need them are not evaluated."""
    C = CRITERIA
    per = _period_scale(h, period_days)
    t = np.asarray(h["t_days"], dtype=float)
    t_end = float(t[-1]) if len(t) else 0.0
    pe = np.asarray(h["pos_err_km"], dtype=float)
    al = np.asarray(h["alpha"], dtype=float)
    be = np.asarray(h["beta"], dtype=float)
    Ld = np.asarray(h["Ld_m"], dtype=float)
    T_N = np.asarray(h["thrust_N"], dtype=float).reshape(-1, 3)
    T_mN = np.abs(T_N) * 1e3
    tr_uN = np.abs(np.asarray(h["transverse_N"], dtype=float).reshape(-1, 2)) * 1e6
    cf_uN = np.abs(np.asarray(h["coulomb_N"], dtype=float).reshape(-1)) * 1e6
    q1 = np.asarray(h["q1_C"], dtype=float).reshape(-1)
    q1_uC = np.abs(q1) * 1e6
    lim = dict(limits or {})
    dt_h = float(np.median(np.diff(t))) * 24.0 if len(t) > 1 else 0.0

    def win(a: np.ndarray, m: np.ndarray | None) -> np.ndarray:
        return a if m is None else a[m]

    def mx(a: np.ndarray, m: np.ndarray | None = None) -> float:
        """The largest sample of the window (NaN ones aside: `nans` counts them; an infinite
        one is the maximum); nan: no data in the range."""
        a = win(a, m)
        a = a[~np.isnan(a)]
        return float(np.max(a)) if a.size else float("nan")

    def nans(*arrays: np.ndarray, m: np.ndarray | None = None) -> int:
        """Samples of the window (rows of a 2-D array) with a NaN in any of `arrays`."""
        bad = np.zeros(int(m.sum()) if m is not None else len(arrays[0]), dtype=bool)
        for a in arrays:
            w = np.isnan(win(a, m))
            bad |= w.any(axis=1) if w.ndim > 1 else w
        return int(bad.sum())

    out: list[Claim] = []

    def g(v: float, nd: int = 4) -> str:
        return "n/a" if math.isnan(v) else f"{v:.{nd}g}"  # n/a: no data; inf is shown

    def judge(ok: bool | None, need_day: float | None, nan: int,
              window: str) -> tuple[bool | None, str]:
        """A reading's verdict after the run's state: stopped, NaN, too short, unknown."""
        if stopped:
            return False, f"run stopped early: {stopped}"
        if nan:
            return False, f"{nan} NaN sample{'s' if nan > 1 else ''} in {window or 'the run'}"
        if need_day is not None and t_end < need_day:
            return None, (f"run covers {t_end:.3g} days < {need_day:.4g} days needed"
                          + (f" (scenario: {planned_days:.4g} days)" if planned_days else ""))
        if unconfirmed and ok:
            return None, f"run outcome unknown: {unconfirmed}"
        return ok, ""

    def add(key, claim, paper, criterion, ours, ok, need_day=None, impossible="", nan=0,
            window="", phys=None, limit=""):
        """phys: None (the physical reading is the strict one) or (criterion, ok, need_day,
        nan, window, why: the reason when not evaluable or not met)."""
        ok, reason = judge(ok, need_day, nan, window)
        if ok is not False or (nan and not stopped):
            impossible = ""  # a data fault is not physics
        elif impossible and not reason:
            reason = impossible
        if phys is None:
            p_crit, p_ok, p_reason = "as strict", ok, reason
        else:
            p_crit, p_ok0, p_day, p_nan, p_win, p_why = phys
            p_ok, p_reason = judge(p_ok0, p_day, p_nan, p_win)
            if not p_reason and p_ok is not True:
                p_reason = p_why
        out.append(Claim(key, claim, paper, criterion, ours, ok, reason, impossible,
                         C[key]["ref"], p_crit, p_ok, p_reason, limit))

    c = C["position"]
    m = _after(t, c["from_day"])
    v = mx(pe, m)
    add("position", "position error goes to zero after about 30 days", "~0 after ~30 d",
        f"|r - r_L2| < {c['max_km']:.4g} km from day {c['from_day']:g} on",
        f"max {g(v)} km from day {c['from_day']:g} (max {g(mx(pe))} km overall)",
        bool(v < c["max_km"]) if m.any() else None, c["from_day"],
        nan=nans(pe, m=m), window=f"the position error from day {c['from_day']:g}")
    c = C["attitude"]
    day = c["from_day"] * per
    m = _after(t, day)
    va, vb = mx(np.abs(al), m), mx(np.abs(be), m)
    add("attitude", "alpha and beta converge in less than one period",
        f"< {PERIOD_DAYS * per:.6g} d",
        f"|alpha|, |beta| < {c['max_rad']:.3g} rad from day {day:.6g} on",
        f"max |alpha| {g(va, 3)}, |beta| {g(vb, 3)} rad from day {day:.6g}",
        bool(max(va, vb) < c["max_rad"]) if m.any() else None, day,
        nan=nans(al, be, m=m), window=f"alpha, beta from day {day:.6g}")
    c = C["length"]
    day = c["from_day"] * per
    m = _after(t, day)
    v = mx(np.abs(Ld - target_Ld_m), m)
    add("length", f"Ld goes from 25 m to {target_Ld_m:g} m within one period",
        f"25 -> {target_Ld_m:g} m in < {PERIOD_DAYS * per:.6g} d",
        f"|Ld - {target_Ld_m:g} m| < {c['tol_m']:.3g} m from day {day:.6g} on",
        f"max |Ld - {target_Ld_m:g}| {g(v)} m from day {day:.6g} "
        f"(Ld {Ld[0]:.4g} -> {Ld[-1]:.6g} m)" if len(Ld) else "no data",
        bool(v < c["tol_m"]) if m.any() else None, day,
        nan=nans(Ld, m=m), window=f"Ld from day {day:.6g}")

    c = C["thrust_max"]
    v = mx(T_mN)
    bound = (f"; any controller needs >= {thrust_bound_N * 1e3:.3g} mN per axis at t = 0"
             if thrust_bound_N is not None else "")
    why = ""
    if thrust_bound_N is not None and thrust_bound_N * 1e3 >= c["max_mN"]:
        why = (f"the unstable L2 mode from this start needs >= {thrust_bound_N * 1e3:.3g} mN "
               f"per axis at t = 0 with any controller (ctfsil.design.thrust_lower_bound)")
    hit = _at_limit(T_N, lim.get("thrust_N"))
    limit = ""
    if hit.any():
        limit = (f"limits.thrust_N = {lim['thrust_N'] * 1e3:g} mN, reached in {int(hit.sum())} "
                 f"samples ({hit.sum() * dt_h:.3g} h)")
    if thrust_catch_N is None:
        phys = ("max |T_axis| <= max(1.5 mN, the 5-day catch thrust)", None, None, 0, "",
                "no thrust bound for this scenario")
    else:
        cap = max(c["max_mN"], thrust_catch_N * 1e3)
        phys = (f"max |T_axis| <= {cap:.3g} mN: the least peak that nulls the unstable mode "
                f"from the start within {c['catch_days']:g} days",
                bool(v <= cap) if T_mN.size else None, None, nans(T_mN), "the thrust over the run",
                f"max |T_axis| {g(v)} mN > {cap:.3g} mN")
    add("thrust_max", "thrust on X/Y/Z below 1.5 mN", "< 1.5 mN",
        f"max |T_axis| < {c['max_mN']:g} mN over the run",
        f"max |T_axis| {g(v)} mN{bound}", bool(v < c["max_mN"]) if T_mN.size else None,
        impossible=why, nan=nans(T_mN), window="the thrust over the run", phys=phys,
        limit=limit)

    c = C["thrust_late"]
    m = _after(t, c["from_day"])
    v = mx(T_mN, m)
    mp = _after(t, c["physical_from_day"])
    vp = mx(T_mN, mp)
    ours = (f"max |T_axis| {g(v)} mN from day {c['from_day']:g}, {g(vp)} mN from day "
            f"{c['physical_from_day']:g}")
    conflict = ""
    if "hold_thrust_N" in h and m.any():
        k5 = int(np.argmax(m))
        hold5 = float(np.asarray(h["hold_thrust_N"], dtype=float).reshape(-1)[k5]) * 1e3
        ours += (f"; at day {t[k5]:.3g} the run is {g(float(pe[k5]))} km off L2 and any "
                 f"controller needs >= {hold5:.3g} mN per axis to hold it (design.hold_thrust)")
        if hold5 > c["max_mN"]:
            conflict = (f"conflicts with the position claim: at day {c['from_day']:g} the "
                        f"formation is still {g(float(pe[k5]))} km off L2, and holding it there "
                        f"against the unstable mode needs >= {hold5:.3g} mN per axis")
    add("thrust_late", "thrust near zero after about 5 days", "~0 after ~5 d",
        f"max |T_axis| <= {c['max_mN']:g} mN from day {c['from_day']:g} on", ours,
        bool(v <= c["max_mN"]) if m.any() else None, c["from_day"],
        nan=nans(T_mN, m=m), window=f"the thrust from day {c['from_day']:g}",
        phys=(f"max |T_axis| <= {c['max_mN']:g} mN from day {c['physical_from_day']:g} on "
              f"(after the position has converged)",
              bool(vp <= c["max_mN"]) if mp.any() else None, c["physical_from_day"],
              nans(T_mN, m=mp), f"the thrust from day {c['physical_from_day']:g}",
              f"max |T_axis| {g(vp)} mN from day {c['physical_from_day']:g}"))
    if conflict and out[-1].reproduced is False and not out[-1].reason:
        out[-1].reason = conflict

    c = C["micro_forces"]
    m = _after(t, c["from_day"])
    vt = mx(tr_uN, m)
    vc = mx(cf_uN, m)
    lo, hi = c["min_uN"], c["max_uN"]
    why = ""
    phys = ("each in [F_hold/sqrt(10), F_hold sqrt(10)) from day 5 on", None, c["from_day"], 0,
            "", "no hold forces (hold_histories) for this history")
    ours = (f"max transverse {g(vt)} uN, Coulomb {g(vc)} uN from day {c['from_day']:g} "
            f"(overall {g(mx(tr_uN))}, {g(mx(cf_uN))} uN)")
    if "hold_transverse_N" in h and "hold_coulomb_N" in h:
        ht = mx(np.abs(np.asarray(h["hold_transverse_N"], dtype=float).reshape(-1, 2)) * 1e6, m)
        hc = mx(np.abs(np.asarray(h["hold_coulomb_N"], dtype=float).reshape(-1)) * 1e6, m)
        ours += f"; holding the configuration needs {g(ht)}, {g(hc)} uN (design.hold_forces)"
        if max(ht, hc) >= hi:
            why = (f"conflicts with the attitude and length claims: holding the target "
                   f"configuration against the SRP needs {g(ht)} uN transverse and {g(hc)} uN "
                   f"Coulomb force (design.hold_forces), at or above {hi:.3g} uN")
        f = ORDER_FACTOR
        phys = (f"transverse in [{ht / f:.3g}, {ht * f:.3g}) uN, Coulomb in [{hc / f:.3g}, "
                f"{hc * f:.3g}) uN from day {c['from_day']:g} on (of the order of the hold "
                f"forces)",
                bool(ht / f <= vt < ht * f and hc / f <= vc < hc * f) if m.any() else None,
                c["from_day"], nans(tr_uN, cf_uN, m=m),
                f"the transverse and Coulomb forces from day {c['from_day']:g}",
                "outside the order of the hold forces")
    add("micro_forces", "Coulomb and transverse forces of the order of micronewtons", "~ uN",
        f"transverse (T/(Ld/2)) and Coulomb forces each in [{lo:.3g}, {hi:.3g}) uN from day "
        f"{c['from_day']:g} on",
        ours, bool(lo <= vt < hi and lo <= vc < hi) if m.any() else None, c["from_day"],
        impossible=why, nan=nans(tr_uN, cf_uN, m=m),
        window=f"the transverse and Coulomb forces from day {c['from_day']:g}", phys=phys)

    c = C["charge"]
    v = mx(q1_uC)
    hit = _at_limit(q1, lim.get("charge_C"))
    limit = ""
    if hit.any():
        limit = (f"limits.charge_C = {lim['charge_C'] * 1e6:g} uC, reached in {int(hit.sum())} "
                 f"samples ({hit.sum() * dt_h:.3g} h)")
    add("charge", "peak charge about 2.3 uC", "~2.3 uC",
        f"peak |q1| in [{c['min_uC']:g}, {c['max_uC']:g}) uC",
        f"peak |q1| {g(v)} uC",
        bool(c["min_uC"] <= v < c["max_uC"]) if q1_uC.size else None,
        nan=nans(q1_uC), window="q1 over the run", limit=limit)
    return out


def _settle_day(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """The first sample time from which err < tol holds to the end (nan: never; a NaN
    sample of err counts as not settled)."""
    bad = np.nonzero(~(err < tol))[0]
    if bad.size == 0:
        return float(t[0]) if len(t) else float("nan")
    k = int(bad[-1]) + 1
    return float(t[k]) if k < len(t) else float("nan")


def metrics(h: Mapping[str, np.ndarray], *, target_Ld_m: float = 35.0,
            period_days: float | None = None) -> dict[str, float]:
    """The numbers of the sweep and comparison tables (docs/design.md §6, §7) from histories `h`:
    settling times to the claims' tolerances, the errors after them, peaks and late maxima
    (the windows of evaluate_claims, the one-period ones from the scenario's period_days)."""
    C = CRITERIA
    per = _period_scale(h, period_days)
    t = np.asarray(h["t_days"], dtype=float)
    if len(t) == 0:
        return {}
    pe = np.asarray(h["pos_err_km"], dtype=float)
    ang = np.maximum(np.abs(h["alpha"]), np.abs(h["beta"]))
    dL = np.abs(np.asarray(h["Ld_m"], dtype=float) - target_Ld_m)
    T = np.abs(np.asarray(h["thrust_N"], dtype=float).reshape(-1, 3)).max(axis=1)
    tr = np.abs(np.asarray(h["transverse_N"], dtype=float).reshape(-1, 2)).max(axis=1)
    cf = np.abs(np.asarray(h["coulomb_N"], dtype=float).reshape(-1))
    q = np.abs(np.asarray(h["q1_C"], dtype=float).reshape(-1))

    def late(a: np.ndarray, day: float) -> float:
        m = _after(t, day)
        return float(np.max(a[m])) if m.any() else float("nan")

    return {
        "t_end_days": float(t[-1]),
        "settle_pos_days": _settle_day(t, pe, C["position"]["max_km"]),
        "settle_angles_days": _settle_day(t, ang, C["attitude"]["max_rad"]),
        "settle_length_days": _settle_day(t, dL, C["length"]["tol_m"]),
        "pos_err_after30_km": late(pe, C["position"]["from_day"]),
        "angle_after_period_rad": late(ang, C["attitude"]["from_day"] * per),
        "length_err_after_period_m": late(dL, C["length"]["from_day"] * per),
        "thrust_peak_mN": float(np.max(T)) * 1e3,
        "thrust_after5_mN": late(T, C["thrust_late"]["from_day"]) * 1e3,
        "transverse_after5_uN": late(tr, C["micro_forces"]["from_day"]) * 1e6,
        "coulomb_after5_uN": late(cf, C["micro_forces"]["from_day"]) * 1e6,
        "charge_peak_uC": float(np.max(q)) * 1e6,
    }


# ---------------------------------------------------------------------------------------------
# timing


def _stats(a: np.ndarray, scale: float = 1.0) -> dict[str, float] | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return None
    a = a * scale
    return {"n": int(a.size), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(np.max(a)), "mean": float(np.mean(a))}


def _first_by(key: np.ndarray, values: np.ndarray) -> dict[int, float]:
    """key -> value of the first occurrence of each key (log order)."""
    out: dict[int, float] = {}
    for k, v in zip(key.tolist(), values.tolist()):
        if k not in out:
            out[k] = v
    return out


def timing(log: Any, run: Mapping[str, Any] | None, period_s: float) -> dict[str, Any]:
    """Timing figures of a SIL log (logio.LogData) and its run.json (docs/sil.md, Reading
    the report (b)). The real-time factor is simulated time over wall time: simulated time
    is the count of distinct state seqs (END_OF_RUN aside; a re-sent state is the same
    step) times the control period `period_s`, wall time the plant's summary wall_s, else
    the span of the states' wall_ns."""
    run = run or {}
    st, cm, he = log.state, log.command, log.health
    out: dict[str, Any] = {"mode": run.get("mode", "lockstep"), "speed": run.get("speed")}
    out["compute_us"] = _stats(np.asarray(cm.get("compute_ns", [])), 1e-3)
    seq = np.asarray(st.get("seq", []))
    flags = np.asarray(st.get("flags", []))
    resend = np.asarray(st.get("resend", []))
    normal = (flags & 1) == 0 if flags.size else np.zeros(0, bool)
    first = normal & (resend == 0) if resend.size else normal
    out["states"] = int(normal.sum())  # state messages, re-sends included
    out["state_resends"] = int((normal & (resend > 0)).sum()) if resend.size else 0
    out["end_of_run_messages"] = int((~normal).sum()) if flags.size else 0
    out["commands"] = int(len(cm.get("seq", [])))
    # latency measured by the logger's receive clock (us): state k -> command answering k
    if len(seq) and len(cm.get("state_seq", [])) and "log_us" in st and "log_us" in cm:
        s_t = _first_by(seq[first], np.asarray(st["log_us"])[first])
        c_t = _first_by(np.asarray(cm["state_seq"]), np.asarray(cm["log_us"]))
        ks = sorted(set(s_t) & set(c_t))
        lat = np.array([c_t[k] - s_t[k] for k in ks], dtype=float)
        out["latency_state_to_command_us"] = _stats(lat)
        nxt = [(c_t[k], s_t[k + 1]) for k in ks if k + 1 in s_t]
        if nxt:
            plant = np.array([b - a for a, b in nxt], dtype=float)
            out["plant_step_command_to_next_state_us"] = _stats(plant)
        if run.get("mode", "lockstep") == "lockstep":
            rt = [s_t[k + 1] - s_t[k] for k in ks if k + 1 in s_t]
            out["round_trip_state_to_next_state_us"] = _stats(np.array(rt, dtype=float))
        out["latency_note"] = ("measured with the logger's receive times (one clock, the same "
                               "loopback path for both messages); the messages carry no receive "
                               "time, so this includes the logger's own delivery jitter")
    if len(seq) and "wall_ns" in st:
        w = np.asarray(st["wall_ns"], dtype=float)[first]
        if w.size > 1:
            out["state_publish_interval_us"] = _stats(np.diff(w), 1e-3)
    # real-time factor: one simulated step per distinct seq, however often it was sent
    steps = int(np.unique(seq[normal]).size) if seq.size == normal.size else 0
    out["simulated_steps"] = steps
    sim_s = steps * period_s
    wall = None
    summ = run.get("sim_summary") or {}
    if summ.get("wall_s"):
        wall = float(summ["wall_s"])
    elif len(seq) and "wall_ns" in st and len(st["wall_ns"]) > 1:
        wall = float((np.max(st["wall_ns"]) - np.min(st["wall_ns"])) * 1e-9)
    out["simulated_s"] = sim_s
    out["wall_s"] = wall
    out["real_time_factor"] = (sim_s / wall) if wall else None
    if summ:
        out["plant_summary"] = summ
    # paced: command period jitter
    if run.get("mode") == "paced" and run.get("speed") and len(cm.get("log_us", [])) > 2:
        dtw = period_s / float(run["speed"]) * 1e6
        iv = np.diff(np.asarray(cm["log_us"], dtype=float))
        out["command_interval_us"] = _stats(iv)
        out["command_jitter_us"] = _stats(np.abs(iv - dtw))
        out["nominal_period_us"] = dtw
    # health counters: the last (final) health message
    if len(he.get("seq", [])):
        i = int(np.argmax(np.asarray(he["seq"])))
        out["health"] = {k: int(np.asarray(he[k])[i]) for k in
                         ("steps", "overruns", "deadline_slips", "stale_inputs", "rejected",
                          "duplicates", "last_error", "mode") if k in he}
        if "flags" in he:
            out["health"]["final"] = bool(int(np.asarray(he["flags"])[i]) & 1)
        out["health_messages"] = int(len(he["seq"]))
    if len(cm.get("flags", [])):
        f = np.asarray(cm["flags"])
        out["command_flags"] = {"limit_thrust": int(((f & 1) > 0).sum()),
                                "limit_torque": int(((f & 2) > 0).sum()),
                                "limit_charge": int(((f & 4) > 0).sum()),
                                "stale": int(((f & 8) > 0).sum()),
                                "safe": int(((f & 16) > 0).sum()),
                                "input_error": int(((f & 32) > 0).sum())}
    return out


# ---------------------------------------------------------------------------------------------
# accuracy


def accuracy(sil: Any, ref: Any, scenario: Any, window_steps: int | None = None,
             tol: float = ACCURACY_TOL) -> dict[str, Any]:
    """Largest difference between the SIL trajectory and the reference closed loop over the
    first `window_steps` steps (both truth/state arrays), per state component relative to
    the component's scale = max(|X_i - Xr_i|) over the window (both runs; floored at 1e-12
    |Xr_i| + 1e-300), and of the commands relative to their largest magnitude."""
    p = _params(scenario)
    Xr = model.target_state(p, scenario)
    s_seq, _, s_X = trajectory(sil)
    r_seq, _, r_X = trajectory(ref)
    n = min(len(s_X), len(r_X))
    if window_steps is not None:
        n = min(n, int(window_steps) + 1)
    if n == 0:
        return {"steps": 0, "note": "no common steps"}
    if not (np.array_equal(s_seq[:n], np.arange(n)) and np.array_equal(r_seq[:n], np.arange(n))):
        return {"steps": 0, "note": "the sequence numbers are not 0..n-1"}
    A, B = s_X[:n], r_X[:n]
    scale = np.maximum(np.max(np.abs(A - Xr), axis=0), np.max(np.abs(B - Xr), axis=0))
    scale = np.maximum(scale, 1e-12 * np.abs(Xr) + 1e-300)
    d = np.abs(A - B)
    rel = d / scale
    worst = np.max(rel, axis=0)
    kw = np.argmax(rel, axis=0)
    comp = {STATE_NAMES[i]: {"max_abs": float(np.max(d[:, i])), "scale": float(scale[i]),
                             "max_rel": float(worst[i]), "at_step": int(kw[i])}
            for i in range(NX)}
    out: dict[str, Any] = {"steps": int(n - 1), "states_compared": int(n), "tol": tol,
                           "components": comp, "max_rel": float(np.max(worst)),
                           "within_tol": bool(np.max(worst) <= tol),
                           "first_step_over_tol": (int(np.nonzero(np.max(rel, axis=1) > tol)[0][0])
                                                   if np.any(rel > tol) else None)}
    # commands
    cs, cr = sil.command, ref.command
    if len(cs.get("state_seq", [])) and len(cr.get("state_seq", [])):
        si = _first_index(np.asarray(cs["state_seq"]))
        ri = _first_index(np.asarray(cr["state_seq"]))
        ks = [k for k in range(n - 1) if k in si and k in ri]
        if ks:
            cmp = {}
            for f in ("thrust_N", "torque_Nm", "q_C", "u"):
                a = np.asarray(cs[f])[[si[k] for k in ks]]
                b = np.asarray(cr[f])[[ri[k] for k in ks]]
                sc = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), 1e-300)
                cmp[f] = {"max_abs": float(np.max(np.abs(a - b))),
                          "max_rel": float(np.max(np.abs(a - b)) / sc), "scale": sc}
            out["commands"] = cmp
    return out


def _first_index(keys: np.ndarray) -> dict[int, int]:
    out: dict[int, int] = {}
    for i, k in enumerate(keys.tolist()):
        out.setdefault(k, i)
    return out


# ---------------------------------------------------------------------------------------------
# diagnostics of a diverged run


def divergence_diagnostics(scenario: Any, taus: np.ndarray | None = None,
                           Xs: np.ndarray | None = None, max_points: int = 200
                           ) -> dict[str, Any]:
    """Why a run diverged (docs/control.md §8), from the reference controller's design and the
    logged states: closed-loop eigenvalues at X0, the eps weight, SRP vs gravity-gradient
    torque at X0, and ||T1||/||T0||, ||T2||/||T0|| along the run."""
    out: dict[str, Any] = {}
    try:
        ctrl = control.ReferenceController(scenario)
    except Exception as e:  # noqa: BLE001
        return {"error": f"reference controller unavailable: {type(e).__name__}: {e}"}
    p = _params(scenario)
    d = ctrl.d
    try:
        dg = control.diagnostics(ctrl, eps_rate_ratios=())
        ev = np.asarray(dg["eig_Acl"])
        out["eig_Acl"] = [[float(z.real), float(z.imag)] for z in sorted(ev, key=lambda z: z.real)]
        out["hurwitz"] = bool(dg["hurwitz"])
        out["tconst_fastest_s"] = float(dg["tconst_fastest_s"])
        out["tconst_slowest_s"] = float(dg["tconst_slowest_s"])
        out["care_residual"] = float(dg["care_residual"])
    except Exception as e:  # noqa: BLE001
        ev = np.linalg.eigvals(d.Acl)
        out["eig_Acl"] = [[float(z.real), float(z.imag)] for z in sorted(ev, key=lambda z: z.real)]
        out["diagnostics_error"] = str(e)
    # the applied loop (U only, no auxiliary v) at X0
    Bx = control.B(d.X0, ctrl.p)
    K = (d.Rinv[:6, None] * Bx.T) @ d.T0
    ev_u = np.linalg.eigvals(d.A0 - Bx @ K)
    out["eig_applied_U_only"] = [[float(z.real), float(z.imag)]
                                 for z in sorted(ev_u, key=lambda z: z.real)]
    # the eps weight: e^T Q e term by term at X0
    e = d.X0 - d.Xr
    q = np.diag(d.Q)
    terms = q * e * e
    out["weights_at_X0"] = {
        "e": e.tolist(), "Q_diag": q.tolist(), "Q_e2": terms.tolist(),
        "eps_term": float(terms[5]), "others_sum": float(terms.sum() - terms[5]),
        "eps_share": float(terms[5] / terms.sum()) if terms.sum() > 0 else None,
        "eps": float(d.X0[5]),
        "note": "Q66 e6^2 with eps ~ 1e-7: the length error costs next to nothing",
    }
    U0 = ctrl.control(0.0, d.X0)
    M0 = ctrl.M(0.0, d.X0)
    out["weights_at_X0"]["M_R_M"] = float(np.sum(M0 * M0 / d.Rinv))
    out["weights_at_X0"]["U0"] = U0.tolist()
    cmd0 = ctrl.step(0.0, d.X0)
    out["command_at_X0"] = {"thrust_N": cmd0.thrust_N.tolist(),
                            "torque_Nm": cmd0.torque_Nm.tolist(),
                            "coulomb_N": float(cmd0.coulomb_N), "q_C": cmd0.q_C.tolist(),
                            "flags": int(cmd0.flags)}
    # SRP torque vs gravity-gradient torque at X0
    X0 = d.X0
    Ld = X0[5] * p.l
    cb = math.cos(X0[4])
    dsrp = model.srp_generalised(p, 0.0, X0)
    bmw2 = p.b * p.m * p.omega**2
    T_srp = np.array([dsrp[3] * bmw2 * Ld * Ld * cb * cb, dsrp[4] * bmw2 * Ld * Ld])

    def gg(X):
        rows = model.deriv_terms(p, 0.0, X, srp=False)
        a = float(rows[9][2] + rows[9][3]) * bmw2 * (X[5] * p.l) ** 2 * math.cos(X[4]) ** 2
        b = float(rows[10][2] + rows[10][3]) * bmw2 * (X[5] * p.l) ** 2
        return np.array([a, b])

    T_gg = gg(X0)
    hstep = 1e-6
    stiff = []
    for i in (3, 4):
        Xp, Xm = X0.copy(), X0.copy()
        Xp[i] += hstep
        Xm[i] -= hstep
        stiff.append(float((gg(Xp)[i - 3] - gg(Xm)[i - 3]) / (2 * hstep)))
    out["torques_at_X0"] = {
        "srp_Nm": T_srp.tolist(), "gravity_gradient_Nm": T_gg.tolist(),
        "gravity_gradient_per_rad_Nm": stiff,
        "srp_over_gg_per_rad": [float(abs(T_srp[j]) / abs(stiff[j])) if stiff[j] else None
                                for j in range(2)],
    }
    # theta-D series along the run
    if Xs is not None and len(Xs):
        n = len(Xs)
        idx = np.unique(np.r_[np.linspace(0, n - 1, min(n, max_points)).astype(int),
                              np.arange(max(0, n - 10), n)])
        rows = []
        for i in idx:
            X = np.asarray(Xs[i], dtype=float)
            tau = float(taus[i]) if taus is not None else math.inf
            try:
                r = control.series_ratios(ctrl, X, tau)
                rows.append([float(tau / p.omega / 86400.0), r["T1/T0"], r["T2/T0"],
                             float(X[11] / X[5])])
            except Exception:  # noqa: BLE001 - a state outside the design model's domain
                rows.append([float(tau / p.omega / 86400.0), float("nan"), float("nan"),
                             float("nan")])
        arr = np.array(rows)
        out["series"] = {"t_days": arr[:, 0].tolist(), "T1/T0": arr[:, 1].tolist(),
                         "T2/T0": arr[:, 2].tolist(), "eps_rate_ratio": arr[:, 3].tolist(),
                         "max_T1/T0": float(np.nanmax(arr[:, 1])) if np.isfinite(arr[:, 1]).any() else None,
                         "max_T2/T0": float(np.nanmax(arr[:, 2])) if np.isfinite(arr[:, 2]).any() else None}
    return out


# ---------------------------------------------------------------------------------------------
# figures


def _plt():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def figures(h: Mapping[str, np.ndarray], out_dir: str | os.PathLike, title: str = "",
            ref: Mapping[str, np.ndarray] | None = None,
            diag: Mapping[str, Any] | None = None) -> list[Path]:
    """The paper's Figs. 4-12 as PNG files (and fig13_series.png for a diverged run)."""
    plt = _plt()
    out = Path(out_dir)
    t = h["t_days"]
    files: list[Path] = []

    def save(fig, name):
        fig.suptitle(f"{title}" if title else "", fontsize=9)
        p = out / name
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)

    def refplot(ax, key, fn, label="reference"):
        if ref is not None and key in ref and len(ref["t_days"]):
            ax.plot(ref["t_days"], fn(ref[key]), "k--", lw=0.8, label=label)

    # Fig 4: SRP forces
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    for i, c in enumerate("XYZ"):
        ax[0].plot(t, h["srp1_N"][:, i] * 1e6, label=f"F1 {c}")
        ax[1].plot(t, h["srp2_N"][:, i] * 1e6, label=f"F2 {c}")
        ax[2].plot(t, h["srp_diff_N"][:, i] * 1e6, label=f"Fd {c}")
    ax[0].set_ylabel("SRP sat. 1 [uN]")
    ax[1].set_ylabel("SRP sat. 2 [uN]")
    ax[2].set_ylabel("differential (m2 F1 - m1 F2)/m [uN]")
    ax[2].set_xlabel("t [days]")
    for a in ax:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    save(fig, "fig04_srp.png")

    # Fig 5: trajectory of C
    P = h["pos_km"]
    fig = plt.figure(figsize=(10, 8), constrained_layout=True)
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.plot(P[:, 0], P[:, 1], P[:, 2], lw=0.8)
    ax3.scatter([0], [0], [0], c="k", marker="+")
    ax3.set_xlabel("X-X_L2 [km]")
    ax3.set_ylabel("Y [km]")
    ax3.set_zlabel("Z [km]")
    for k, (i, j, lab) in enumerate([(0, 1, "XY"), (0, 2, "XZ"), (1, 2, "YZ")]):
        a = fig.add_subplot(2, 2, k + 2)
        a.plot(P[:, i], P[:, j], lw=0.8)
        a.plot(P[:1, i], P[:1, j], "go", ms=4, label="start")
        a.plot([0], [0], "k+", ms=10, label="L2")
        a.set_xlabel(f"{'XYZ'[i]}{'-X_L2' if i == 0 else ''} [km]")
        a.set_ylabel(f"{'XYZ'[j]} [km]")
        a.set_title(lab, fontsize=8)
        a.grid(alpha=0.3)
        if k == 0:
            a.legend(fontsize=7)
    save(fig, "fig05_trajectory.png")

    def history_fig(name, series, ylabel, ref_key, ref_label="reference"):
        """One panel: SIL histories against days, with the reference's ref_key dashed."""
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        for label, y in series:
            ax.plot(t, y, label=label)
        refplot(ax, ref_key, lambda v: v, ref_label)
        ax.set(xlabel="t [days]", ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        save(fig, name)

    # Figs 6-8: position error, libration angles, separation
    history_fig("fig06_position_error.png", [("SIL", h["pos_err_km"])], "|r_C - r_L2| [km]",
                "pos_err_km")
    history_fig("fig07_libration.png", [("alpha", h["alpha"]), ("beta", h["beta"])], "[rad]",
                "alpha", "reference alpha")
    history_fig("fig08_length.png", [("SIL", h["Ld_m"])], "Ld [m]", "Ld_m")

    # Fig 9: thrust
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    for i, c in enumerate("XYZ"):
        ax.plot(t, h["thrust_N"][:, i] * 1e3, label=f"T_{c}")
    ax.axhline(1.5, color="r", lw=0.6, ls=":")
    ax.axhline(-1.5, color="r", lw=0.6, ls=":", label="+-1.5 mN (paper)")
    ax.set(xlabel="t [days]", ylabel="thrust [mN]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig09_thrust.png")

    # Fig 10: libration control
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    ax[0].plot(t, h["torque_Nm"][:, 0], label="T_alpha")
    ax[0].plot(t, h["torque_Nm"][:, 1], label="T_beta")
    ax[0].set_ylabel("torque [N m]")
    ax[1].plot(t, h["transverse_N"][:, 0] * 1e6, label="T_alpha/(Ld/2)")
    ax[1].plot(t, h["transverse_N"][:, 1] * 1e6, label="T_beta/(Ld/2)")
    ax[1].set_ylabel("transverse force [uN]")
    ax[1].set_xlabel("t [days]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    save(fig, "fig10_libration_control.png")

    # Fig 11: Coulomb force
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.plot(t, h["coulomb_N"] * 1e6, label="applied (plant, true Debye length)")
    ax.set(xlabel="t [days]", ylabel="Coulomb force T_L [uN]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig11_coulomb.png")

    # Fig 12: charge
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.plot(t, h["q1_C"] * 1e6, label="q1")
    ax.set(xlabel="t [days]", ylabel="q1 [uC]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, "fig12_charge.png")

    if diag and diag.get("series"):
        s = diag["series"]
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        ax.semilogy(s["t_days"], s["T1/T0"], ".-", label="||T1||/||T0||")
        ax.semilogy(s["t_days"], s["T2/T0"], ".-", label="||T2||/||T0||")
        ax.set(xlabel="t [days]", ylabel="ratio (spectral norm)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        save(fig, "fig13_series.png")
    return files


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


def claim_dict(c: Claim) -> dict[str, Any]:
    """A claim for summary.json / study.json: its fields and both verdicts."""
    return asdict(c) | {"verdict": c.verdict, "physical_verdict": c.physical_verdict}


def scenario_limits(s: Any) -> dict[str, float]:
    """The scenario's chosen limits that a claim's value can be reached through."""
    lim = getattr(s, "limits", None)
    out: dict[str, float] = {}
    for k in ("thrust_N", "charge_C"):
        v = getattr(lim, k, None) if lim is not None else None
        if v is not None:
            out[k] = float(v)
    return out


def claims_rows(claims: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown: the claims table of docs/claims.md §1 (claim dicts of `claim_dict`)."""
    L = ["| claim | paper (ref) | strict criterion | strict verdict | physical criterion | "
         "physical verdict | ours | chosen limit |",
         "|---|---|---|---|---|---|---|---|"]
    for c in claims:
        sv = f"**{c['verdict']}**" + (f" ({c['reason']})" if c.get("reason") else "")
        pv = (f"**{c['physical_verdict']}**"
              + (f" ({c['physical_reason']})" if c.get("physical_reason") else ""))
        lim = f"through a chosen limit: {c['limit']}" if c.get("limit") else "-"
        L.append(f"| {c['claim']} | {c['paper']} ({c.get('ref', '')}) | {c['criterion']} | {sv} "
                 f"| {c.get('physical_criterion', '')} | {pv} | {c['ours']} | {lim} |")
    return L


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
    if ref is not None:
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
        "thrust_bound": asdict(bound) if bound else None,
        "thrust_bound_unavailable": bound_unavailable,
        "criteria": CRITERIA, "timing": tim, "accuracy": acc, "diagnostics": diag,
        "figures": [f.name for f in figs],
    }
    (rd / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    md = _markdown(summary, claims, s)
    p = rd / "report.md"
    p.write_text(md)
    return p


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
    L.append(f"- network: {'private namespace, links ' + str(sm.get('links')) if sm.get('isolated') else 'current namespace (explicit LCM URL)'}")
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
                 + (f", first over at step {a['first_step_over_tol']}" if a.get('first_step_over_tol') is not None else "")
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
                L.append(f"- command at X0: thrust {np.round(np.array(c0['thrust_N']), 6).tolist()} N, "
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
    L.append("## Figures")
    L.append("")
    for f in sm.get("figures", []):
        L.append(f"![{f}]({f})")
        L.append("")
    return "\n".join(L) + "\n"
