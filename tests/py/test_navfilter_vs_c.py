"""The flight filter (fsw/core/ctf_nav.h, flown by ctf-batch inside ctf_app_update) against the
independent Python filter (ctfsil.navfilter) on the same measurements and commands
(docs/navigation.md §4): the estimates to 1e-9 of each component's scale D, the scaled
covariance to 1e-9 of sqrt(P_ii P_jj), the same update statuses, NIS and innovations.

Inputs of the Python side: the truth of the batch history (`--history`, every step), the
measurements the plant delivers for that truth (ctfsil.sensors.expected_messages, which
tests/py/test_sensors.py checks against the plant; the Python filter's own generator is
checked against it here too), and the command of each step (held over the next period).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ctfsil import batch, navstats, sensors
from ctfsil import navfilter as nf
from ctfsil.paths import REPO
from ctfsil.scenario import load_scenario

NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
STEPS = 2500  # > the OD latency (1440 steps of 10 s): the first product is applied at 1440
TOL_X = 1e-9  # of D (docs/navigation.md §4)
TOL_P = 1e-9  # of sqrt(P_ii P_jj), scaled


def _variant(tmp_path: Path) -> Path:
    """Latency below the interval for range and angles (the back-propagation dl of §3.4),
    ranging every other period, dropout of range and angles, and an OD product every 2 h
    delivered after 1 h."""
    doc = json.loads(NAV_SCENARIO.read_text())
    doc["sensors"]["od"].update(interval_s=7200, latency_s=3600)
    doc["sensors"]["range"].update(interval_s=20, latency_s=10, dropout=0.1)
    doc["sensors"]["angles"].update(interval_s=30, latency_s=20, dropout=0.1)
    out = tmp_path / "variant.json"
    out.write_text(json.dumps(doc))
    return out


def _compare(path: Path, steps: int, tmp: Path) -> tuple[dict, nf.NavResult, dict, dict]:
    hist, navh = tmp / "h.bin", tmp / "n.bin"
    r = batch.run(path, history=hist, every=1, steps=steps, extra=["--nav-history", str(navh)])
    assert r["returncode"] == 0, r["stderr"]
    h, n = batch.read_history(hist), batch.read_nav_history(navh)
    s = load_scenario(path)
    m = sensors.expected_messages(s, h["X"])
    inp = navstats.input_from_history(h, s)
    res = nf.run_filter(nf.NavParams.from_scenario(s), inp, store_cov=True)
    return h, res, n, m


def _assert_agree(res: nf.NavResult, n: dict) -> dict:
    D = res.D[:nf.NXI]
    assert res.tau.shape == n["tau"].shape and np.array_equal(res.tau, n["tau"])
    dx = float(np.max(np.abs(res.xhat[0] - n["xhat"]) / D))
    assert dx <= TOL_X, dx
    P, Pc = res.P[0], n["P"]
    sd = np.sqrt(np.diagonal(Pc, axis1=-2, axis2=-1))
    dp = float(np.max(np.abs(P - Pc) / (sd[:, :, None] * sd[:, None, :])))
    assert dp <= TOL_P, dp
    assert np.array_equal(res.status[0], n["status"])
    upd = (n["status"] == nf.STATUS_ACCEPTED) | (n["status"] == nf.STATUS_REJECTED)
    assert np.allclose(res.nis[0][upd], n["nis"][upd], rtol=1e-9, atol=1e-12)
    for g in range(3):
        sl = nf.Z_SLICES[g]
        u = upd[:, g]
        isd = n["innov_sigma"][u, sl]
        assert np.all(np.abs(res.innov[0][u, sl] - n["innov"][u, sl]) <= TOL_X * isd)
        assert np.allclose(res.innov_sigma[0][u, sl], isd, rtol=1e-9, atol=0.0)
    print(f"flight vs Python over {res.tau.size} steps: max |dx|/D {dx:.3g}, "
          f"max |dP|/sqrt(Pii Pjj) {dp:.3g}")
    return {"dx": dx, "dp": dp}


@pytest.fixture(scope="module")
def paper(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, nf.NavResult, dict, dict]:
    return _compare(NAV_SCENARIO, STEPS, tmp_path_factory.mktemp("navc"))


def test_flight_filter_matches_python_paper_tuned_nav(paper) -> None:
    """2500 steps of paper-tuned-nav.json: the acquisition from the nominal X0 (the first
    steps), ranging and angles every period, and the first OD product (epoch 0) delivered
    and applied at step 1440 (its 4-h latency) through the clone."""
    h, res, n, m = paper
    assert n["records"] == STEPS
    k_od = int(round(14400.0 / 10.0))
    assert m["valid"][k_od] & nf.VALID_BITS[0] and m["od_tau"][k_od] == 0.0
    assert n["status"][k_od, 0] == nf.STATUS_ACCEPTED
    assert np.all(n["status"][:k_od, 0] == nf.STATUS_NONE)
    # the OD update moves the position estimate by many times the tolerance: the check sees it
    D = res.D[:3]
    assert np.max(np.abs(n["xhat"][k_od, :3] - n["xhat"][k_od - 1, :3]) / D) > 1e3 * TOL_X
    _assert_agree(res, n)


def test_flight_filter_matches_python_latency_dropout(tmp_path: Path) -> None:
    """1200 steps of the variant: latency (dl > 0), sparser groups, dropout, and the OD
    products of epochs 0 and 2 h applied at steps 360 and 1080."""
    h, res, n, m = _compare(_variant(tmp_path), 1200, tmp_path)
    st = n["status"]
    assert np.flatnonzero(st[:, 0] == nf.STATUS_ACCEPTED).tolist() == [360, 1080]
    assert np.any((m["valid"] & 2) == 0) and np.any((m["valid"] & 4) == 0)
    assert np.any(m["range_tau"][m["valid"] & 2 != 0] < h["tau"][m["valid"] & 2 != 0])
    _assert_agree(res, n)


def test_own_generator_is_the_sensor_model(paper) -> None:
    """The Python filter's measurement generator (navfilter.generate_measurements, written from
    docs/navigation.md §2) gives the messages ctfsil.sensors predicts for the same truth: the
    same valid bits and epochs, the values to a rounding of the conversion."""
    h, _res, _n, m = paper
    p = nf.NavParams.from_scenario(load_scenario(NAV_SCENARIO))
    K = h["X"].shape[0]
    z = np.zeros
    g = nf.generate_measurements(p, h["tau"], h["X"], None, z((K, 3)), z((K, 2)), z((K, 2)))
    assert np.array_equal(g.valid[0], m["valid"])
    for name in ("od_tau", "range_tau", "angles_tau"):
        assert np.array_equal(getattr(g, name)[0], m[name])
    D = np.asarray(p.D)
    assert np.all(np.abs(g.od[0] - m["od"]) <= 1e-12 * D[list(nf.CLONE_IDX)])
    assert np.all(np.abs(g.range_eps[0] - m["range_eps"]) <= 1e-12 * D[5])
    assert np.all(np.abs(g.angles[0] - m["angles"]) <= 1e-12 * D[3])


def test_flight_filter_matches_python_through_persistent_rejection(tmp_path: Path) -> None:
    """A range bias of 0.5 m (50 sigma) that the filter does not know: the range updates are
    rejected in a row, the scaled initial uncertainty is added at reject_hold (with a clone
    in P: the OD products every 2 h, applied at steps 360 and 1080, use it afterwards), the
    flight software flies HOLD then SAFE; the two filters still agree everywhere."""
    doc = json.loads(NAV_SCENARIO.read_text())
    doc["sensors"]["range"].update(bias=[0.5])
    doc["sensors"]["od"].update(interval_s=7200, latency_s=3600)
    path = tmp_path / "bias.json"
    path.write_text(json.dumps(doc))
    h, res, n, _m = _compare(path, 1200, tmp_path)
    s = load_scenario(path)
    run = res.reject_run[0, :, 1]
    assert run.max() >= s.nav.reject_safe  # both thresholds crossed
    assert np.any(h["mode"] == 1) and np.any(h["mode"] == 2)  # HOLD, SAFE
    assert np.flatnonzero(n["status"][:, 0] == nf.STATUS_ACCEPTED).tolist() == [360, 1080]
    _assert_agree(res, n)
