"""The claims' two readings (docs/claims.md): each criterion just inside and just outside its
edges, strict and physical, on synthetic histories with known answers; the physical bounds
(design.hold_thrust, ThrustBound.catch_N, design.hold_forces) against closed forms and an
independent linearisation of the reference plant; and the claims part of `make run`'s exit
status (study.claims_pass). No C program is needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ctfsil import design, model, report, study
from ctfsil.report import CRITERIA, PERIOD_DAYS, evaluate_claims
from ctfsil.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
TUNED = REPO / "harness" / "scenarios" / "paper-tuned.json"
DT = 1.0 / 64.0  # days, exact in binary


def base() -> dict[str, np.ndarray]:
    """A 60-day history that meets every claim under both readings (with the hold_* keys)."""
    t = np.arange(int(round(60.0 / DT)) + 1) * DT
    early = t < 5.0
    n = len(t)
    return {
        "t_days": t,
        "pos_err_km": np.where(t < 30.0, 100.0, 0.5),
        "alpha": np.where(t < 20.0, 0.1, 1e-4),
        "beta": np.where(t < 20.0, 0.1, -1e-4),
        "Ld_m": np.where(t < 20.0, 25.0, 35.01),
        "thrust_N": np.where(early[:, None], 1.0e-3, 0.05e-3) * np.ones((n, 3)),
        "transverse_N": np.where(early[:, None], 100e-6, 1.0e-6) * np.ones((n, 2)),
        "coulomb_N": np.where(early, 50e-6, 1.0e-6),
        "q1_C": np.where(t < 1.0, 2.3e-6, 1e-6),
        "hold_thrust_N": np.where(early, 1.0e-3, 0.01e-3),
        "hold_transverse_N": np.full((n, 2), 1.0e-6),
        "hold_coulomb_N": np.full(n, 1.0e-6),
    }


def claims(h, **kw) -> dict[str, report.Claim]:
    return {c.key: c for c in evaluate_claims(h, **kw)}


def both(c: report.Claim) -> tuple[str, str]:
    return c.verdict, c.physical_verdict


def test_the_base_history_meets_every_claim_under_both_readings():
    c = claims(base(), thrust_catch_N=2.26e-3)
    assert all(both(x) == ("reproduced", "reproduced") for x in c.values()), \
        {k: both(x) for k, x in c.items()}
    assert all(x.ref.startswith("Sec. 4, Fig") for x in c.values())


# --- the tolerances are the derived numbers ----------------------------------------------------


def test_the_tolerances_follow_from_the_paper_start():
    # docs/claims.md §2: 1 % of the excursion each figure plots, from paper.json's start
    assert CRITERIA["position"]["max_km"] == pytest.approx(
        0.01 * math.sqrt(190.0**2 + 2 * 155.6**2), rel=1e-12)
    assert CRITERIA["attitude"]["max_rad"] == pytest.approx(0.001, rel=1e-12)
    assert CRITERIA["length"]["tol_m"] == pytest.approx(0.1, rel=1e-12)
    assert CRITERIA["thrust_late"]["max_mN"] == pytest.approx(0.15, rel=1e-12)
    lo, hi = CRITERIA["micro_forces"]["min_uN"], CRITERIA["micro_forces"]["max_uN"]
    assert math.log10(lo) == pytest.approx(-0.5) and math.log10(hi) == pytest.approx(0.5)
    assert (CRITERIA["charge"]["min_uC"], CRITERIA["charge"]["max_uC"]) == (2.25, 2.35)


@pytest.mark.parametrize("key, set_to, limit", [
    ("position", lambda h, v: h["pos_err_km"].__setitem__(h["t_days"] >= 30.0, v),
     CRITERIA["position"]["max_km"]),
    ("attitude", lambda h, v: h["beta"].__setitem__(h["t_days"] >= PERIOD_DAYS, -v),
     CRITERIA["attitude"]["max_rad"]),
    ("length", lambda h, v: h["Ld_m"].__setitem__(h["t_days"] >= PERIOD_DAYS, 35.0 - v),
     CRITERIA["length"]["tol_m"]),
])
def test_convergence_claims_edges_both_readings(key, set_to, limit):
    h = base()
    set_to(h, limit * 0.999)
    assert both(claims(h)[key]) == ("reproduced", "reproduced")
    set_to(h, limit * 1.001)
    assert both(claims(h)[key]) == ("NOT reproduced", "NOT reproduced")


def test_an_excursion_before_the_window_does_not_count():
    h = base()
    h["pos_err_km"][h["t_days"] < 30.0] = 1e4
    h["alpha"][h["t_days"] < PERIOD_DAYS - DT] = 0.5
    c = claims(h)
    assert c["position"].reproduced and c["attitude"].reproduced


def test_thrust_peak_strict_and_physical_edges():
    h = base()
    h["thrust_N"][0, 1] = -1.4999e-3  # "less than 1.5 mN"
    assert claims(h, thrust_catch_N=2.26e-3)["thrust_max"].reproduced is True
    h["thrust_N"][0, 1] = -1.5e-3
    c = claims(h, thrust_catch_N=2.26e-3)["thrust_max"]
    assert both(c) == ("NOT reproduced", "reproduced")
    # above the bound at t = 0 the strict reading is not physically possible: not a pass
    h["thrust_N"][0, 1] = -2.259e-3
    c = claims(h, thrust_bound_N=2.07e-3, thrust_catch_N=2.26e-3)["thrust_max"]
    assert both(c) == ("not physically possible", "reproduced")
    assert "2.07 mN" in c.reason
    h["thrust_N"][0, 1] = -2.261e-3
    c = claims(h, thrust_bound_N=2.07e-3, thrust_catch_N=2.26e-3)["thrust_max"]
    assert both(c) == ("not physically possible", "NOT reproduced")
    # a catch thrust below 1.5 mN leaves the paper's 1.5 mN as the physical cap
    h["thrust_N"][0, 1] = -1.6e-3
    assert claims(h, thrust_catch_N=1.0e-3)["thrust_max"].physical_reproduced is False
    # without the bound the physical reading cannot be evaluated: not a pass
    c = claims(h)["thrust_max"]
    assert c.physical_verdict == "not evaluated" and c.physical_reason


def test_a_peak_at_the_chosen_limit_is_marked():
    h = base()
    h["thrust_N"][:3, 0] = 10e-3
    c = claims(h, limits={"thrust_N": 10e-3, "charge_C": 3e-6})
    assert "limits.thrust_N = 10 mN, reached in 3 samples" in c["thrust_max"].limit
    assert c["charge"].limit == ""  # 2.3 uC is below the 3 uC limit
    h["q1_C"][:5] = -3e-6
    c = claims(h, limits={"thrust_N": 10e-3, "charge_C": 3e-6})
    assert "limits.charge_C = 3 uC, reached in 5 samples" in c["charge"].limit
    assert c["charge"].verdict == "NOT reproduced"  # a limit is marked, not excused
    assert claims(h)["charge"].limit == ""  # no limits given


def test_thrust_late_strict_and_physical_edges():
    h = base()
    late = h["t_days"] >= 5.0
    h["thrust_N"][late, 2] = 0.1499e-3
    assert both(claims(h)["thrust_late"]) == ("reproduced", "reproduced")
    h["thrust_N"][late, 2] = 0.1501e-3
    assert both(claims(h)["thrust_late"]) == ("NOT reproduced", "NOT reproduced")
    # high between day 5 and day 30, near zero from day 30: strict fails, physical holds
    h = base()
    mid = (h["t_days"] >= 5.0) & (h["t_days"] < 30.0)
    h["thrust_N"][mid, 0] = 0.5e-3
    h["hold_thrust_N"][h["t_days"] <= 5.0] = 1.0e-3
    c = claims(h)["thrust_late"]
    assert both(c) == ("NOT reproduced", "reproduced")
    assert c.reason.startswith("conflicts with the position claim")  # hold thrust 1 mN
    assert "needs >= 1 mN per axis" in c.reason
    h["thrust_N"][h["t_days"] >= 30.0, 0] = 0.1501e-3
    assert claims(h)["thrust_late"].physical_reproduced is False
    # a day-5 hold thrust below 0.15 mN: no conflict is claimed
    h = base()
    h["hold_thrust_N"][:] = 0.1e-3
    h["thrust_N"][mid, 0] = 0.5e-3
    assert claims(h)["thrust_late"].reason == ""


def test_micro_forces_order_band_edges():
    lo, hi = 10**-0.5, 10**0.5  # uN
    for tr, cf, ok in [(lo * 1.001, 1.0, True), (lo * 0.999, 1.0, False),
                       (hi * 0.999, 1.0, True), (hi * 1.001, 1.0, False),
                       (1.0, hi * 1.001, False), (1.0, lo * 0.999, False)]:
        h = base()
        late = h["t_days"] >= 5.0
        h["transverse_N"][late] = tr * 1e-6
        h["coulomb_N"][late] = cf * 1e-6
        assert claims(h)["micro_forces"].reproduced is ok, (tr, cf)


def test_micro_forces_physical_band_is_the_order_of_the_hold_forces():
    f = 10**0.5
    h = base()
    late = h["t_days"] >= 5.0
    h["hold_transverse_N"][:, 0] = 5e-6  # above the strict band: not physically possible
    h["hold_coulomb_N"][:] = 3e-6
    for tr, cf, ok in [(5 / f * 1.001, 3.0, True), (5 / f * 0.999, 3.0, False),
                       (5 * f * 0.999, 3.0, True), (5 * f * 1.001, 3.0, False),
                       (5.0, 3 * f * 1.001, False), (5.0, 3 / f * 0.999, False)]:
        h["transverse_N"][late, 0] = tr * 1e-6
        h["coulomb_N"][late] = cf * 1e-6
        c = claims(h)["micro_forces"]
        assert c.physical_reproduced is ok, (tr, cf)
        if tr > 10**0.5:
            assert c.verdict == "not physically possible"
            assert "holding the target configuration" in c.reason
    del h["hold_coulomb_N"]
    assert claims(h)["micro_forces"].physical_verdict == "not evaluated"


def test_charge_band_edges():
    for peak, ok in [(2.25, True), (2.2499, False), (2.3499, True), (2.35, False)]:
        h = base()
        h["q1_C"][:] = 1e-6
        h["q1_C"][3] = -peak * 1e-6
        assert both(claims(h)["charge"]) == ((("reproduced",) * 2) if ok
                                            else (("NOT reproduced",) * 2)), peak


def test_a_short_run_evaluates_neither_reading_of_the_late_claims():
    h = {k: v[: int(4.0 / DT)] for k, v in base().items()}
    c = claims(h, thrust_catch_N=2.26e-3, planned_days=54.6)
    for k in ("position", "attitude", "length", "thrust_late", "micro_forces"):
        assert both(c[k]) == ("not evaluated", "not evaluated"), k


def test_a_stopped_run_passes_neither_reading():
    c = claims(base(), stopped="divergence guard", thrust_catch_N=2.26e-3)
    assert all(both(x) == ("NOT reproduced", "NOT reproduced") for x in c.values())


def test_the_report_table_has_both_verdicts_and_the_limit_mark():
    h = base()
    h["q1_C"][:5] = 3e-6
    rows = report.claims_rows([report.claim_dict(c) for c in evaluate_claims(
        h, limits={"charge_C": 3e-6})])
    assert rows[0].count("|") == 9 and "strict verdict" in rows[0]
    assert "physical verdict" in rows[0] and "chosen limit" in rows[0]
    charge = [r for r in rows if r.startswith("| peak charge")][0]
    assert "through a chosen limit: limits.charge_C = 3 uC" in charge
    assert "(Sec. 4, Fig. 12)" in charge


# --- the exit status of make run ----------------------------------------------------------------


def fake(verdict: str, physical: str) -> dict[str, str]:
    return {"verdict": verdict, "physical_verdict": physical}


def test_claims_pass_needs_every_physical_verdict_reproduced():
    ok = [fake("reproduced", "reproduced"), fake("not physically possible", "reproduced"),
          fake("NOT reproduced", "reproduced")]
    assert study.claims_pass(ok) is True  # strict verdicts are reported, not required
    for bad in ("not evaluated", "NOT reproduced", "not physically possible"):
        assert study.claims_pass(ok + [fake("reproduced", bad)]) is False, bad
    assert study.claims_pass([]) is False
    assert study.claims_pass([{"verdict": "reproduced"}]) is False  # no physical verdict


# --- the physical bounds ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tuned():
    return load_scenario(TUNED)


@pytest.fixture(scope="module")
def plant_mode(tuned):
    """The unstable eigenvalue and left eigenvector of the translational motion about L2 from
    a central-difference Jacobian of the reference plant (model.deriv, SRP off), not from the
    controller's F_e."""
    p = model.PlantParams.from_scenario(tuned)
    Xr = model.target_state(p, tuned)
    idx = [0, 1, 2, 6, 7, 8]
    J = np.zeros((6, 6))
    for j, c in enumerate(idx):
        e = np.zeros(12)
        e[c] = 1e-6
        J[:, j] = (model.deriv(p, 0.0, Xr + e, srp=False)
                   - model.deriv(p, 0.0, Xr - e, srp=False))[idx] / 2e-6
    ev, W = np.linalg.eig(J.T)
    k = int(np.argmax(ev.real))
    lam, w = float(ev[k].real), np.real(W[:, k])
    evr, V = np.linalg.eig(J)
    return {"p": p, "Xr": Xr, "idx": idx, "J": J, "lam": lam, "w": w, "evr": evr, "V": V,
            "scale": (tuned.m1 + tuned.m2) * tuned.omega**2 * tuned.l_m}


