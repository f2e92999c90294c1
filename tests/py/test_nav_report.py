"""The report's navigation section on a lockstep SIL run with sensors (paper-tuned-nav.json,
2000 steps of 10 s: the acquisition and the first OD product, applied at step 1440), and the
flight filter's logged nav_t against the Python filter fed the logged state_t measurements
and command_t commands (docs/navigation.md §4)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ctfsil import logio, navstats, report, sil
from ctfsil import navfilter as nf
from ctfsil.paths import REPO
from ctfsil.scenario import load_scenario

NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
STEPS = 2000


def test_sil_nav_report_and_python_filter(tmp_path, no_leftovers) -> None:
    res = sil.run(NAV_SCENARIO, tmp_path / "run", steps=STEPS, timeout_s=300)
    no_leftovers.append(res)
    assert res.status == "ok", res
    rd = tmp_path / "run"
    log = logio.load_npz(rd / "run.npz")
    st = navstats.first_records(log.state, "seq")
    nav = navstats.first_records(log.nav, "state_seq")
    K = STEPS
    assert np.array_equal(nav["state_seq"], np.arange(K))
    assert np.all(st["flags"][:K] & 4)  # FLAG_MEASURED: x[] is not sent
    assert np.all(st["x"][:K] == 0.0)
    inp = navstats.input_from_log(log, K)
    h, X = navstats.from_log(log)
    p = nf.NavParams.from_scenario(load_scenario(NAV_SCENARIO))
    r = nf.run_filter(p, inp, truth=X, store_cov=True)
    D = np.asarray(p.D[:nf.NXI])
    # nav_t.scale is the table's p0_sigma in model units (converted in C, a few ulp apart)
    assert np.all(np.abs(h.D - D) <= 4.0 * np.finfo(float).eps * D)
    assert np.max(np.abs(r.xhat[0] - h.xhat) / D) <= 1e-9
    sd = np.sqrt(np.diagonal(h.P, axis1=-2, axis2=-1))
    assert np.max(np.abs(r.P[0] - h.P) / (sd[:, :, None] * sd[:, None, :])) <= 1e-9
    assert np.array_equal(r.status[0], h.status)
    assert h.status[1440, 0] == nf.STATUS_ACCEPTED
    assert np.array_equal(r.reject_run[0], h.reject_run) and int(h.resets[-1]) == 0
    # the NEES of the logged records (navstats, from nav_t's P) is the Python filter's own
    assert np.allclose(navstats.nees(h, X), r.nees[0], rtol=1e-6)

    md = report.make_report(rd, reference=None)
    text = md.read_text()
    sm = json.loads((rd / "summary.json").read_text())
    sec = sm["navigation"]
    assert "## Navigation (docs/navigation.md §4)" in text
    # no perfect-state accuracy verdict on a run that flies its estimate
    assert sm["accuracy"]["steps"] == 0 and "navigation estimate" in sm["accuracy"]["note"]
    assert "No comparison: the scenario has sensors" in text and "NOT met" not in text
    # the window: one OD interval (1 day) after the first OD update is past this run's end,
    # so it starts at that update (step 1440), and the report says so
    assert sec["window"]["steps"] == K - 1440
    assert "first accepted OD update" in sec["window"]["rule"] and sec["window"]["rule"] in text
    ne = r.nees[0, 1440:]
    lo, hi = nf.NEES_BAND_12
    assert sec["nees"]["fraction_inside"] == np.mean((ne >= lo) & (ne <= hi))
    errs = {e["component"]: e for e in sec["errors"]}
    e_eps = (h.xhat[1440:, 5] - X[1440:, 5]) * p.l
    assert errs["eps"]["rms"] == pytest.approx(np.sqrt(np.mean(e_eps**2)), rel=1e-12)
    assert errs["eps"]["unit"] == "m"
    gates = {g["group"]: g for g in sec["gates"]}
    assert gates["od"]["accepted"] == 1 and gates["range"]["accepted"] + \
        gates["range"]["rejected"] == K
    for f in ("nav_errors.png", "nav_consistency.png"):
        assert f in sec["figures"] and (rd / f).stat().st_size > 10000, f
        assert f"![{f}]({f})" in text
