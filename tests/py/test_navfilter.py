"""Self-tests of the independent Python navigation filter (ctfsil.navfilter, docs/navigation.md
§3, §4) that need nothing from C: a synthetic truth from the reference model with SRP
(ctfsil.model), measurements drawn per docs/navigation.md §2, and the filter on them.

The synthetic case (`case` fixture): the paper-tuned scenario with a 60-s control period (the
filter in Python is slow; the spectral radius of J_s h stays below 6 x 3e-3 at 60 s, so Phi's
truncation is still within about 1e-6 of the exponential, far below the noise), OD every 6 h
delivered after 1 h, ranging and angles every period; M = 30 runs of 18 h, each with its initial
state drawn from the filter's P0 about the nominal X0 and its own Sun phase (so that the SRP the
filter's empirical accelerations absorb differs between runs). The tether is held by a PD law on
the truth (`navfilter.hold_law`) standing in for the controller, so that it stays near its
nominal attitude as in closed loop. The nav tuning of the case is derived from the same truth
model: sigma_a the RMS over the Sun phase of the SRP accelerations at X0 (docs/model.md §5),
tau_a the SRP's own time scale 1 / ws.

Criteria (docs/navigation.md §4): NEES of the 12 states ~ chi-square(12) with its 95 % band
[4.404, 23.337]; NIS ~ chi-square(m), a run's time average in the band of chi-square(m N)/N;
a Monte Carlo sample covariance M S_ii / P_ii ~ chi-square(M).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from ctfsil import model
from ctfsil import navfilter as nf
from ctfsil import navstats
from ctfsil.paths import REPO
from ctfsil.scenario import load_scenario

RUNS = 30
HOURS = 18.0
PERIOD_S = 60.0
OD = {"interval_s": 6 * 3600, "latency_s": 3600}
# the transient: the first OD product (epoch 0) is applied after its 1-h latency; the window of
# the statistics starts one hour after that
WINDOW_H = 2.0


@dataclasses.dataclass
class Case:
    p: nf.NavParams
    pp: model.PlantParams
    tau: np.ndarray
    hours: np.ndarray
    X: np.ndarray
    inp: nf.NavInput
    res: nf.NavResult
    sensors: dict
    nav: dict


def _scenario():
    s = load_scenario(REPO / "harness" / "scenarios" / "paper-tuned.json")
    return dataclasses.replace(s, control=dataclasses.replace(s.control, period_s=PERIOD_S),
                               sim=dataclasses.replace(s.sim, rk4_step_s=PERIOD_S))


def _srp_tuning(s, pp: model.PlantParams) -> dict:
    """sigma_a: RMS over a uniform Sun phase of the SRP accelerations at X0 (physical units);
    tau_a = 1 / ws, the time scale on which the Sun line turns (docs/model.md §5)."""
    x0 = nf.NavParams.from_scenario(s, sensors={"od": OD}).x0
    period_tau = 2.0 * np.pi * pp.omega / pp.ws
    ph = np.linspace(0.0, period_tau, 720, endpoint=False)
    d = model.srp_generalised(pp, ph, np.tile(x0, (ph.size, 1)))
    _cX, ca = nf.component_units(pp.l, pp.omega)
    return {"sigma_a": [float(v) for v in np.sqrt(np.mean(d * d, axis=0)) * ca],
            "tau_a_s": 1.0 / pp.ws}


def _truth(p: nf.NavParams, pp: model.PlantParams, tau: np.ndarray, rng: np.random.Generator):
    X0 = np.asarray(p.x0) + rng.standard_normal((RUNS, 12)) * np.asarray(p.D[:12])
    phase = rng.uniform(0.0, 2.0 * np.pi * pp.omega / pp.ws, RUNS)
    k = np.arange(tau.size)
    thrust = np.zeros((tau.size, 3))  # a thrust pattern the filter must account for
    thrust[:, 0] = 2e-4 * np.sign(np.sin(2.0 * np.pi * k / 180.0))
    thrust[:, 1] = -1e-4
    thrust[:, 2] = 1e-4 * np.cos(2.0 * np.pi * k / 300.0)
    return nf.simulate_truth(pp, X0, tau, 1, thrust_N=thrust,
                             law=nf.hold_law(pp, float(p.x0[5])), sun_phase_tau=phase)


@pytest.fixture(scope="module")
def case() -> Case:
    s = _scenario()
    pp = model.PlantParams.from_scenario(s)
    nav = _srp_tuning(s, pp)
    sensors = {"od": OD}
    p = nf.NavParams.from_scenario(s, sensors=sensors, nav=nav)
    K = int(round(HOURS * 3600.0 / PERIOD_S))
    tau = np.arange(K) * p.T
    X, th, tq, qc = _truth(p, pp, tau, np.random.default_rng(20261216))
    inp = nf.generate_measurements(p, tau, X, list(range(1, RUNS + 1)), th, tq, qc)
    res = nf.run_filter(p, inp, truth=X, cov_steps=[K - 1])
    return Case(p, pp, tau, tau / pp.omega / 3600.0, X, inp, res, sensors, nav)


def _window(c: Case) -> np.ndarray:
    return c.hours >= WINDOW_H


def test_design_model_is_the_reference_model_without_srp(case: Case) -> None:
    """g(xi) of the filter (complex-safe transcription) against ctfsil.model.deriv with SRP off
    and the table's nominal constants, along the truth: each row to 4 ulp of its largest
    term; the empirical accelerations add to rows 6..11 and decay at 1 / tau_a exactly."""
    p = case.p
    X = case.X[:, ::60].reshape(-1, 12)
    th = case.inp.thrust_N[:, 1::60].reshape(-1, 3)[: X.shape[0]]
    tq = case.inp.torque_Nm[:, 1::60].reshape(-1, 2)[: X.shape[0]]
    qc = case.inp.q_C[:, 1::60].reshape(-1, 2)[: X.shape[0]]
    a = np.random.default_rng(3).standard_normal((X.shape[0], 6)) * np.asarray(p.sigma_a)
    g = nf.design_deriv(p, np.c_[X, a], th, tq, qc)
    design = model.PlantParams(nu=p.nu, l=p.l, omega=p.omega, omega_B=0.0, m1=case.pp.m1,
                               m2=case.pp.m2, kc=p.kc, debye=p.debye, srp_enabled=False)
    ref, scale = model.deriv_and_scale(design, 0.0, X, th, tq, qc)
    ref[:, 6:] += a
    scale[:, 6:] = np.maximum(scale[:, 6:], np.abs(a))
    assert np.all(np.abs(g[:, :12] - ref) <= 4.0 * np.finfo(float).eps * scale)
    assert np.array_equal(g[:, 12:], -a / p.tau_a)


def test_complex_step_jacobian_against_central_differences(case: Case) -> None:
    """The complex-step Jacobian, scaled (J_s = D^-1 J D), against central differences of step
    1e-4 D_j at states along the truth: the difference is the central scheme's own error,
    O(step^2) truncation plus rounding / step, within 1e-6 of each row's largest entry;
    the structural entries (rows 0..5 d X_i / d X_{6+i} = 1, d a_i' / d a_i = -1/tau_a, the
    accelerations' unit entries) to rounding."""
    p = case.p
    D = np.asarray(p.D[:nf.NXI])
    idx = np.arange(0, case.tau.size, 270)
    xi = np.c_[case.X[0, idx], np.zeros((idx.size, 6))]
    cmd = (case.inp.thrust_N[0, idx], case.inp.torque_Nm[0, idx], case.inp.q_C[0, idx])
    J = nf.design_jacobian(p, xi, *cmd)
    Jc = nf.central_jacobian(p, xi, *cmd, rel=1e-4)
    s = D[None, None, :] / D[None, :, None]
    Js, Jcs = J * s, Jc * s
    rowmax = np.max(np.abs(Js), axis=-1, keepdims=True)
    worst = float(np.max(np.abs(Js - Jcs) / rowmax))
    print(f"complex step vs central differences: {worst:.3g} of the row's largest entry")
    assert worst < 1e-6, worst
    for i in range(6):
        assert np.all(J[:, i, 6 + i] == 1.0)
        assert np.all(J[:, 6 + i, 12 + i] == 1.0)
        assert np.allclose(J[:, 12 + i, 12 + i], -1.0 / p.tau_a, rtol=1e-15, atol=0.0)
    # the spectral radius of J_s h: docs/navigation.md §3.3 gives about 3e-3 at 10 s, so
    # 18e-3 at this case's 60 s; Phi_s's truncation is then within rho^3 / 6 of the exponential
    rho = np.max(np.abs(np.linalg.eigvals(Js * p.T)))
    print(f"spectral radius of J_s h at {PERIOD_S:g} s: {rho:.3g}")
    assert rho < 3e-3 * PERIOD_S / 10.0, rho


def test_nees_inside_band_at_95_percent(case: Case) -> None:
    """NEES of the 12 physical states in the chi-square(12) 95 % band [4.404, 23.337] at about
    95 % of the steps of the window (hours 2 to 18 of the 30 runs). The lower bound 0.90: the
    NEES of one run decorrelates within about an hour (the OD products, every 6 h, and the
    rates' convergence), so 30 runs x 16 h give some 480 independent samples; the fraction's
    binomial spread is then 0.01 and 0.90 is 5 of them below 0.95."""
    ne = case.res.nees[:, _window(case)]
    lo, hi = nf.NEES_BAND_12
    assert (lo, hi) == pytest.approx(chi2.ppf([0.025, 0.975], 12), abs=1e-3)
    frac = float(np.mean((ne >= lo) & (ne <= hi)))
    print(f"NEES: {frac:.4f} of {ne.size} (run, step) inside [{lo}, {hi}], mean {ne.mean():.3f}")
    assert frac >= 0.90, frac
    # not overconfident: the Monte Carlo average over the runs below the 99.9 % point of
    # chi-square(12 M) / M at every step of the window (a conservative filter passes this
    # side; docs/navigation.md §4)
    assert np.all(ne.mean(axis=0) <= chi2.ppf(0.999, 12 * RUNS) / RUNS)


def test_nis_time_averages_in_their_bands(case: Case) -> None:
    """A run's time-averaged NIS of each group updated every step (range m = 1, angles m = 2)
    in the 99 % band of chi-square(m N)/N for at least 90 % of the runs (a consistent filter:
    99 %); the OD updates (two per run in the window) pooled over the runs in the 99 % band
    of chi-square(6 n)/n; gate rejections at most 3x the gate's 0.1 % false-alarm rate."""
    w = _window(case)
    r = case.res
    for g in (1, 2):
        v = r.nis[:, w, g]
        n = np.sum(~np.isnan(v), axis=1)
        assert np.all(n == n[0]) and n[0] >= 900
        m = nf.GROUP_M[g]
        lo, hi = chi2.ppf([0.005, 0.995], m * n[0]) / n[0]
        mean = np.nanmean(v, axis=1)
        print(f"NIS {nf.GROUPS[g]}: pooled mean {np.nanmean(v):.4f}, runs inside the 99 % "
              f"band [{lo:.4f}, {hi:.4f}]: {np.mean((mean >= lo) & (mean <= hi)):.3f}, "
              f"rejected {int(r.rejected[:, g].sum())}")
        assert np.mean((mean >= lo) & (mean <= hi)) >= 0.90, (g, mean, lo, hi)
        steps = np.sum(~np.isnan(r.nis[:, :, g]))
        assert r.rejected[:, g].sum() <= 3.0 * 1e-3 * steps
    v = r.nis[:, w, 0]
    v = v[~np.isnan(v)]
    assert v.size == 2 * RUNS
    lo, hi = chi2.ppf([0.005, 0.995], 6 * v.size) / v.size
    print(f"NIS od: mean {v.mean():.4f} of {v.size} updates, band [{lo:.4f}, {hi:.4f}]")
    assert lo <= v.mean() <= hi, v.mean()
    assert r.unmatched.sum() == 0


def test_innovations_white(case: Case) -> None:
    """The normalised innovations of range and angles: their autocorrelation at lags 1..10,
    averaged over the runs, below the single-run 95 % bound 1.96/sqrt(N) of a white sequence
    at every lag (a correlation common to the runs that one run could not resolve), and at
    most 25 % of the (run, lag) pairs outside that bound (white: 5 %).

    The average is slightly negative at every lag (-0.02 for the range, to -0.05 for beta),
    which lifts the fraction outside to 0.1-0.2: the empirical accelerations' Gauss-Markov
    model lets the tether's rates drift more than the near-constant SRP of the truth does
    (the filter is conservative on them: their normalised errors are about 0.7), so it
    weights each new measurement a little too much. Without SRP in the truth and with the
    process noise off the filter is consistent (test_consistent_when_the_model_is_exact)."""
    w = _window(case)
    r = case.res
    for j in (6, 7, 8):
        rows = [navstats.whiteness_arrays(r.innov[i], r.innov_sigma[i], w, 10) for i in
                range(RUNS)]
        comp = [next(c for c in rr if c["component"] == navstats.INNOV_NAMES[j]) for rr in rows]
        frac = np.mean([c["fraction_outside"] for c in comp])
        rho = np.array([c["rho"] for c in comp])
        n = comp[0]["samples"]
        print(f"whiteness {navstats.INNOV_NAMES[j]}: fraction outside {frac:.3f}, mean rho "
              f"{np.round(rho.mean(axis=0), 3).tolist()}, bound {1.96 / np.sqrt(n):.4f}")
        assert frac <= 0.25, (j, frac)
        assert np.all(np.abs(rho.mean(axis=0)) <= 1.96 / np.sqrt(n)), (j, rho.mean(axis=0))


def test_monte_carlo_covariance_matches_P(case: Case) -> None:
    """At the last step (5 h after the third OD product, the rates long converged) the sample
    second moment of the error over the M = 30 runs against the filter's P: for each of the 12
    states M S_ii / P_ii ~ chi-square(M) (P_ii the runs' average), inside its 99 % band with
    a Bonferroni correction over the 12 (each at 1 - 0.01/12)."""
    k = case.tau.size - 1
    P = case.res.cov_at[k]  # (M, 12, 12), scaled
    e = (case.res.xhat[:, k, :12] - case.X[:, k]) / np.asarray(case.p.D[:12])
    S = np.mean(e * e, axis=0)
    Pd = np.mean(np.diagonal(P, axis1=-2, axis2=-1), axis=0)
    ratio = S / Pd
    a = 0.01 / 12
    lo, hi = chi2.ppf([a / 2, 1 - a / 2], RUNS) / RUNS
    print(f"Monte Carlo S_ii / P_ii at 18 h: {np.round(ratio, 3).tolist()}, band "
          f"[{lo:.3f}, {hi:.3f}]")
    assert np.all((ratio >= lo) & (ratio <= hi)), (ratio, lo, hi)


def test_small_sigmas_follow_the_truth(case: Case) -> None:
    """All sensor sigmas 1000 times smaller (the same truth and seeds), on 4 of the runs: after
    the window's start every component's error stays within 5 times the filter's sigma; the
    rms error of the measured components (x y z alpha beta eps) and of the tether rates
    (inferred from angles and range every period) falls below a tenth of that with the
    default sigmas. The velocity of C is not measured between OD products, 6 h apart: its
    error is set by the SRP the empirical accelerations absorb, so it only has to improve."""
    runs = slice(0, 4)
    sens = {"od": dict(OD, sigma=[0.1, 0.1, 0.1, 1e-6, 1e-6, 1e-6]), "range": {"sigma": [1e-5]},
            "angles": {"sigma": [3e-8, 3e-8]}}
    p = nf.NavParams.from_scenario(_scenario(), sensors=sens, nav=case.nav)
    tau = case.tau
    X = case.X[runs]
    inp = nf.generate_measurements(p, tau, X, [1, 2, 3, 4], case.inp.thrust_N[runs],
                                   case.inp.torque_Nm[runs], case.inp.q_C[runs])
    r = nf.run_filter(p, inp, truth=X)
    w = _window(case)
    e = (r.xhat[:, w, :12] - X[:, w])
    sig = np.sqrt(r.pdiag[:, w, :12]) * np.asarray(p.D[:12])
    assert np.all(np.abs(e) <= 5.0 * sig)
    e0 = case.res.xhat[runs][:, w, :12] - X[:, w]
    rms_small = np.sqrt(np.mean(e * e, axis=(0, 1)))
    rms_default = np.sqrt(np.mean(e0 * e0, axis=(0, 1)))
    ratio = rms_small / rms_default
    print(f"small sigmas: rms error ratio {np.round(ratio, 4).tolist()}")
    assert np.all(ratio[[0, 1, 2, 3, 4, 5, 9, 10, 11]] <= 0.1), ratio
    assert np.all(ratio[[6, 7, 8]] < 1.0), ratio


def test_consistent_when_the_model_is_exact() -> None:
    """Without SRP in the truth and with the process noise made negligible (sigma_a 1e-6 of
    the default, q = 0), the design model is the truth's: the filter is then consistent
    two-sided, the Monte Carlo average NEES over M = 10 runs inside the 99 % band of
    chi-square(12 M)/M at 90 % of the steps of hours 2..10 (a consistent filter: 99 %), and
    at the last step M S_ii / P_ii of every component in its chi-square(M) band (99 %,
    Bonferroni over the 12): the conservatism of the SRP case above comes from its tuning,
    not from the filter's mechanics."""
    runs = 10
    s = _scenario()
    s = dataclasses.replace(s, srp=dataclasses.replace(s.srp, enabled=False))
    pp = model.PlantParams.from_scenario(s)
    nav = {"sigma_a": [1e-6 * v for v in (7.6e-8,) * 3 + (1.2e-9,) * 2 + (4e-8,)],
           "q": [0.0] * 6}
    p = nf.NavParams.from_scenario(s, sensors={"od": OD}, nav=nav)
    tau = np.arange(600) * p.T
    rng = np.random.default_rng(5)
    X0 = np.asarray(p.x0) + rng.standard_normal((runs, 12)) * np.asarray(p.D[:12])
    X, th, tq, qc = nf.simulate_truth(pp, X0, tau, 1, law=nf.hold_law(pp, float(p.x0[5])))
    inp = nf.generate_measurements(p, tau, X, list(range(1, runs + 1)), th, tq, qc)
    r = nf.run_filter(p, inp, truth=X)
    w = tau / pp.omega / 3600.0 >= WINDOW_H
    lo, hi = chi2.ppf([0.005, 0.995], 12 * runs) / runs
    avg = r.nees[:, w].mean(axis=0)
    print(f"exact model: M-average NEES mean {avg.mean():.3f}, steps inside "
          f"[{lo:.3f}, {hi:.3f}]: {np.mean((avg >= lo) & (avg <= hi)):.3f}")
    assert np.mean((avg >= lo) & (avg <= hi)) >= 0.90, (avg.mean(), lo, hi)
    e = (r.xhat[:, -1, :12] - X[:, -1]) / np.asarray(p.D[:12])
    ratio = np.mean(e * e, axis=0) / np.mean(r.pdiag[:, -1, :12], axis=0)
    a = 0.01 / 12
    lo, hi = chi2.ppf([a / 2, 1 - a / 2], runs) / runs
    assert np.all((ratio >= lo) & (ratio <= hi)), (ratio, lo, hi)
