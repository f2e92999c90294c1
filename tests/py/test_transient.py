"""Transient metrics (ctfsil.transient) on synthetic histories with closed-form answers, and
the log-time axis of every time-history figure (figures.figures, the campaign envelope, the
study's comparison figure): the figure files exist and their time axes are symmetric-log,
checked on the matplotlib objects, not on pixels. No C program is needed.

Closed forms used:
- a second-order step response y = 1 - exp(-z wn t)(cos wd t + z/sqrt(1-z^2) sin wd t),
  wd = wn sqrt(1-z^2): its extremes are at t_k = k pi / wd with |y(t_k) - 1| = Mp^k,
  Mp = exp(-z pi / sqrt(1-z^2)), so the peak is 1 + Mp at pi / wd and the settling time to a
  band b lies in (t_K, t_K+1] with K the last k with Mp^k >= b (between two extremes |y - 1|
  stays below the larger of them, so it is below b from t_K+1 on, and it is >= b at t_K);
- an exponential e0 exp(-t/T) enters the band b at T ln(e0/b) and stays;
- A (t/T) exp(1 - t/T) peaks at t = T with value A.
"""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest

from ctfsil import campaign, campaign_results, figures, study, transient
from ctfsil.claims import CRITERIA

matplotlib.use("Agg")

DT_H = 1e-3  # sample step [h]
SPAN_H = 200.0


def t_hours(span_h: float = SPAN_H, dt_h: float = DT_H) -> np.ndarray:
    return np.arange(int(round(span_h / dt_h)) + 1) * dt_h


def history(t_h: np.ndarray, **over: np.ndarray) -> dict[str, np.ndarray]:
    """A quiet history on the grid t_h (everything settled at t = 0) with `over` replacing
    series."""
    k = t_h.size
    z = np.zeros(k)
    h: dict[str, np.ndarray] = {"t_days": t_h / 24.0, "pos_err_km": z.copy(), "alpha": z.copy(),
                                "beta": z.copy(), "Ld_m": z + 35.0, "thrust_N": np.zeros((k, 3)),
                                "q1_C": z.copy()}
    h.update(over)
    return h


def step_response(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    return 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                           + zeta / math.sqrt(1.0 - zeta * zeta) * np.sin(wd * t))


@pytest.mark.parametrize("zeta", [0.2, 0.4, 0.6])
def test_length_step_response_overshoot_peak_time_and_settling(zeta: float) -> None:
    wn = 1.0  # rad/h
    t = t_hours()
    Ld = 25.0 + 10.0 * step_response(t, zeta, wn)
    m = transient.metrics(history(t, Ld_m=Ld), target_Ld_m=35.0)
    s = math.sqrt(1.0 - zeta * zeta)
    Mp = math.exp(-zeta * math.pi / s)
    tp = math.pi / (wn * s)
    # the sampled peak is within (dt/2)^2 * |y''| / 2 of the true one; y'' at the peak is
    # 10 wn^2 Mp (second derivative of the response, scaled by the 10 m change)
    assert m["Ld_overshoot_m"] == pytest.approx(10.0 * Mp, abs=10.0 * wn**2 * DT_H**2)
    assert m["Ld_max_m"] == pytest.approx(35.0 + 10.0 * Mp, abs=10.0 * wn**2 * DT_H**2)
    assert m["Ld_overshoot_pct"] == pytest.approx(100.0 * Mp, abs=100.0 * wn**2 * DT_H**2)
    assert abs(m["Ld_max_t_h"] - tp) <= DT_H
    assert m["Ld_min_m"] == pytest.approx(25.0, abs=1e-12)
    # settling to the length band: between the last extreme above it and the next one
    band = CRITERIA["length"]["tol_m"] / 10.0  # in units of the change
    K = int(math.floor(math.log(band) / math.log(Mp)))
    assert Mp**K >= band > Mp ** (K + 1)
    wd = wn * s
    assert K * math.pi / wd < m["settle_length_h"] <= (K + 1) * math.pi / wd + DT_H


