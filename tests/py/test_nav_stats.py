"""ctfsil.navstats on data of known statistics: the chi-square bands against published table
values, NEES/NIS summaries on chi-square samples, whiteness on white and on correlated
sequences, the error summary in physical units, and the rebuilding of the upper triangle."""

from __future__ import annotations

import numpy as np
import pytest

from ctfsil import navstats
from ctfsil import navfilter as nf

RNG = np.random.default_rng(11)


def _history(K: int, nis: np.ndarray | None = None, innov: np.ndarray | None = None,
             P: np.ndarray | None = None, xhat: np.ndarray | None = None) -> navstats.NavHistory:
    D = np.ones(nf.NXI)
    status = np.zeros((K, 3), dtype=np.int64)
    status[:, 1:] = nf.STATUS_ACCEPTED
    return navstats.NavHistory(
        tau=np.arange(K, dtype=float), xhat=np.zeros((K, nf.NXI)) if xhat is None else xhat,
        p_upper=navstats.full_to_upper(np.broadcast_to(np.eye(nf.NXI), (K, nf.NXI, nf.NXI))
                                       if P is None else P),
        D=D, status=status,
        nis=np.full((K, 3), np.nan) if nis is None else nis,
        innov=np.full((K, 9), np.nan) if innov is None else innov,
        innov_sigma=np.ones((K, 9)), reject_run=np.zeros((K, 3), dtype=np.int64),
        resets=np.zeros(K, dtype=np.int64))


def test_chi2_bands_are_the_published_values() -> None:
    # chi-square table values (e.g. Abramowitz & Stegun, Table 26.8)
    assert navstats.chi2_band(12, 1, 0.95) == pytest.approx((4.404, 23.337), abs=1e-3)
    assert navstats.chi2_band(1, 1, 0.998)[1] == pytest.approx(10.828, abs=1e-3)
    assert navstats.chi2_band(2, 1, 0.998)[1] == pytest.approx(13.816, abs=1e-3)
    assert navstats.chi2_band(6, 1, 0.998)[1] == pytest.approx(22.458, abs=1e-3)
    lo, hi = navstats.chi2_band(2, 100, 0.95)  # chi2(200)/100: 162.73, 241.06
    assert (lo, hi) == pytest.approx((1.6273, 2.4106), abs=1e-4)


def test_nees_of_consistent_errors_is_inside_95_percent() -> None:
    K = 20000
    e = RNG.standard_normal((K, 12))
    h = _history(K, xhat=np.c_[e, np.zeros((K, 6))])
    ne = navstats.nees(h, np.zeros((K, 12)))
    s = navstats.nees_summary(ne, np.ones(K, bool))
    assert s["fraction_inside"] == pytest.approx(0.95, abs=0.01)
    assert s["mean"] == pytest.approx(12.0, abs=0.15)
    # errors twice their sigma: the NEES is 4x and the fraction falls
    s2 = navstats.nees_summary(navstats.nees(h, np.zeros((K, 12))) * 4.0, np.ones(K, bool))
    assert s2["fraction_inside"] < 0.5


def test_nis_summary_detects_a_wrong_scale() -> None:
    K = 5000
    nis = np.c_[np.full(K, np.nan), RNG.chisquare(1, K), RNG.chisquare(2, K)]
    rows = navstats.nis_summary(_history(K, nis=nis), np.ones(K, bool))
    assert [r["updates"] for r in rows] == [0, K, K]
    assert rows[1]["mean_inside"] and rows[2]["mean_inside"]
    rows = navstats.nis_summary(_history(K, nis=nis * 1.2), np.ones(K, bool))
    assert not rows[1]["mean_inside"] and not rows[2]["mean_inside"]


def test_whiteness_passes_white_noise_and_flags_correlation() -> None:
    K = 4000
    white = RNG.standard_normal(K)
    ar = np.empty(K)
    ar[0] = 0.0
    n = RNG.standard_normal(K)
    for k in range(1, K):
        ar[k] = 0.5 * ar[k - 1] + n[k]
    innov = np.full((K, 9), np.nan)
    innov[:, 6] = white
    innov[:, 7] = ar
    rows = {r["component"]: r for r in navstats.whiteness(_history(K, innov=innov),
                                                           np.ones(K, bool), lags=10)}
    assert set(rows) == {"eps", "alpha"}
    assert rows["eps"]["fraction_outside"] <= 0.3
    assert rows["alpha"]["rho"][0] == pytest.approx(0.5, abs=0.05)
    assert rows["alpha"]["fraction_outside"] >= 0.3


def test_error_summary_in_physical_units() -> None:
    K = 100
    l_m, omega = 3.89e8, 2.662e-6
    xhat = np.zeros((K, nf.NXI))
    xhat[:, 0] = 100.0 / l_m  # 100 m in x
    xhat[:, 9] = 1e-6 / omega  # 1e-6 rad/s in alpha'
    h = _history(K, xhat=xhat)
    rows = navstats.error_summary(h, np.zeros((K, 12)), np.ones(K, bool), l_m, omega)
    assert rows[0]["rms"] == pytest.approx(100.0) and rows[0]["unit"] == "m"
    assert rows[9]["max"] == pytest.approx(1e-6) and rows[9]["unit"] == "rad/s"
    assert rows[0]["sigma_mean"] == pytest.approx(l_m)  # P = I, D = 1: 1-sigma of one l


def test_upper_triangle_round_trip() -> None:
    A = RNG.standard_normal((3, nf.NXI, nf.NXI))
    P = A @ np.swapaxes(A, -1, -2)
    iu = np.triu_indices(nf.NXI)
    up = P[:, iu[0], iu[1]]
    assert up.shape == (3, 171)
    assert np.array_equal(navstats.upper_to_full(up), P)
    assert np.array_equal(navstats.full_to_upper(P), up)


def test_nees_in_blocks_is_the_nees(monkeypatch) -> None:
    """The block-wise NEES (bounded memory on a long run) equals the one-shot solve."""
    K = 50
    A = RNG.standard_normal((K, nf.NXI, nf.NXI))
    P = A @ np.swapaxes(A, -1, -2) + np.eye(nf.NXI)
    x = RNG.standard_normal((K, nf.NXI))
    h = _history(K, P=P, xhat=x)
    ref = np.einsum("ki,ki->k", x[:, :12],
                    np.linalg.solve(P[:, :12, :12], x[:, :12, None])[..., 0])
    monkeypatch.setattr(navstats, "CHUNK", 7)
    assert np.allclose(navstats.nees(h, np.zeros((K, 12))), ref, rtol=1e-12)