def state(pm, z: np.ndarray) -> np.ndarray:
    X = pm["Xr"].copy()
    X[pm["idx"]] += z
    return X


def test_hold_thrust_is_zero_at_l2_and_linear_in_the_deviation(tuned, plant_mode):
    md = design.unstable_mode(tuned)
    assert design.hold_thrust(md, plant_mode["Xr"]) == 0.0
    z = np.array([1e-4, -2e-4, 3e-4, 1e-5, 0.0, -1e-5])
    a1 = design.hold_thrust(md, state(plant_mode, z))
    assert a1 > 0
    assert design.hold_thrust(md, state(plant_mode, 3.0 * z)) == pytest.approx(3.0 * a1,
                                                                               rel=1e-9)
    assert design.hold_thrust(md, state(plant_mode, -z)) == pytest.approx(a1, rel=1e-9)
    # vectorised over states
    both_ = design.hold_thrust(md, np.stack([state(plant_mode, z), state(plant_mode, 2 * z)]))
    assert both_ == pytest.approx([a1, 2 * a1], rel=1e-9)


def test_hold_thrust_along_the_eigenvectors_is_the_closed_form(tuned, plant_mode):
    """Along the unstable right eigenvector v (w^T v = 1) with amplitude m: lam |m| /
    ||B^T w||_1 m omega^2 l; along any other eigenvector (w^T v_j = 0): zero."""
    pm = plant_mode
    md = design.unstable_mode(tuned)
    assert md.lam == pytest.approx(pm["lam"], rel=1e-6)
    w = pm["w"]
    ku = int(np.argmax(pm["evr"].real))
    v = np.real(pm["V"][:, ku])
    v = v / (w @ v)
    for m in (1e-5, -3e-4):
        a = design.hold_thrust(md, state(pm, m * v))
        closed = pm["lam"] * abs(m) / np.sum(np.abs(w[3:])) * pm["scale"]
        assert a == pytest.approx(closed, rel=1e-5), m
    for j in range(6):
        if j == ku:
            continue
        vj = pm["V"][:, j]
        zj = 1e-4 * np.real(vj) / np.linalg.norm(vj)  # the real part of a centre pair too
        a = design.hold_thrust(md, state(pm, zj))
        a_u = design.hold_thrust(md, state(pm, 1e-4 * v / np.linalg.norm(v)))
        assert a < 1e-5 * a_u, (j, pm["evr"][j])


