"""report.metrics, report._settle_day, the NaN rule of the claims and the orbital period, on
synthetic histories whose answers are known by construction or in closed form.

The histories are piecewise constant on a grid of 1/64 day (exact in binary), so that every
window edge and every settling time is a grid point and each expected number can be read
off the construction. No C program is needed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ctfsil import report
from ctfsil.report import CRITERIA, PERIOD_DAYS, evaluate_claims

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "harness" / "scenarios" / "paper.json"
DT = 1.0 / 64.0  # days


def grid(days: float = 60.0) -> np.ndarray:
    return np.arange(int(round(days / DT)) + 1) * DT


def at(t: np.ndarray, day: float) -> int:
    """The index of grid point `day` (an exact multiple of DT)."""
    k = int(round(day / DT))
    assert t[k] == day
    return k


def staircase() -> dict[str, np.ndarray]:
    """A 60-day history with known metrics (docs/design.md §6, §7 tables), see KNOWN."""
    t = grid()
    pe = np.where(t < 15.0, 500.0, np.where(t < 45.0, 0.5, 0.3))
    pe[at(t, 33.0)] = 5.0  # one excursion over the 2.9 km of CRITERIA at day 33
    alpha = np.where(t < 10.0, 0.2, 0.0004)
    beta = np.where(t < 10.0, -0.3, -0.0002)
    beta[(t >= 50.0) & (t < 51.0)] = -0.0006
    Ld = np.where(t < 20.0, 25.0, np.where(t < 50.0, 35.05, 34.98))
    T = np.full((len(t), 3), 1e-4)
    T[0, 0], T[1, 1] = 2e-3, -2.5e-3
    T[at(t, 5.0), 2] = -0.14e-3  # on the first day of the "from day 5 on" window
    tr = np.c_[np.where(t < 5.0, 50e-6, 1e-6), np.where(t < 5.0, 50e-6, 1e-6)]
    tr[at(t, 7.0), 1] = -3.1e-6
    cf = np.where(t < 5.0, 20e-6, 2e-6)
    cf[at(t, 8.0)] = 2.5e-6
    q1 = np.full(len(t), 1e-6)
    q1[at(t, 3.0)] = -2.3e-6
    return {"t_days": t, "pos_err_km": pe, "alpha": alpha, "beta": beta, "Ld_m": Ld,
            "thrust_N": T, "transverse_N": tr, "coulomb_N": cf, "q1_C": q1}


KNOWN = {
    "t_end_days": 60.0,
    "settle_pos_days": 33.0 + DT,  # the sample after the last excursion over 2.9 km
    "settle_angles_days": 10.0,  # max(|alpha|, |beta|) < 0.001 rad from day 10
    "settle_length_days": 20.0,  # |Ld - 35| < 0.1 m from day 20
    "pos_err_after30_km": 5.0,
    "angle_after_period_rad": 0.0006,  # beta on day 50
    "length_err_after_period_m": 0.05,
    "thrust_peak_mN": 2.5,
    "thrust_after5_mN": 0.14,
    "transverse_after5_uN": 3.1,
    "coulomb_after5_uN": 2.5,
    "charge_peak_uC": 2.3,
}


def test_metrics_of_a_history_with_known_answers():
    m = report.metrics(staircase())
    assert set(m) == set(KNOWN)
    for k, v in KNOWN.items():
        assert m[k] == pytest.approx(v, rel=1e-12), k


def test_metrics_of_an_empty_history_are_empty():
    h = {k: np.zeros((0,) + v.shape[1:]) for k, v in staircase().items()}
    assert report.metrics(h) == {}


def test_metrics_one_period_windows_follow_the_scenario_period():
    # with a 52-day period the day-50 excursion of beta and the 35.05 m stretch are before it
    m = report.metrics(staircase(), period_days=52.0)
    assert m["angle_after_period_rad"] == pytest.approx(0.0004, rel=1e-12)
    assert m["length_err_after_period_m"] == pytest.approx(0.02, rel=1e-9)
    h = staircase()
    h["period_days"] = np.asarray(52.0)  # as histories() gives it
    assert report.metrics(h)["angle_after_period_rad"] == pytest.approx(0.0004, rel=1e-12)


@pytest.mark.parametrize("key, day, col, changed", [
    # a NaN after day 30 in the position error: its late maximum is unknown (NaN, not the
    # 0.5 km of the other samples) and the error is settled only after the NaN sample
    ("pos_err_km", 40.0, None, {"pos_err_after30_km": None, "settle_pos_days": 40.0 + DT}),
    # a NaN in beta on day 12: the angles settle after it; the one-period maximum is kept
    ("beta", 12.0, None, {"settle_angles_days": 12.0 + DT}),
    # a NaN in alpha on day 55: after one period, so that maximum is unknown too
    ("alpha", 55.0, None, {"settle_angles_days": 55.0 + DT, "angle_after_period_rad": None}),
    ("Ld_m", 59.0, None, {"settle_length_days": 59.0 + DT, "length_err_after_period_m": None}),
    # a NaN thrust sample on day 2 (one axis): the peak is unknown, the from-day-5 max is not
    ("thrust_N", 2.0, 1, {"thrust_peak_mN": None}),
    ("thrust_N", 6.0, 0, {"thrust_peak_mN": None, "thrust_after5_mN": None}),
    ("transverse_N", 6.0, 1, {"transverse_after5_uN": None}),
    ("coulomb_N", 6.0, None, {"coulomb_after5_uN": None}),
    ("q1_C", 59.0, None, {"charge_peak_uC": None}),
])
def test_metrics_keep_a_nan_sample(key, day, col, changed):
    """A NaN sample is never dropped: a maximum over a window holding it is NaN (None
    below), a settling time is after it; every other metric keeps its known value."""
    h = staircase()
    k = at(h["t_days"], day)
    if col is None:
        h[key][k] = np.nan
    else:
        h[key][k, col] = np.nan
    m = report.metrics(h)
    for name, v in KNOWN.items():
        want = changed.get(name, v)
        if want is None:
            assert math.isnan(m[name]), name
        else:
            assert m[name] == pytest.approx(want, rel=1e-12), name


def test_a_nan_at_the_last_sample_never_settles():
    h = staircase()
    h["pos_err_km"][-1] = np.nan
    m = report.metrics(h)
    assert math.isnan(m["settle_pos_days"]) and math.isnan(m["pos_err_after30_km"])
    assert m["settle_angles_days"] == KNOWN["settle_angles_days"]


# --- _settle_day -----------------------------------------------------------------------------


def test_settle_day_of_an_exponential_decay_is_the_closed_form():
    # 100 exp(-t/5) < 1 for t > 5 ln 100: the first grid point after it
    t = grid()
    k = math.floor(5.0 * math.log(100.0) / DT) + 1
    assert report._settle_day(t, 100.0 * np.exp(-t / 5.0), 1.0) == k * DT
    assert k * DT == pytest.approx(23.03125)


def test_settle_day_edge_cases():
    t = grid(10.0)
    err = np.full(len(t), 0.5)
    assert report._settle_day(t, err, 1.0) == 0.0  # below from the start
    err[at(t, 4.0)] = 1.0  # not < tol: the tolerance is strict
    assert report._settle_day(t, err, 1.0) == 4.0 + DT
    err[at(t, 6.0)] = np.nan  # a NaN sample is not settled
    assert report._settle_day(t, err, 1.0) == 6.0 + DT
    err[-1] = 2.0  # over at the last sample: never settled
    assert math.isnan(report._settle_day(t, err, 1.0))
    assert math.isnan(report._settle_day(t[:0], err[:0], 1.0))


# --- NaN and infinite samples in a claim's window ---------------------------------------------


def good() -> dict[str, np.ndarray]:
    """staircase() with every claim met (docs/model.md §7) from its criteria on."""
    h = staircase()
    h["pos_err_km"][h["t_days"] >= 30.0] = 0.5
    h["thrust_N"][:2] = 1e-3
    return h


def test_the_synthetic_history_meets_every_claim():
    v = {c.key: c.reproduced for c in evaluate_claims(good())}
    assert all(v.values()), v


@pytest.mark.parametrize("key, day, spoil", [
    ("position", 40.0, lambda h, k: h["pos_err_km"].__setitem__(k, np.nan)),
    ("attitude", 30.0, lambda h, k: h["alpha"].__setitem__(k, np.nan)),
    ("attitude", 59.0, lambda h, k: h["beta"].__setitem__(k, np.nan)),
    ("length", 28.0, lambda h, k: h["Ld_m"].__setitem__(k, np.nan)),
    ("thrust_max", 1.0, lambda h, k: h["thrust_N"].__setitem__((k, 1), np.nan)),
    ("micro_forces", 6.0, lambda h, k: h["coulomb_N"].__setitem__(k, np.nan)),
    ("micro_forces", 6.0, lambda h, k: h["transverse_N"].__setitem__((k, 0), np.nan)),
    ("charge", 0.0, lambda h, k: h["q1_C"].__setitem__(k, np.nan)),
])
def test_a_nan_in_the_window_fails_the_claim_with_the_reason(key, day, spoil):
    h = good()
    spoil(h, at(h["t_days"], day))
    claims = {c.key: c for c in evaluate_claims(h)}
    c = claims[key]
    assert c.reproduced is False and c.verdict == "NOT reproduced"
    assert c.reason.startswith("1 NaN sample in "), c.reason
    assert all(x.reproduced for k, x in claims.items() if k != key)  # day 1: not thrust_late


def test_nan_samples_are_counted_per_sample_and_only_in_the_window():
    h = good()
    t = h["t_days"]
    h["thrust_N"][at(t, 6.0)] = np.nan  # all three axes of one sample: one sample
    h["thrust_N"][at(t, 7.0), 2] = np.nan
    c = {x.key: x for x in evaluate_claims(h)}
    assert c["thrust_late"].reason.startswith("2 NaN samples in the thrust from day 5")
    h = good()
    h["alpha"][at(h["t_days"], 20.0)] = np.nan  # before one period: not in the window
    h["pos_err_km"][at(h["t_days"], 29.0)] = np.nan  # before day 30
    v = {x.key: x.reproduced for x in evaluate_claims(h)}
    assert v["attitude"] is True and v["position"] is True


def test_a_nan_with_a_thrust_bound_is_a_data_fault_not_physics():
    h = good()
    h["thrust_N"][0, 0] = np.nan
    c = {x.key: x for x in evaluate_claims(h, thrust_bound_N=2.07e-3)}["thrust_max"]
    assert c.verdict == "NOT reproduced" and "NaN" in c.reason and c.impossible == ""


def test_an_infinite_sample_fails_the_claim():
    h = good()
    h["Ld_m"][at(h["t_days"], 40.0)] = np.inf
    c = {x.key: x for x in evaluate_claims(h)}["length"]
    assert c.reproduced is False and c.reason == "" and "max |Ld - 35| inf m" in c.ours


# --- the orbital period ------------------------------------------------------------------------


def test_period_is_two_pi_over_omega_of_the_paper_scenario():
    omega = json.loads(PAPER.read_text())["omega"]
    assert PERIOD_DAYS == pytest.approx(2.0 * math.pi / omega / 86400.0, rel=1e-15)
    assert PERIOD_DAYS == pytest.approx(27.3186, abs=5e-5)  # docs/model.md §7's figure
    assert report.orbital_period_days(omega) == PERIOD_DAYS
    assert CRITERIA["attitude"]["from_day"] == PERIOD_DAYS
    assert CRITERIA["length"]["from_day"] == PERIOD_DAYS


def fake_log(n: int = 5) -> SimpleNamespace:
    """Truth and state arrays of n steps of 10 s (histories() needs the shapes only)."""
    t_s = np.arange(n) * 10.0
    X = np.zeros((n, 12))
    X[:, 5] = 25.0 / 3.89e8
    truth = {"t_s": t_s, "x": X, "thrust_N": np.zeros((n, 3)), "torque_Nm": np.zeros((n, 2)),
             "coulomb_N": np.zeros(n), "q_C": np.zeros((n, 2)), "srp1_N": np.zeros((n, 3)),
             "srp2_N": np.zeros((n, 3))}
    state = {"seq": np.arange(n), "tau": np.zeros(n), "x": X, "resend": np.zeros(n, int)}
    return SimpleNamespace(truth=truth, state=state)


def test_histories_carry_the_period_of_their_scenario(scenario_dict, write_scenario):
    from ctfsil.scenario import load_scenario

    omega = scenario_dict["omega"] / 1.1
    scenario_dict["omega"] = omega
    h = report.histories(fake_log(), load_scenario(write_scenario(scenario_dict)))
    assert float(h["period_days"]) == pytest.approx(2.0 * math.pi / omega / 86400.0,
                                                    rel=1e-15)
    h = report.histories(fake_log(), load_scenario(PAPER))
    assert float(h["period_days"]) == PERIOD_DAYS


def test_one_period_claims_start_at_the_scenario_period():
    h = good()
    h["alpha"][(h["t_days"] >= 28.0) & (h["t_days"] < 30.0)] = 0.02
    h["Ld_m"][(h["t_days"] >= 28.0) & (h["t_days"] < 30.0)] = 34.5
    v = {c.key: c.reproduced for c in evaluate_claims(h)}
    assert v["attitude"] is False and v["length"] is False  # from PERIOD_DAYS = 27.32 d
    claims = {c.key: c for c in evaluate_claims(h, period_days=30.0)}
    assert claims["attitude"].reproduced is True and claims["length"].reproduced is True
    assert "from day 30 on" in claims["attitude"].criterion
    assert claims["attitude"].paper == "< 30 d"
    h["period_days"] = np.asarray(30.0)  # the same from histories()
    v = {c.key: c.reproduced for c in evaluate_claims(h)}
    assert v["attitude"] is True and v["length"] is True
