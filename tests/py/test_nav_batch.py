"""The flight navigation filter in the closed loop (docs/navigation.md §3, §4): ctf-batch of
the default design with the sensors of docs/navigation.md §1 for two days, against the same
run with the perfect state.

Criteria, each derived from the filter's own statistics or the page:
- the loop converges like the perfect-state loop: the final separation, angles and position
  of the two runs differ by at most 5 sigma of the filter's final covariance of that
  component (the controller acts on an estimate whose error is of that size);
- the estimate is consistent component by component after the first day (the page's
  transient window): |error| <= 4 sigma on at least 99 % of the recorded steps (a Gaussian
  gives 99.994 %);
- the innovations are consistent: the time average of the NIS of the range (m = 1) and of
  the angles (m = 2) lies within 4 standard deviations of the chi-square(m N)/N mean,
  m +- 4 sqrt(2 m / N);
- no update of the sensors is rejected persistently: no HOLD or SAFE step.
The estimation error and the NEES are printed (pytest -s) for the report.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctfsil import batch, paths

REPO = Path(__file__).resolve().parents[2]
NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
DEFAULT = REPO / "harness" / "scenarios" / "paper-tuned.json"
DAYS = 2.0
EVERY = 6  # one record a minute
NAMES = ("x", "y", "z", "alpha", "beta", "eps", "x'", "y'", "z'", "alpha'", "beta'", "eps'")


def _nav_scenario(tmp_path: Path) -> Path:
    """paper-tuned-nav.json when it exists, else the default design with the sensors of
    the page's defaults (a `sensors` section with only its seed)."""
    if NAV_SCENARIO.exists():
        return NAV_SCENARIO
    s = json.loads(DEFAULT.read_text())
    s["sensors"] = {"seed": 1}
    p = tmp_path / "paper-tuned-nav.json"
    p.write_text(json.dumps(s))
    return p


def _nav_block(scn: Path) -> dict:
    r = subprocess.run([str(paths.binary("ctf-gen")), "--scenario", str(scn), "--nav-json"],
                       capture_output=True, text=True, check=True)
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("nav")
    scn = _nav_scenario(tmp)
    sets = [f"sim.duration_days={DAYS}"]
    out: dict = {"scenario": scn, "block": _nav_block(scn)}
    for name, path in (("perfect", DEFAULT), ("nav", scn)):
        m = tmp / f"{name}.json"
        h = tmp / f"{name}.hist"
        kw = {"nav_history": tmp / "nav.navh"} if name == "nav" else {}
        res = batch.run(path, sets=sets, history=h, every=EVERY, metrics_json=m, **kw)
        assert res["returncode"] == 0, res["stderr"]
        out[name] = {"metrics": json.loads(m.read_text()), "hist": batch.read_history(h)}
    out["navh"] = batch.read_nav_history(tmp / "nav.navh")
    return out


def _sigma(runs: dict) -> np.ndarray:
    """Physical 1-sigma of the 12 states per record: sqrt(diag P) D."""
    D = np.asarray(runs["block"]["p0_sigma"])
    P = runs["navh"]["P"]
    return np.sqrt(np.einsum("nii->ni", P)[:, :12]) * D[:12]


def test_nav_enabled_block(runs: dict) -> None:
    nav = runs["block"]
    assert nav["enabled"] == 1 and nav["reject_hold"] < nav["reject_safe"]
    assert min(nav["p0_sigma"]) > 0 and min(nav["r_sigma"]) > 0


def test_loop_converges_like_perfect_state(runs: dict) -> None:
    mp, mn = runs["perfect"]["metrics"], runs["nav"]["metrics"]
    assert mn["exit"] == "ok" and mp["exit"] == "ok"
    assert mn["safe_steps"] == 0 and mn["hold_steps"] == 0
    h, hp = runs["nav"]["hist"], runs["perfect"]["hist"]
    l_m = h["l_m"]
    sig = _sigma(runs)[-1]
    XN, XP = h["X"][-1], hp["X"][-1]
    d_eps = abs(XN[5] - XP[5]) * l_m
    d_ang = np.abs(XN[3:5] - XP[3:5])
    d_pos = np.linalg.norm(XN[0:3] - XP[0:3]) * l_m
    print(f"\nfinal difference nav - perfect after {DAYS} days: Ld {d_eps:.3e} m (5 sigma "
          f"{5 * sig[5] * l_m:.3e}), alpha/beta {d_ang} rad (5 sigma {5 * sig[3:5]}), position "
          f"{d_pos:.3e} m (5 sigma {5 * np.linalg.norm(sig[0:3]) * l_m:.3e})")
    print(f"final Ld error: perfect {mp['final_ld_err_m']:.6e} m, nav {mn['final_ld_err_m']:.6e} "
          f"m; final position error {mp['final_pos_err_m']:.6e} / {mn['final_pos_err_m']:.6e} m")
    assert d_eps <= 5.0 * sig[5] * l_m
    assert np.all(d_ang <= 5.0 * sig[3:5])
    assert d_pos <= 5.0 * np.linalg.norm(sig[0:3]) * l_m


def test_estimate_consistent_after_first_day(runs: dict) -> None:
    nh, h = runs["navh"], runs["nav"]["hist"]
    assert np.array_equal(nh["tau"], h["tau"])  # the same recorded steps
    D = np.asarray(runs["block"]["p0_sigma"])[:12]
    e = nh["xhat"][:, :12] - h["X"]
    sig = _sigma(runs)
    after = h["t_s"] >= 86400.0
    z = np.abs(e[after]) / sig[after]
    inside = np.mean(z <= 4.0, axis=0)
    es = e[after] / D
    P12 = nh["P"][after][:, :12, :12]
    nees = np.einsum("ni,ni->n", es, np.linalg.solve(P12, es[..., None])[..., 0])
    conv = np.array([1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1], dtype=float)
    conv[[0, 1, 2, 5]] = h["l_m"]
    conv[[6, 7, 8, 11]] = h["l_m"] * h["omega"]
    conv[[9, 10]] = h["omega"]
    rms = np.sqrt(np.mean((e[after] * conv) ** 2, axis=0))
    print("\nestimation error after day 1 (rms, m m m rad rad m; m/s m/s m/s rad/s rad/s m/s):")
    for i, n in enumerate(NAMES):
        print(f"  {n:7s} rms {rms[i]:.3e}  mean sigma {np.mean(sig[after][:, i] * conv[i]):.3e}"
              f"  within 4 sigma {inside[i]:.4f}")
    print(f"NEES (12): mean {nees.mean():.3f}, in the 95 % interval [4.404, 23.337] "
          f"{np.mean((nees > 4.404) & (nees < 23.337)):.3f}")
    assert np.all(inside >= 0.99), dict(zip(NAMES, inside))


@pytest.mark.parametrize("group,m", [(1, 1), (2, 2)])
def test_nis_mean_in_band(runs: dict, group: int, m: int) -> None:
    nh = runs["navh"]
    st = nh["status"][:, group]
    nis = nh["nis"][st == 1, group]
    n = nis.size
    assert n > 1000
    band = 4.0 * np.sqrt(2.0 * m / n)
    rej = int(np.sum(st == 2))
    print(f"\ngroup {group}: {n} accepted, {rej} rejected, mean NIS {nis.mean():.4f} "
          f"(band {m} +- {band:.4f})")
    assert abs(nis.mean() - m) <= band