@pytest.mark.parametrize("zeta", [0.2, 0.5])
def test_angle_swing_past_zero_is_the_step_response_overshoot(zeta: float) -> None:
    """alpha = 0.1 (1 - y) decays from 0.1 rad, crosses zero and swings to -0.1 Mp at pi/wd."""
    t = t_hours()
    y = step_response(t, zeta, 1.0)
    Mp = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    m = transient.metrics(history(t, alpha=0.1 * (1.0 - y), beta=-0.05 * (1.0 - y)))
    assert m["alpha_swing_rad"] == pytest.approx(0.1 * Mp, abs=0.1 * DT_H**2)
    assert m["beta_swing_rad"] == pytest.approx(0.05 * Mp, abs=0.05 * DT_H**2)
    mono = transient.metrics(history(t, alpha=0.1 * np.exp(-t)))
    assert mono["alpha_swing_rad"] == 0.0  # never changes sign


def test_contraction_overshoots_downward() -> None:
    t = t_hours()
    y = step_response(t, 0.3, 1.0)
    Ld = 35.0 - 10.0 * y  # 35 m -> 25 m
    m = transient.metrics(history(t, Ld_m=Ld), target_Ld_m=25.0)
    Mp = math.exp(-0.3 * math.pi / math.sqrt(1.0 - 0.09))
    assert m["Ld_overshoot_m"] == pytest.approx(10.0 * Mp, abs=10.0 * DT_H**2)
    assert m["Ld_min_m"] == pytest.approx(25.0 - 10.0 * Mp, abs=10.0 * DT_H**2)
    assert m["Ld_max_m"] == pytest.approx(35.0, abs=1e-12)


def test_monotone_approach_has_no_overshoot() -> None:
    t = t_hours()
    Ld = 25.0 + 10.0 * (1.0 - np.exp(-t / 2.0))
    m = transient.metrics(history(t, Ld_m=Ld), target_Ld_m=35.0)
    assert m["Ld_overshoot_m"] == 0.0
    assert m["Ld_overshoot_pct"] == 0.0
    # |Ld - 35| = 10 exp(-t/2) < 0.1 from t = 2 ln(100)
    assert abs(m["settle_length_h"] - 2.0 * math.log(100.0)) <= DT_H


def test_exponential_position_error_settles_at_the_closed_form() -> None:
    t = t_hours()
    T = 7.0
    e0 = CRITERIA["position"]["span_km"]
    m = transient.metrics(history(t, pos_err_km=e0 * np.exp(-t / T)))
    # e0 exp(-t/T) < max_km = e0 / 100 from t = T ln(100), the first sample after it
    assert 0.0 <= m["settle_pos_h"] - T * math.log(e0 / CRITERIA["position"]["max_km"]) <= DT_H


def test_a_history_that_reenters_its_band_settles_at_the_last_entry() -> None:
    t = t_hours(dt_h=0.25)
    a = 0.1 * np.exp(-t / 3.0)
    bump = (t >= 50.0) & (t < 60.0)  # leaves the 0.001 rad band for ten hours
    a[bump] = 2.0 * CRITERIA["attitude"]["max_rad"]
    m = transient.metrics(history(t, alpha=a, beta=-0.5 * a))
    assert m["settle_angles_h"] == 60.0  # the first sample after the bump (a grid point)
    # without the bump it is the exponential's entry, 3 ln(100) h, the next grid point
    a2 = 0.1 * np.exp(-t / 3.0)
    m2 = transient.metrics(history(t, alpha=a2))
    assert m2["settle_angles_h"] == math.ceil(3.0 * math.log(100.0) / 0.25) * 0.25


def test_never_settling_is_nan_and_the_reconfiguration_is_the_whole_run() -> None:
    t = t_hours(span_h=48.0)
    Ld = 35.0 + 0.5 * np.sin(t)  # never inside 0.1 m for good
    Ld[0] = 25.0
    m = transient.metrics(history(t, Ld_m=Ld), target_Ld_m=35.0)
    assert math.isnan(m["settle_length_h"])
    assert m["Ld_max_m"] == pytest.approx(35.5, abs=1e-6)
    assert m["Ld_overshoot_m"] == pytest.approx(0.5, abs=1e-6)


