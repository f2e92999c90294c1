"""The sound default design (docs/design.md): harness/scenarios/paper-tuned.json.

- its weights are Bryson's rule on the documented physical scales;
- its closed-loop poles at X0 are in the left half-plane with margin, in the Python
  reference and in the flight table that ctf-gen makes;
- F_e (control.sdc = "target") satisfies f(X) - f(Xr) = F_e(X)(X - Xr) with f from the plant
  oracle, and is the Jacobian at the target (closed forms of the CRTBP at L2);
- the thrust bound: the unstable eigenvalue against its closed form;
- a 2-day lockstep SIL run of paper-tuned.json equals the Python reference closed loop to
  1e-6; the paper-literal run stops at its guard with its report written;
- the host SDRE baseline in C (ctf-batch, design sdre) commands what the Python reference's
  SDRE commands along its own path.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctfsil import batch, control, design, model, report, sil
from ctfsil.closedloop import run_closed_loop, trajectory
from ctfsil.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
TUNED = REPO / "harness" / "scenarios" / "paper-tuned.json"
PAPER = REPO / "harness" / "scenarios" / "paper.json"


@pytest.fixture(scope="module")
def tuned():
    return load_scenario(TUNED)


@pytest.fixture(scope="module")
def ctl(tuned):
    return control.ReferenceController(tuned)


def test_weights_are_bryson_on_the_documented_scales(tuned):
    Q, R = design.bryson_weights(design.BRYSON_SCALES, tuned)
    np.testing.assert_allclose(tuned.control.Q, Q, rtol=1e-5)
    np.testing.assert_allclose(tuned.control.R_u, R, rtol=1e-5)
    # and rho makes v inert: the U gain does not change when rho grows 100x
    doc = json.loads(TUNED.read_text())
    doc["control"]["rho"] *= 100.0
    big = control.ReferenceController(doc)
    K = lambda c: (c.d.Rinv[:6, None] * (c.d.Bm0[:, :6].T @ c.d.T0))  # noqa: E731
    ctl0 = control.ReferenceController(tuned)
    assert np.max(np.abs(K(big) - K(ctl0))) <= 1e-6 * np.max(np.abs(K(ctl0)))


def test_options_are_those_documented(tuned):
    assert tuned.control.feedforward is True
    assert str(getattr(tuned.control.sdc, "value", tuned.control.sdc)) == "target"
    assert str(getattr(tuned.control.design, "value", tuned.control.design)) == "theta_d"
    assert tuned.srp.enabled and (tuned.srp.A1, tuned.srp.A2) == (1.5, 2.6)
    X0 = model.initial_state(model.PlantParams.from_scenario(tuned), tuned)
    lw = tuned.l_m * tuned.omega
    np.testing.assert_allclose(X0[6:9] * lw, [0.1, -0.1, 0.0], rtol=1e-12)  # m/s
    np.testing.assert_allclose(X0[9:11], [0.1, -0.1])  # non-dimensional, as printed


def test_closed_loop_poles_in_lhp_with_margin(ctl, tuned, tmp_path):
    ev = np.linalg.eigvals(ctl.d.Acl)
    assert np.max(ev.real) < -1.0, np.max(ev.real)  # slowest time constant < 1/omega = 4.3 d
    assert ctl.d.care_residual < 1e-12
    # the flight table's Acl (ctf-gen, LAPACKE) has the same spectrum
    table = tmp_path / "t.bin"
    sil.make_table(TUNED, table)
    r = subprocess.run([str(sil.binary("ctf-gen")), "--dump", str(table)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("eig(Acl), fastest first"))
    ev_c = np.array([complex(float(ln.split()[1]), float(ln.split()[2])) for ln in
                     lines[k + 1:k + 13]])
    ev_p = sorted(ev, key=lambda z: (z.real, z.imag))
    ev_c = sorted(ev_c, key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(np.array(ev_c), np.array(ev_p), rtol=1e-7)


def _is_float(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


def test_Fe_identity_against_the_plant(ctl, tuned):
    p = model.PlantParams.from_scenario(tuned)
    rng = np.random.default_rng(5)
    Xr = ctl.Xr
    fr = model.deriv(p, 0.0, Xr, srp=False)
    for _ in range(50):
        X = Xr + np.concatenate([rng.uniform(-1e-3, 1e-3, 3), rng.uniform(-0.3, 0.3, 2),
                                 [Xr[5] * rng.uniform(-0.5, 0.5)], rng.uniform(-1e-3, 1e-3, 3),
                                 rng.uniform(-0.5, 0.5, 2), [Xr[5] * rng.uniform(-5, 5)]])
        j = int(rng.integers(0, 12))
        X[j] = Xr[j]  # one exact zero offset (the central-difference column)
        Fe = control.sdc_target_matrix(X, Xr, ctl.p)
        lhs = Fe @ (X - Xr)
        rhs = model.deriv(p, 0.0, X, srp=False) - fr
        _, scale = model.deriv_and_scale(p, 0.0, X, srp=False)
        assert np.max(np.abs(lhs - rhs) / (scale + 1e-300)) < 1e-9


def test_Fe_at_target_is_the_CRTBP_linearization(ctl):
    Fe = control.sdc_target_matrix(ctl.Xr, ctl.Xr, ctl.p)
    x = ctl.x_L2
    s = (1 - ctl.nu) / (1 + x) ** 3 + ctl.nu / x**3
    assert Fe[6, 0] == pytest.approx(1 + 2 * s, rel=1e-8)
    assert Fe[7, 1] == pytest.approx(1 - s, rel=1e-7)
    assert Fe[8, 2] == pytest.approx(-s, rel=1e-8)
    assert Fe[6, 7] == pytest.approx(2.0) and Fe[7, 6] == pytest.approx(-2.0)


def test_thrust_bound_eigenvalue_closed_form(tuned):
    b = design.thrust_lower_bound(tuned)
    x = design.control.x_l2(tuned.nu)
    c2 = (1 - tuned.nu) / (1 + x) ** 3 + tuned.nu / x**3
    lam = math.sqrt((c2 - 2 + math.sqrt(9 * c2 * c2 - 8 * c2)) / 2)  # Szebehely
    assert b.lam == pytest.approx(lam, rel=1e-7)
    # docs/control.md §8: "about 2.1 mN per axis", so the paper's < 1.5 mN cannot hold at t = 0
    assert 1.9e-3 < b.per_axis_N < 2.3e-3
    # the bound is met with equality by the best bang-bang thrust against the mode
    ctl = control.ReferenceController(tuned, design="lqr")
    A = control.sdc_target_matrix(ctl.Xr, ctl.Xr, ctl.p)[np.ix_([0, 1, 2, 6, 7, 8],
                                                               [0, 1, 2, 6, 7, 8])]
    ev, W = np.linalg.eig(A.T)
    w = np.real(W[:, np.argmax(ev.real)])
    z0 = (ctl.X0 - ctl.Xr)[[0, 1, 2, 6, 7, 8]]
    a = -np.sign(w[3:]) * np.sign(w @ z0) * b.per_axis_N / ctl.scale_thrust
    assert abs(b.lam * (w @ z0) + w[3:] @ a) <= 1e-9 * abs(b.lam * (w @ z0))


def test_claim_verdict_not_physically_possible():
    t = np.linspace(0, 40, 401)
    h = {"t_days": t, "pos_err_km": np.zeros_like(t), "alpha": 0 * t, "beta": 0 * t,
         "Ld_m": 35 + 0 * t, "thrust_N": np.full((len(t), 3), 3e-3),
         "transverse_N": np.zeros((len(t), 2)), "coulomb_N": 0 * t, "q1_C": 2e-6 + 0 * t}
    c = {x.key: x for x in report.evaluate_claims(h, thrust_bound_N=2.07e-3)}
    assert c["thrust_max"].verdict == "not physically possible"
    assert "2.07 mN" in c["thrust_max"].reason
    c = {x.key: x for x in report.evaluate_claims(h, thrust_bound_N=1.0e-3)}
    assert c["thrust_max"].verdict == "NOT reproduced"


STEPS_2_DAYS = 17280


@pytest.fixture(scope="module")
def tuned_2days(tmp_path_factory):
    d = tmp_path_factory.mktemp("tuned")
    doc = json.loads(TUNED.read_text())
    doc["sim"]["duration_days"] = 2.0
    scn = d / "tuned-2d.json"
    scn.write_text(json.dumps(doc, indent=1))
    res = sil.run(scn, d / "run", timeout_s=300)
    ref = run_closed_loop(scn, steps=STEPS_2_DAYS)
    return scn, res, ref


def test_tuned_2day_sil_equals_reference(tuned_2days):
    scn, res, ref = tuned_2days
    assert res.status == "ok" and res.isolated, (res.message, res.sim_stderr_tail)
    from ctfsil import logio

    log = logio.load_npz(res.npz)
    s = load_scenario(scn)
    acc = report.accuracy(log, ref, s)
    assert acc["states_compared"] == STEPS_2_DAYS + 1
    assert acc["max_rel"] <= 1e-6, {k: v["max_rel"] for k, v in acc["components"].items()}
    for k in ("thrust_N", "torque_Nm", "q_C"):
        assert acc["commands"][k]["max_rel"] <= 1e-6, acc["commands"]
    _, _, X = trajectory(log)
    assert abs(X[-1, 5] * s.l_m - 35.0) < 0.2  # the length maneuver is done in 2 days
    assert np.ptp(X[:, 3]) > 0.09  # and the angles moved from 0.1 rad


def test_paper_run_stops_at_its_guard_with_the_report(tmp_path):
    res = sil.run(PAPER, tmp_path / "paper", timeout_s=120)
    assert res.status == "guard", res.message
    md = report.make_report(tmp_path / "paper", reference=None).read_text()
    assert "divergence guard" in md and "NOT reproduced" in md
    sm = json.loads((tmp_path / "paper" / "summary.json").read_text())
    assert sm["diagnostics"] is not None and sm["thrust_bound"]["per_axis_N"] > 1.5e-3


def test_c_sdre_matches_reference_sdre(tuned, tmp_path):
    """ctf-batch's SDRE (fsw/ground/ctf_sdre.c, LAPACKE) against the Python reference's SDRE
    (scipy) at the states of the batch run's own path."""
    hp = tmp_path / "sdre.hist"
    r = batch.run(TUNED, sets=["control.design=sdre"], history=hp, steps=60)
    assert r["returncode"] == 0 and r["exit"] == "ok", r
    h = batch.read_history(hp)
    ref = control.ReferenceController(tuned, design="sdre")
    for k in (0, 1, 17, 59):
        c = ref.step(h["tau"][k], h["X"][k])
        np.testing.assert_allclose(h["thrust_N"][k], c.thrust_N, rtol=1e-7,
                                   atol=1e-7 * np.max(np.abs(c.thrust_N)))
        np.testing.assert_allclose(h["torque_Nm"][k], c.torque_Nm, rtol=1e-7,
                                   atol=1e-7 * np.max(np.abs(c.torque_Nm)))
        np.testing.assert_allclose(h["q_C"][k], c.q_C, rtol=1e-7, atol=1e-13)


def test_apply_overrides():
    doc = json.loads(TUNED.read_text())
    out = design.apply_overrides(doc, {"initial.dpos_km": "scale:2", "debye_m": 30.0})
    assert out["initial"]["dpos_km"] == [2 * v for v in doc["initial"]["dpos_km"]]
    assert out["debye_m"] == 30.0 and doc["debye_m"] == 20.0
    with pytest.raises(KeyError, match="nosuch"):
        design.apply_overrides(doc, {"nosuch.key": 1})