def test_the_hold_thrust_holds_the_mode_and_less_lets_it_grow(tuned, plant_mode):
    """With the per-axis thrust a = hold_thrust in the best direction the mode's rate
    w^T (J z + B a) of the plant's linearisation is zero; 1 % less and it grows."""
    pm = plant_mode
    md = design.unstable_mode(tuned)
    w = pm["w"]
    z = np.array([-2e-4, 1.5e-4, -1.5e-4, 1e-6, -1e-6, 0.0])
    m = w @ z
    a = design.hold_thrust(md, state(pm, z)) / pm["scale"]
    for f, sign in ((1.0, 0.0), (0.99, 1.0), (1.01, -1.0)):
        acc = -f * a * np.sign(w[3:]) * np.sign(m)
        rate = w @ (pm["J"] @ z) + w[3:] @ acc
        if sign == 0.0:
            assert abs(rate) < 1e-5 * pm["lam"] * abs(m)
        else:
            assert np.sign(rate) == sign * np.sign(m)


def test_the_bound_at_t0_is_the_hold_thrust_at_x0(tuned, plant_mode):
    pm = plant_mode
    b = design.thrust_lower_bound(tuned)
    X0 = model.initial_state(pm["p"], tuned)
    z0 = (X0 - pm["Xr"])[pm["idx"]]
    closed = pm["lam"] * abs(pm["w"] @ z0) / np.sum(np.abs(pm["w"][3:])) * pm["scale"]
    assert b.per_axis_N == pytest.approx(closed, rel=1e-5)
    assert b.per_axis_N == pytest.approx(design.hold_thrust(design.unstable_mode(tuned), X0),
                                         rel=1e-12)
    assert b.per_axis_N == pytest.approx(2.070e-3, abs=0.5e-6)  # docs/design.md §4