def test_angle_peaks_after_the_start_and_first_day_peaks() -> None:
    t = t_hours(span_h=72.0)
    T = 5.0
    al = 0.2 * (t / T) * np.exp(1.0 - t / T)
    be = -0.05 * (t / (2 * T)) * np.exp(1.0 - t / (2 * T))
    al[0] = 0.3  # the start itself does not count
    thr = np.zeros((t.size, 3))
    thr[t == 12.0, 1] = -5e-3  # 5 mN on day 1
    thr[t == 30.0, 0] = 20e-3  # 20 mN on day 2: outside the window
    q = np.zeros(t.size)
    q[t == 24.0] = 2.5e-6  # the last sample of the first day counts
    q[t == 25.0] = 9e-6
    m = transient.metrics(history(t, alpha=al, beta=be, thrust_N=thr, q1_C=q))
    assert m["alpha_peak_rad"] == pytest.approx(0.2, rel=1e-8)
    assert m["alpha_peak_t_h"] == pytest.approx(T, abs=DT_H)
    assert m["beta_peak_rad"] == pytest.approx(0.05, rel=1e-8)
    assert m["beta_peak_t_h"] == pytest.approx(2 * T, abs=DT_H)
    assert m["thrust_peak_day1_mN"] == pytest.approx(5.0, rel=1e-12)
    assert m["charge_peak_day1_uC"] == pytest.approx(2.5, rel=1e-12)


def test_empty_history_gives_nan_for_every_key() -> None:
    m = transient.metrics({"t_days": np.zeros(0)})
    assert set(m) == set(transient.KEYS)
    assert all(math.isnan(v) for v in m.values())


def test_campaign_metric_names_carry_the_transient_keys() -> None:
    names = campaign.metric_names()
    assert all(k in names for k in transient.KEYS)


# --- figures ---------------------------------------------------------------------------------


