"""The sound default design (docs/design.md): harness/scenarios/paper-tuned.json.

- its weights are Bryson's rule on the documented physical scales, converted by hand from SI
  to the units of docs/model.md §1 for entries of each kind;
- its closed-loop poles at X0 are in the left half-plane with margin, in the Python
  reference and in the flight table that ctf-gen makes;
- F_e (control.sdc = "target") satisfies f(X) - f(Xr) = F_e(X)(X - Xr) with f from the plant
  oracle, and is the Jacobian at the target (closed forms of the CRTBP at L2);
- the thrust bound against an independent computation (Szebehely's eigenvalue, scipy's left
  eigenvector of the closed-form CRTBP Jacobian) and as the threshold of the simulated
  linear dynamics (3 % under it the unstable mode grows under the best admissible thrust,
  3 % over it shrinks);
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
import scipy.linalg as sla
from scipy.optimize import brentq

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


# --- the Bryson weights, converted by hand ------------------------------------------------------
#
# docs/model.md §1 and §3: lengths in l = 3.89e8 m, time in 1/omega (omega = 2.662e-6 rad/s),
# mass in m = m1 + m2 = 300 kg, b = m1 m2 / m^2 = 1/4. Hence a speed of 1 is
# l omega = 1035.518 m/s, a thrust of 1 is m omega^2 l = 0.8269646748 N, a torque of 1 is
# b m omega^2 = 5.314683e-10 N m (U4 = T_alpha / (b m omega^2), m^2 carried by the unit) and a
# Coulomb force of 1 is b m omega^2 l = 0.2067411687 N. Bryson: weight = 1 / scale^2.
HAND_L, HAND_W, HAND_M, HAND_B = 3.89e8, 2.662e-6, 300.0, 0.25
HAND_Q = {
    0: (3.89e8 / 22e3) ** 2,  # x: 22 km -> (3.89e8 m / 22e3 m)^2 = 3.126467e8
    5: (3.89e8 / 0.05) ** 2,  # eps: 0.05 m -> (3.89e8 / 0.05)^2 = 6.05284e19
    6: (1035.518 / 0.075) ** 2,  # x': 0.075 m/s -> (1035.518 / 0.075)^2 = 1.906307e8
    9: (2.662e-6 / 1.2e-6) ** 2,  # alpha': 1.2e-6 rad/s -> (omega / 1.2e-6)^2 = 4.921003
}
HAND_R = {
    0: (0.8269646748 / 1.3e-3) ** 2,  # T_X: 1.3 mN -> (0.82696 N / 1.3e-3 N)^2 = 4.046571e5
    3: (5.314683e-10 / 9e-5) ** 2,  # T_alpha: 9e-5 N m -> 3.487143e-11
    5: (0.2067411687 / 3e-6) ** 2,  # T_L: 3 uN -> (0.20674 N / 3e-6 N)^2 = 4.749101e9
}


def test_weights_are_bryson_on_the_documented_scales_by_hand(tuned):
    # the scenario's constants are those the hand numbers above were written for
    assert (tuned.l_m, tuned.omega, tuned.m1 + tuned.m2) == (HAND_L, HAND_W, HAND_M)
    assert tuned.m1 * tuned.m2 / (tuned.m1 + tuned.m2) ** 2 == HAND_B
    # the unit conversions of the comments, from the constants
    assert HAND_L * HAND_W == pytest.approx(1035.518, rel=1e-12)
    assert HAND_M * HAND_W**2 * HAND_L == pytest.approx(0.8269646748, rel=1e-10)
    assert HAND_B * HAND_M * HAND_W**2 == pytest.approx(5.314683e-10, rel=1e-12)
    assert HAND_B * HAND_M * HAND_W**2 * HAND_L == pytest.approx(0.2067411687, rel=1e-9)
    # the scenario's rounded weights (6 digits) and the generator against the hand numbers
    Q, R = design.bryson_weights(design.BRYSON_SCALES, tuned)
    for i, v in HAND_Q.items():
        assert tuned.control.Q[i] == pytest.approx(v, rel=1e-5), i
        assert Q[i] == pytest.approx(v, rel=1e-9), i
    for j, v in HAND_R.items():
        assert tuned.control.R_u[j] == pytest.approx(v, rel=1e-5), j
        assert R[j] == pytest.approx(v, rel=1e-9), j
    # the axes share their scale: x = y = z, alpha = beta, the three thrust axes
    for a, b in ((0, 1), (0, 2), (3, 4), (6, 7), (6, 8), (9, 10)):
        assert tuned.control.Q[a] == tuned.control.Q[b], (a, b)
    assert tuned.control.R_u[0] == tuned.control.R_u[1] == tuned.control.R_u[2]
    assert tuned.control.R_u[3] == tuned.control.R_u[4]
    # the remaining entries against the generator, six digits (the file's rounding)
    np.testing.assert_allclose(tuned.control.Q, Q, rtol=1e-5)
    np.testing.assert_allclose(tuned.control.R_u, R, rtol=1e-5)


def test_rho_makes_v_inert(tuned):
    """The U gain does not change when rho grows 100x (docs/control.md §8)."""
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


# --- the thrust bound, computed independently ---------------------------------------------------


def _crtbp_l2(nu: float) -> tuple[float, float, np.ndarray]:
    """x_L2 (from the Moon, units of l), c2 and the 6x6 Jacobian of the point-mass CRTBP there,
    written from docs/model.md §3 (x, y, z rows without the b eps^2 terms): with
    c2 = (1 - nu)/(1 + x)^3 + nu/x^3, x'' = (1 + 2 c2) x + 2 y', y'' = (1 - c2) y - 2 x',
    z'' = -c2 z (Szebehely, Theory of Orbits, the collinear points)."""
    xl = brentq(lambda x: 1.0 - nu + x - (1.0 - nu) / (1.0 + x) ** 2 - nu / x**2, 0.05, 0.5,
                xtol=1e-15)
    c2 = (1.0 - nu) / (1.0 + xl) ** 3 + nu / xl**3
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3, 0], A[4, 1], A[5, 2] = 1.0 + 2.0 * c2, 1.0 - c2, -c2
    A[3, 4], A[4, 3] = 2.0, -2.0
    return xl, c2, A


def test_thrust_bound_against_an_independent_computation(tuned):
    """The bound lam |w^T z0| / ||B^T w||_1 (times m omega^2 l) with lam from Szebehely's
    closed form, w the left eigenvector of the closed-form Jacobian by scipy.linalg.eig, and
    z0 from the scenario's numbers; docs/control.md §8: "about 2.1 mN per axis", so the
    paper's < 1.5 mN cannot hold at t = 0."""
    doc = json.loads(TUNED.read_text())
    nu, l, w = doc["nu"], doc["l_m"], doc["omega"]
    xl, c2, A = _crtbp_l2(nu)
    assert xl == pytest.approx(0.1678327481, abs=1e-10)  # docs/model.md, x_L2
    lam = math.sqrt((c2 - 2 + math.sqrt(9 * c2 * c2 - 8 * c2)) / 2)  # Szebehely
    ev, vl = sla.eig(A, left=True, right=False)
    k = int(np.argmax(ev.real))
    assert ev[k].real == pytest.approx(lam, rel=1e-12) and abs(ev[k].imag) < 1e-12
    wl = np.real(vl[:, k])
    np.testing.assert_allclose(wl @ A, lam * wl, atol=1e-12 * np.max(np.abs(wl)))
    z0 = np.r_[np.asarray(doc["initial"]["dpos_km"]) * 1e3 / l,
               np.asarray(doc["initial"]["vel_mps"]) / (l * w)]
    bound_N = lam * abs(wl @ z0) / np.sum(np.abs(wl[3:])) * (doc["m1"] + doc["m2"]) * w**2 * l
    b = design.thrust_lower_bound(tuned)
    assert b.lam == pytest.approx(lam, rel=1e-9)
    assert b.per_axis_N == pytest.approx(bound_N, rel=1e-9)
    assert b.doubling_days == pytest.approx(math.log(2) / (lam * w) / 86400.0, rel=1e-9)
    assert 1.9e-3 < b.per_axis_N < 2.3e-3