def test_catch_thrust_nulls_the_mode_in_the_given_time(tuned):
    """m' = lam (m - k m0) with k = catch_N / per_axis_N reaches m = 0 at T (integrated)."""
    b = design.thrust_lower_bound(tuned)
    rate = math.log(2.0) / b.doubling_days  # lam omega per day
    for days in (1.0, 5.0, 30.0):
        k = b.catch_N(days) / b.per_axis_N
        assert k > 1.0

        def zero(t, m):
            return m[0]
        zero.terminal = True
        sol = solve_ivp(lambda t, m: [rate * (m[0] - k)], (0.0, 2 * days), [1.0],
                        events=zero, rtol=1e-11, atol=1e-13)
        assert sol.t_events[0][0] == pytest.approx(days, rel=1e-6)
    assert b.catch_N(1e3) == pytest.approx(b.per_axis_N, rel=1e-12)  # long time: the bound


def test_hold_forces_are_the_srp_and_gravity_gradient_closed_forms(tuned):
    """At the target (tether along X, u1 = X, u2 = Y, u3 = Z): the transverse forces cancel
    the SRP torques, 2 |Fd . u2|, 2 |Fd . u3| with Fd = (m2 F1 - m1 F2) / m, and the Coulomb
    force the SRP along the tether plus the tidal stretch Ld (1 + 2(1-nu)/r1^3 + 2 nu/r2^3)
    b m omega^2 (docs/model.md §3, §5)."""
    p = model.PlantParams.from_scenario(tuned)
    tau = np.linspace(0.0, 13.0, 7)
    tr, cf = design.hold_forces(tuned, tau)
    F1, F2 = model.srp_forces(p, tau, tau.shape)
    m = p.m1 + p.m2
    Fd = (p.m2 * F1 - p.m1 * F2) / m
    assert tr[:, 0] == pytest.approx(-2.0 * Fd[:, 1], rel=1e-9, abs=1e-15)
    assert tr[:, 1] == pytest.approx(-2.0 * Fd[:, 2], rel=1e-9, abs=1e-15)
    x = p.x_l2
    r1, r2 = 1.0 + x, x
    b = p.m1 * p.m2 / m**2
    tidal = tuned.target.Ld_m * (1 + 2 * (1 - p.nu) / r1**3 + 2 * p.nu / r2**3) \
        * b * m * tuned.omega**2
    assert cf == pytest.approx(-tidal - Fd[:, 0], rel=1e-9, abs=1e-15)


def test_the_study_table_shows_both_verdicts_per_scenario():
    h = base()
    h["q1_C"][:5] = 3e-6
    cl = [report.claim_dict(c) for c in evaluate_claims(h, limits={"charge_C": 3e-6})]
    rows = study._claims_table([("a", {"claims": cl}), ("b", {"claims": cl})])
    assert "strict criterion" in rows[0] and "physical criterion" in rows[0]
    charge = [r for r in rows if r.startswith("| peak charge")][0]
    assert charge.count("strict **NOT reproduced**; physical **NOT reproduced**") == 2
    assert charge.count("through a chosen limit: limits.charge_C = 3 uC") == 2