@pytest.fixture
def saved(monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    """Figures by file name, recorded when they are saved."""
    from matplotlib.figure import Figure

    got: dict[str, object] = {}
    orig = Figure.savefig

    def rec(self: Figure, fname: object, *a: object, **k: object) -> None:
        got[str(fname).rsplit("/", 1)[-1]] = self
        orig(self, fname, *a, **k)

    monkeypatch.setattr(Figure, "savefig", rec)
    return got


def _report_history() -> dict[str, np.ndarray]:
    t = np.arange(0, 6 * 8640 + 1) * (10.0 / 86400.0)  # 6 days at 10 s
    k = t.size
    r = np.random.default_rng(1)
    h = {"t_days": t, "pos_km": r.normal(size=(k, 3)), "alpha": np.exp(-t), "beta": -np.exp(-t),
         "Ld_m": 35.0 - 10.0 * np.exp(-5 * t), "thrust_N": r.normal(size=(k, 3)) * 1e-3,
         "torque_Nm": r.normal(size=(k, 2)), "transverse_N": r.normal(size=(k, 2)),
         "coulomb_N": np.ones(k), "q1_C": np.ones(k), "srp1_N": np.ones((k, 3)),
         "srp2_N": np.ones((k, 3)), "srp_diff_N": np.ones((k, 3)),
         "target_Ld_m": np.asarray(35.0)}
    h["pos_err_km"] = np.linalg.norm(h["pos_km"], axis=1)
    return h


def _time_axes(fig: object) -> list[object]:
    return [a for a in fig.axes if a.name != "3d"]  # type: ignore[attr-defined]


def test_report_figures_have_log_time_axes(tmp_path, saved) -> None:
    h = _report_history()
    diag = {"series": {"t_days": h["t_days"][::100], "T1/T0": np.ones(h["t_days"][::100].size),
                       "T2/T0": np.ones(h["t_days"][::100].size)}}
    files = figures.figures(h, tmp_path, title="t", ref=h, diag=diag)
    names = [f.name for f in files]
    assert names == ["fig04_srp.png", "fig05_trajectory.png", "fig06_position_error.png",
                     "fig07_libration.png", "fig08_length.png", "fig09_thrust.png",
                     "fig10_libration_control.png", "fig11_coulomb.png", "fig12_charge.png",
                     "fig13_series.png"]
    for f in files:
        assert f.exists() and f.stat().st_size > 0
    for name, fig in saved.items():
        if name == "fig05_trajectory.png":  # positions against positions: no time axis
            continue
        axes = _time_axes(fig)
        assert axes, name
        for a in axes:
            assert a.get_xscale() == "symlog", name
            lo, hi = a.get_xlim()
            assert lo == 0.0 and 143.0 < hi <= 6 * 24.0, name  # hours, from the start
            assert 1.0 in list(a.get_xticks()), name  # the "1 h" tick (shared axes hide labels)
    # the target length is drawn on fig08
    ys = [ln.get_ydata() for ln in saved["fig08_length.png"].axes[0].get_lines()]
    assert any(np.allclose(y, 35.0) for y in ys)


def test_campaign_envelope_has_log_time_axes(tmp_path, saved) -> None:
    t = np.arange(0, 2001) * (60.0 / 86400.0)
    hists = {i: {"t_days": t, "pos_err_km": np.exp(-t) + i, "alpha": np.exp(-t),
                 "beta": np.exp(-t), "Ld_m": 35.0 - np.exp(-t)} for i in range(3)}
    sp = campaign.Spec(file="t.json", name="t", scenario="/nonexistent.json", runs=3, seed=0,
                       overrides={}, dispersions=[], history_every=6, metrics=["a"],
                       success={}, timeout_s=1.0)
    recs = [{"run_id": i, "status": "ok", "a": float(i)} for i in range(3)]
    figs = campaign_results.make_plots(tmp_path, recs, sp, hists, target_Ld_m=35.0)
    assert "envelope.png" in [f for f, _ in figs]
    assert (tmp_path / "envelope.png").exists()
    for a in saved["envelope.png"].axes:
        assert a.get_xscale() == "symlog"
        assert a.get_xlim()[0] == 0.0


def test_campaign_summary_lists_the_transient_distributions() -> None:
    sp = campaign.Spec(file="t.json", name="t", scenario="/nonexistent.json", runs=2, seed=0,
                       overrides={}, dispersions=[], history_every=0,
                       metrics=["Ld_overshoot_m"], success={}, timeout_s=1.0)
    recs = [{"run_id": 0, "status": "ok", "Ld_overshoot_m": 2.0},
            {"run_id": 1, "status": "ok", "Ld_overshoot_m": 4.0}]
    L = campaign_results.transient_markdown(campaign.summarize(recs, sp))
    row = [ln for ln in L if ln.startswith("| Ld_overshoot_m |")]
    # n 2, p50 3, p95 = 2 + 0.95 * 2, p99 = 2 + 0.99 * 2, max 4 (linear interpolation)
    assert row == ["| Ld_overshoot_m | 2 | 3 | 3.9 | 3.98 | 4 |"]
    # a kept metric with no finite value (e.g. a settling time no run reaches) is listed, n 0
    sp2 = campaign.Spec(file="t.json", name="t", scenario="/nonexistent.json", runs=2, seed=0,
                        overrides={}, dispersions=[], history_every=0,
                        metrics=["settle_pos_h"], success={}, timeout_s=1.0)
    recs2 = [{"run_id": i, "status": "ok", "settle_pos_h": float("nan")} for i in range(2)]
    L2 = campaign_results.transient_markdown(campaign.summarize(recs2, sp2))
    assert "| settle_pos_h | 0 | n/a | n/a | n/a | n/a |" in L2


def test_study_comparison_figure_has_log_time_axes(tmp_path, saved) -> None:
    t = (np.arange(0, 500) * 600.0 / 86400.0).tolist()
    rows = [{"name": "x", "series": {"t_days": t, "pos_err_km": [1.0] * 500,
                                     "angle_rad": [0.1] * 500, "Ld_err_m": [1.0] * 500}}]
    p = study._figure(rows, tmp_path / "compare.png")
    assert p is not None and p.exists()
    for a in saved["compare.png"].axes:
        assert a.get_xscale() == "symlog"


def test_propagate_plot_has_log_time_axes(tmp_path, saved) -> None:
    from pathlib import Path

    from ctfsil.__main__ import main

    paper = Path(__file__).resolve().parents[2] / "harness" / "scenarios" / "paper.json"
    png = tmp_path / "prop.png"
    assert main(["propagate", "--scenario", str(paper), "--duration-s", "3600",
                 "--plot", str(png)]) == 0
    assert png.exists()
    axes = saved["prop.png"].axes
    scales = [a.get_xscale() for a in axes]
    assert scales.count("symlog") == 3  # the three time histories; the XY panel stays linear
    assert axes[1].get_xscale() == "linear"