def _mode_history(A: np.ndarray, z0: np.ndarray, wl: np.ndarray, a_max: float,
                  tau_end: float, n: int) -> np.ndarray:
    """RK4 of z' = A z + B a, B = [0; I3], with the admissible (|a_i| <= a_max) law that
    lowers the unstable mode m = w^T z fastest: a = -a_max sign(w_v) sign(m). Returns m at
    each step."""
    h = tau_end / n
    z = z0.copy()
    out = np.empty(n + 1)
    out[0] = wl @ z
    for i in range(n):
        a = -a_max * np.sign(wl[3:]) * np.sign(wl @ z)  # held over the step (zero-order hold)

        def f(x: np.ndarray) -> np.ndarray:
            return A @ x + np.r_[0.0, 0.0, 0.0, a]

        k1 = f(z)
        k2 = f(z + 0.5 * h * k1)
        k3 = f(z + 0.5 * h * k2)
        k4 = f(z + h * k3)
        z = z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = wl @ z
    return out


@pytest.mark.parametrize("factor, grows", [(0.97, True), (1.03, False)])
def test_thrust_bound_is_the_threshold_of_the_linear_dynamics(tuned, factor, grows):
    """Simulated: with a per-axis limit 3 % under the bound even the best admissible thrust
    against the unstable mode lets it grow from X0 (so every admissible thrust does, since
    d/dtau (w^T z) >= lam w^T z - a_max ||w_v||_1 for m > 0); 3 % over, that thrust shrinks
    it. Over one day the mode moves by (1 - factor) (e^(lam tau) - 1) of m0 ~ 2 %, which the
    check resolves."""
    doc = json.loads(TUNED.read_text())
    nu, l, w = doc["nu"], doc["l_m"], doc["omega"]
    _, _, A = _crtbp_l2(nu)
    ev, vl = sla.eig(A, left=True, right=False)
    k = int(np.argmax(ev.real))
    lam, wl = float(ev[k].real), np.real(vl[:, k])
    z0 = np.r_[np.asarray(doc["initial"]["dpos_km"]) * 1e3 / l,
               np.asarray(doc["initial"]["vel_mps"]) / (l * w)]
    a_max = factor * design.thrust_lower_bound(tuned).per_axis_N \
        / ((doc["m1"] + doc["m2"]) * w**2 * l)
    tau_end = 86400.0 * w
    m = _mode_history(A, z0, wl, a_max, tau_end, 400)
    s = np.sign(m[0])
    # the 1-D mode equation m' = lam m - a_max ||w_v||_1 sign(m0) solved in closed form: the
    # simulation of the 6-D system follows it (w is a left eigenvector of the simulated A)
    c = a_max * np.sum(np.abs(wl[3:])) * s
    tau = np.linspace(0.0, tau_end, len(m))
    np.testing.assert_allclose(m, c / lam + (m[0] - c / lam) * np.exp(lam * tau),
                               rtol=1e-9, atol=1e-12 * abs(m[0]))
    d = np.diff(np.abs(m))
    if grows:
        assert np.all(d > 0) and abs(m[-1]) > 1.015 * abs(m[0]), (m[0], m[-1])
    else:
        assert np.all(d < 0) and abs(m[-1]) < 0.985 * abs(m[0]), (m[0], m[-1])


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
