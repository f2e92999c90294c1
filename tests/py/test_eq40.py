"""The paper's robustness condition (Eq. 40, docs/control.md §14; ctfsil.robust_condition).

- The derivation, checked where the optimal value function is exact: a linear design model
  X' = A e + B U + (I - B B+) v with the structure of B (zero upper block, diagonal lower
  block), V = 1/2 e^T P e with P the Riccati solution of (A, Bm, Q, R), Q = rho^2 C^T sigma C
  + Qt, R = blkdiag(2 Rt^T Rt, rho^2 I12). Along X' = A e + B U* + d the derivative of V is
  computed directly and compared with the identity of Eq. 45 (to rounding), the bound of
  §14.3 (any d with ||d|| <= g_max) and the matched bound of §14.5 (d in the range of B).
- The margin at X = Xr in closed form (with the bound g_max of Eqs. 49-51 on e and on X);
  ||Rt B+|| against the spectral norm of the matrix
  control.B_pinv; the disturbance against the SRP in closed form (docs/model.md §5).
- The command line on paper.json (needs ctf-batch: a 135-step run).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from ctfsil import control, model, robust_condition as rc
from ctfsil.__main__ import main
from ctfsil.scenario import load_scenario

matplotlib.use("Agg")

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "harness" / "scenarios" / "paper.json"
TUNED = REPO / "harness" / "scenarios" / "paper-tuned.json"


# --- the derivation on an exact value function ----------------------------------------------


def _lq(seed: int) -> dict[str, np.ndarray | float]:
    r = np.random.default_rng(seed)
    n = 12
    A = np.zeros((n, n))
    A[:6, 6:] = np.eye(6)
    A[6:, :] = r.normal(scale=0.5, size=(6, n))
    D6 = r.uniform(0.5, 2.0, 6)
    B = np.zeros((n, 6))
    B[6:, :] = np.diag(D6)
    Bp = np.linalg.pinv(B)
    Pu = np.eye(n) - B @ Bp  # diag(I6, 0) up to rounding
    rho = float(r.uniform(0.5, 2.0))
    sigma = r.uniform(0.1, 1.0, 6)
    Rt = np.diag(r.uniform(0.5, 2.0, 6))
    Qt = np.diag(r.uniform(0.5, 3.0, n))
    CsC = np.zeros((n, n))
    CsC[:6, :6] = np.diag(sigma)
    Q = rho**2 * CsC + Qt
    Bm = np.hstack([B, Pu])
    R = np.diag(np.concatenate([np.diag(2.0 * Rt.T @ Rt), np.full(n, rho**2)]))
    P = solve_continuous_are(A, Bm, Q, R)
    return {"A": A, "B": B, "Bp": Bp, "Pu": Pu, "rho": rho, "CsC": CsC, "Rt": Rt, "Qt": Qt,
            "Q": Q, "Bm": Bm, "R": R, "P": P}


@pytest.mark.parametrize("seed", range(4))
def test_eq45_identity_and_the_bound_on_an_exact_value_function(seed: int) -> None:
    s = _lq(seed)
    A, B, Bp, P, R, Bm = s["A"], s["B"], s["Bp"], s["P"], s["R"], s["Bm"]
    rho, Rt, Qt, Q, CsC, Pu = s["rho"], s["Rt"], s["Qt"], s["Q"], s["CsC"], s["Pu"]
    xi2 = float(np.min(np.linalg.eigvalsh(Qt)))
    nb = float(np.linalg.norm(Rt @ Bp, 2))
    r = np.random.default_rng(100 + seed)
    worst = -np.inf
    for _ in range(200):
        e = r.normal(size=12)
        M = -np.linalg.solve(R, Bm.T @ P @ e)
        U, v = M[:6], M[6:]
        # the optimality conditions (Eqs. 41-42) of this exact optimum
        np.testing.assert_allclose(B.T @ P @ e, -2.0 * Rt.T @ Rt @ U, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(Pu @ P @ e, -rho**2 * (Pu @ v), rtol=1e-9, atol=1e-9)
        g2 = float(e @ CsC @ e)  # g_max on e (docs/control.md §14.4)
        d = r.normal(size=12)
        d *= math.sqrt(g2) * r.uniform(0.0, 1.0) / np.linalg.norm(d)  # ||d|| <= g_max
        Vdot = float((P @ e) @ (A @ e + B @ U + d))
        eq45 = (-0.5 * rho**2 * g2 - 0.5 * e @ Qt @ e - np.sum((Rt @ U) ** 2)
                + 0.5 * rho**2 * np.sum(v * v) - rho**2 * v @ d
                - 2.0 * (Rt @ U) @ (Rt @ Bp @ d))
        scale = abs(float(e @ P @ e)) + abs(eq45)
        assert Vdot == pytest.approx(eq45, abs=1e-9 * scale)
        bound = -0.5 * xi2 * float(e @ e) + rho**2 * float(v @ v) + nb**2 * g2
        assert Vdot <= bound + 1e-9 * scale
        worst = max(worst, Vdot - bound)
        # matched d (in the range of B): the sharper bound of §14.5 with the design's Q
        dm = B @ Bp @ d
        Vm = float((P @ e) @ (A @ e + B @ U + dm))
        bm = -0.5 * float(e @ Q @ e) + 0.5 * rho**2 * float(v @ v) + float(
            np.sum((Rt @ Bp @ dm) ** 2))
        assert Vm <= bm + 1e-9 * scale
    assert worst < 0.0


def test_eq40_reading_a_makes_vdot_negative() -> None:
    """Where 2 rho^2 ||v||^2 + 2 ||Rt B+||^2 g^2 < xi^2 ||e||^2 (reading A), V' < 0 for every
    admissible d; reading B (rho^2 ||v||^2 in place of 2 rho^2 ||v||^2) does not give it."""
    s = _lq(7)
    A, B, Bp, P, R, Bm = s["A"], s["B"], s["Bp"], s["P"], s["R"], s["Bm"]
    rho, Rt, Qt, CsC = s["rho"], s["Rt"], s["Qt"], s["CsC"]
    xi2 = float(np.min(np.linalg.eigvalsh(Qt)))
    nb = float(np.linalg.norm(Rt @ Bp, 2))
    r = np.random.default_rng(8)
    n_holding = 0
    for _ in range(2000):
        e = r.normal(size=12) * np.r_[r.uniform(0, 1) * np.ones(6), np.ones(6)]
        M = -np.linalg.solve(R, Bm.T @ P @ e)
        U, v = M[:6], M[6:]
        g2 = float(e @ CsC @ e)
        if not 2 * rho**2 * v @ v + 2 * nb**2 * g2 < xi2 * e @ e:
            continue
        n_holding += 1
        for _k in range(20):
            d = r.normal(size=12)
            d *= math.sqrt(g2) / np.linalg.norm(d)
            assert float((P @ e) @ (A @ e + B @ U + d)) < 0.0
    assert n_holding > 0


# --- closed forms on the project's scenarios --------------------------------------------------


def test_margin_at_the_target_in_closed_form() -> None:
    doc = json.loads(TUNED.read_text())
    s = load_scenario(TUNED)
    ctrl = control.ReferenceController(s)
    Xr = ctrl.Xr
    res = rc.evaluate(np.array([0.0, 1e-3]), np.vstack([Xr, Xr]), s, controller=ctrl)
    ser = res["series"]
    np.testing.assert_array_equal(ser["e_sq"], 0.0)
    np.testing.assert_array_equal(ser["rho2_v_sq"], 0.0)  # M = -R^-1 Bm^T P e = 0 at e = 0
    for q in rc.QT_READINGS:
        np.testing.assert_array_equal(ser[f"g_allow_sq_{q}"], 0.0)
        assert res["readings"][q]["paper_error"]["fraction_of_time"] == 0.0  # 0 < 0 fails
    np.testing.assert_array_equal(ser["g_max_sq_error"], 0.0)
    ld = doc["target"]["Ld_m"]
    xl2 = model.x_l2(doc["nu"])
    np.testing.assert_allclose(ser["g_max_sq_state"], 10.0 * (xl2**2 + (ld / doc["l_m"]) ** 2),
                               rtol=1e-14)
    Ru = np.asarray(doc["control"]["R_u"], dtype=float)
    dinv = np.array([1.0, 1.0, 1.0, ld * ld, ld * ld, 1.0])
    np.testing.assert_allclose(ser["rt_bplus"], np.max(np.sqrt(Ru / 2.0) * dinv), rtol=1e-14)
    # Qt folded: Q - rho^2 sigma on the configuration; printed: Q
    Q = np.asarray(doc["control"]["Q"], dtype=float)
    rho = doc["control"]["rho"]
    assert res["readings"]["printed"]["xi2"] == np.min(Q)
    assert res["readings"]["folded"]["xi2"] == np.min(np.r_[Q[:6] - rho**2 * 10.0, Q[6:]])


def test_rt_bplus_norm_is_the_spectral_norm_of_rt_bpinv() -> None:
    s = load_scenario(PAPER)
    p = model.PlantParams.from_scenario(s)
    r = np.random.default_rng(3)
    X = np.tile(model.target_state(p, s), (50, 1))
    X[:, 3:5] = r.uniform(-1.2, 1.2, (50, 2))
    X[:, 5] *= r.uniform(0.3, 3.0, 50)
    Rt = r.uniform(1e-3, 1e3, 6)
    got = rc.rt_bplus_norm(X, p.l, Rt)
    Bp = control.B_pinv(X, p)
    want = np.array([np.linalg.norm(np.diag(Rt) @ Bp[k], 2) for k in range(50)])
    np.testing.assert_allclose(got, want, rtol=1e-13)
    d = r.normal(size=(50, 12))
    np.testing.assert_allclose(rc.rt_bplus_d_sq(X, p.l, Rt, d),
                               [np.sum((np.diag(Rt) @ Bp[k] @ d[k]) ** 2) for k in range(50)],
                               rtol=1e-12)


def test_disturbance_is_the_srp_in_closed_form() -> None:
    doc = json.loads(PAPER.read_text())
    s = load_scenario(PAPER)
    p = model.PlantParams.from_scenario(s)
    Ld = 35.0
    X = np.zeros(12)
    X[0] = model.x_l2(doc["nu"])
    X[5] = Ld / doc["l_m"]  # alpha = beta = 0: u1, u2, u3 = x, y, z
    m1, m2 = doc["m1"], doc["m2"]
    m = m1 + m2
    b = m1 * m2 / m**2
    w2 = doc["omega"] ** 2
    gam, dl = math.radians(doc["srp"]["cone_deg"]), math.radians(doc["srp"]["clock_deg"])
    f = [doc["Cr"] * A * doc["solar_flux"] / doc["c_light"] * math.cos(gam) ** 2
         for A in (doc["srp"]["A1"], doc["srp"]["A2"])]
    ws = doc["omega"] - doc["omega_B"]
    Fsum = f[0] + f[1]
    Fd = (m2 / m) * f[0] - (m1 / m) * f[1]
    # sunlight along x: phase ws t - gamma = 0
    tau = gam * doc["omega"] / ws
    d = rc.disturbance(p, np.array([tau]), X[None, :])[0]
    want = np.zeros(12)
    want[6] = Fsum / (m * w2 * doc["l_m"])
    want[11] = Fd / (b * m * w2 * doc["l_m"])
    np.testing.assert_allclose(d, want, rtol=1e-12, atol=1e-12 * np.max(np.abs(want)))
    # across: phase pi/2, direction (0, -sin delta, cos delta)
    tau = (math.pi / 2 + gam) * doc["omega"] / ws
    d = rc.disturbance(p, np.array([tau]), X[None, :])[0]
    want = np.zeros(12)
    want[7] = -math.sin(dl) * Fsum / (m * w2 * doc["l_m"])
    want[8] = math.cos(dl) * Fsum / (m * w2 * doc["l_m"])
    want[9] = -math.sin(dl) * Fd / (b * m * w2 * Ld)  # Ld Fd.u2 / (b m w^2 Ld^2)
    want[10] = math.cos(dl) * Fd / (b * m * w2 * Ld)
    np.testing.assert_allclose(d, want, rtol=1e-10, atol=1e-10 * np.max(np.abs(want)))
    # all matched: the share of d in the range of B is 1
    assert rc._matched_share(d[None, :])[0] == pytest.approx(1.0, rel=1e-15)


def test_sample_indices_and_time_share() -> None:
    t = np.arange(100001) / 8640.0
    k = rc.sample_indices(t, 500)
    assert k[0] == 0 and k[-1] == t.size - 1 and np.all(np.diff(k) > 0) and k.size <= 500
    np.testing.assert_array_equal(rc.sample_indices(t[:300], 500), np.arange(300))
    tt = np.array([0.0, 1.0, 3.0, 6.0])
    assert rc._time_fraction(tt, np.array([True, False, True, False])) == 4.0 / 6.0


def test_cli_on_paper_json(tmp_path: Path) -> None:
    from matplotlib.figure import Figure

    saved: list[Figure] = []
    orig = Figure.savefig

    def rec(self: Figure, *a: object, **k: object) -> None:
        saved.append(self)
        orig(self, *a, **k)

    Figure.savefig = rec  # type: ignore[method-assign]
    try:
        assert main(["eq40", str(PAPER), "--out", str(tmp_path)]) == 0
    finally:
        Figure.savefig = orig  # type: ignore[method-assign]
    res = json.loads((tmp_path / "eq40_paper.json").read_text())
    assert (tmp_path / "eq40_paper.md").exists() and (tmp_path / "eq40_paper.png").exists()
    # one history record per step until the divergence guard stops the run at step 135
    # (docs/control.md §8); fewer than SAMPLES, so every state is evaluated
    assert res["states"] == 135 and res["samples"] == 135
    assert res["readings"]["folded"]["xi2"] == pytest.approx(1e5 - 200.0**2 * 10.0)
    assert not res["readings"]["folded"]["Qt_positive_definite"]
    assert all(a.get_xscale() == "symlog" for a in saved[-1].axes)


def test_study_section_from_a_batch_run_and_from_given_histories(tmp_path: Path) -> None:
    ctrl = control.ReferenceController(load_scenario(PAPER))
    h = {"t_days": np.array([0.0, 1e-4]), "X": np.vstack([ctrl.Xr, ctrl.Xr])}
    L = rc.study_section(tmp_path, [("paper.json (batch)", PAPER, None),
                                    ("paper.json (given)", PAPER, h),
                                    ("missing", tmp_path / "none.json", None)])
    text = "\n".join(L)
    assert "### paper.json (batch)" in text and "### paper.json (given)" in text
    assert "](eq40/eq40_paper.png)" in text
    assert "### missing" in text and "Not evaluated" in text
    assert (tmp_path / "eq40" / "eq40_paper.json").exists()
    assert (tmp_path / "eq40" / "eq40_paper.png").exists()
