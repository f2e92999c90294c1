"""The paper's claims (docs/model.md §7) as verdicts: the criteria derived in docs/claims.md
(`CRITERIA`), `evaluate_claims` (strict and physical verdicts of a run's histories), the hold
thrust along a run (`hold_histories`) and the settling metrics of the study's tables
(`metrics`)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import design
from .scenario import NX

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
