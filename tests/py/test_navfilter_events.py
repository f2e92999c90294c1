"""The Python filter's bookkeeping (docs/navigation.md §3.2-§3.4) on hand-made inputs: a gap
of more than 64 periods re-initialises it (a reset), 64 do not; an OD product whose epoch has
no clone is unmatched and dropped, one with its clone is applied."""

from __future__ import annotations

import numpy as np

from ctfsil import navfilter as nf
from ctfsil.paths import REPO
from ctfsil.scenario import load_scenario

NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"


def _params() -> nf.NavParams:
    return nf.NavParams.from_scenario(load_scenario(NAV_SCENARIO))


def _input(tau: np.ndarray, valid: np.ndarray | None = None, od_tau: np.ndarray | None = None,
           od: np.ndarray | None = None) -> nf.NavInput:
    K = tau.size
    z = np.zeros
    return nf.NavInput(tau=tau, valid=z(K, np.int64) if valid is None else valid,
                       od_tau=z(K) if od_tau is None else od_tau,
                       od=z((K, 6)) if od is None else od, range_tau=z(K), range_eps=z(K),
                       angles_tau=z(K), angles=z((K, 2)), thrust_N=z((K, 3)),
                       torque_Nm=z((K, 2)), q_C=z((K, 2)))


def test_a_gap_of_more_than_64_periods_resets() -> None:
    p = _params()
    for gap, resets in ((64, 0), (65, 1)):
        tau = np.array([0.0, p.T, (1 + gap) * p.T])
        r = nf.run_filter(p, _input(tau), store_cov=True)
        assert r.resets[0].tolist() == [0, 0, resets]
        if resets:  # back to the nominal X0 and P = I (no measurement in that step)
            assert np.array_equal(r.xhat[0, 2, :12], np.asarray(p.x0))
            assert np.array_equal(r.xhat[0, 2, 12:], np.zeros(6))
            assert np.array_equal(r.P[0, 2], np.eye(nf.NXI))
        else:  # predicted over 64 substeps: the covariance has grown
            assert r.P[0, 2, 0, 0] > 1.0


def test_od_without_its_clone_is_unmatched() -> None:
    p = _params()
    K = 4
    tau = np.arange(K) * p.T
    valid = np.zeros(K, np.int64)
    valid[2] = nf.VALID_BITS[0]
    valid[3] = nf.VALID_BITS[0]
    od_tau = np.zeros(K)
    od_tau[2] = 0.5 * p.T_od  # no clone at half an OD interval
    od_tau[3] = 0.0  # the clone of epoch 0
    od = np.tile(np.asarray(p.x0)[list(nf.CLONE_IDX)], (K, 1))
    r = nf.run_filter(p, _input(tau, valid, od_tau, od))
    assert r.status[0, :, 0].tolist() == [nf.STATUS_NONE, nf.STATUS_NONE,
                                          nf.STATUS_UNMATCHED, nf.STATUS_ACCEPTED]
    assert r.unmatched[0, 0] == 1 and r.accepted[0, 0] == 1
    assert np.isnan(r.nis[0, 2, 0]) and np.isfinite(r.nis[0, 3, 0])


def test_range_epoch_outside_the_latency_window_is_unmatched() -> None:
    """docs/navigation.md §3.7: a range epoch with dl = tau_k - epoch outside [-T/2,
    latency_max + T/2] (latency_max = 0 here) is unmatched and dropped; dl in [-T/2, 0) is
    taken as 0 (the update then equals that of dl = 0)."""
    p = _params()
    tau = np.arange(3) * p.T
    eps0 = float(p.x0[5])
    results = {}
    # dl = 0.6 T (late: beyond T/2), -0.4 T (early: taken as 0), 0
    for name, epoch in (("late", 1.4 * p.T), ("early", 2.4 * p.T), ("now", 2.0 * p.T)):
        inp = _input(tau, valid=np.array([0, 0, nf.VALID_BITS[1]], np.int64))
        inp.range_tau[0, 2] = epoch
        inp.range_eps[0, 2] = eps0 + 1e-12
        results[name] = nf.run_filter(p, inp)
    assert results["late"].status[0, 2, 1] == nf.STATUS_UNMATCHED
    assert results["late"].unmatched[0, 1] == 1
    for name in ("early", "now"):
        assert results[name].status[0, 2, 1] == nf.STATUS_ACCEPTED
    assert np.array_equal(results["early"].xhat, results["now"].xhat)
