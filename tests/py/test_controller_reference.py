"""The Python reference controller (harness/ctfsil/control.py) and the C flight software
against it.

Every check compares against something computed independently: the equations of motion
written in vector form and derived again from the Lagrangian by complex-step differentiation,
scipy's Riccati/Lyapunov solvers (residuals), the perturbation order of the theta-D series
against the SDRE solution, closed forms of the charge law, and, for the C programs, the
reference law on the same inputs (`ctf-fsw eval --table TABLE` contract).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from ctfsil import codes, model
from ctfsil import control as C
from ctfsil import scenario as S

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "harness" / "scenarios" / "paper.json"
N_C_SAMPLES = 500
C_RTOL = 1e-8  # the agreement required of the C flight software (relative, see _scaled_err)


# --- fixtures ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scn() -> S.Scenario:
    return S.load_scenario(PAPER)


@pytest.fixture(scope="module")
def ctl(scn: S.Scenario) -> C.ReferenceController:
    return C.ReferenceController(scn)


@pytest.fixture(scope="module")
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


def _with(scn: S.Scenario, **sections: dict) -> S.Scenario:
    """A copy of the scenario with some fields of its sections replaced."""
    out = scn
    for name, fields in sections.items():
        out = dataclasses.replace(out, **{name: dataclasses.replace(getattr(out, name), **fields)})
    return out


def _random_states(rng: np.random.Generator, n: int, eps_range: tuple[float, float]) -> np.ndarray:
    """Broad random states: x away from 0 and -1, angles inside (-1.4, 1.4) rad."""
    X = np.empty((n, 12))
    X[:, 0] = rng.uniform(0.05, 0.6, n) * rng.choice([-1.0, 1.0], n)
    X[:, 1:3] = rng.uniform(-0.3, 0.3, (n, 2))
    X[:, 3:5] = rng.uniform(-1.4, 1.4, (n, 2))
    X[:, 5] = np.exp(rng.uniform(np.log(eps_range[0]), np.log(eps_range[1]), n))
    X[:, 6:11] = rng.uniform(-1.0, 1.0, (n, 5))
    X[:, 11] = X[:, 5] * rng.uniform(-3.0, 3.0, n)
    return X


def _path_states(ctl: C.ReferenceController, rng: np.random.Generator, n: int) -> np.ndarray:
    """States near the scenario's path: X0 plus small perturbations, and points between X0
    and Xr with perturbations (rates and eps' included)."""
    X0, Xr = ctl.X0, ctl.Xr
    scale = np.array([2e-4, 2e-4, 2e-4, 0.05, 0.05, 0.1 * X0[5],
                      0.05, 0.05, 0.05, 0.05, 0.05, 3.0 * X0[5]])
    n1 = n // 3
    A = X0 + scale * rng.normal(size=(n1, 12)) * rng.uniform(0.0, 1.0, (n1, 1))
    s = rng.uniform(0.0, 1.0, (n - n1, 1))
    Bs = X0 + s * (Xr - X0) + 0.3 * scale * rng.normal(size=(n - n1, 12))
    return np.vstack([A, Bs])


# --- the design model --------------------------------------------------------------------------


def test_x_l2(ctl: C.ReferenceController) -> None:
    xl2 = C.x_l2(ctl.nu)
    assert abs(model.collinear_accel(xl2, ctl.nu)) < 1e-14
    assert abs(xl2 - 0.16789) < 1e-3 * 0.16789, xl2  # Table 1 check value
    assert abs(xl2 - 0.1678327) < 1e-7, xl2
    assert ctl.Xr[0] == xl2 and ctl.X0[0] == pytest.approx(xl2 - 190e3 / ctl.l, rel=1e-15)


def test_sdc_factorization_reproduces_drift(ctl: C.ReferenceController,
                                            rng: np.random.Generator) -> None:
    """F(X) X = f(X) (docs/control.md §3, Eq. 33) to 1e-12 of the size of the terms of each row.

    Large eps values are included so that the eps^2 b gravity-gradient terms (~1e-15 at the
    paper's eps) are visible in the comparison."""
    for eps_range in ((1e-8, 1e-6), (1e-3, 0.1)):
        X = np.vstack([_random_states(rng, 400, eps_range), _path_states(ctl, rng, 100)])
        Fx = C.F(X, ctl.p)
        lhs = np.einsum("kij,kj->ki", Fx, X)
        rhs = C.f(X, ctl.p)
        size = np.einsum("kij,kj->ki", np.abs(Fx), np.abs(X)) + np.abs(rhs)
        rel = np.abs(lhs - rhs) / size
        assert np.max(rel) < 1e-12, (f"max rel error {np.max(rel):.3g} at row "
                                     f"{np.argmax(np.max(rel, axis=0))}")
    # the stacked and single-state evaluations agree, and the beta -> 0 limit is finite
    assert np.array_equal(C.F(X[3], ctl.p), Fx[3])
    Xb = ctl.X0.copy()
    Xb[4] = 0.0
    assert C.F(Xb, ctl.p)[10, 4] == -1.0


def _lagrangian(q: np.ndarray, qd: np.ndarray, nu: float, b: float) -> complex:
    """docs/model.md §2 (complex-safe: no abs)."""
    x, y, z, al, be, ep = q
    xd, yd, zd, ald, bed, epd = qd
    u1 = np.array([np.cos(be) * np.cos(al), np.cos(be) * np.sin(al), np.sin(be)])
    r1v = np.array([1.0 + x, y, z])
    r2v = np.array([x, y, z])
    r1 = np.sqrt(r1v @ r1v)
    r2 = np.sqrt(r2v @ r2v)
    c1, c2 = (r1v @ u1) / r1, (r2v @ u1) / r2
    P2 = lambda c: (3.0 * c * c - 1.0) / 2.0  # noqa: E731 - a one-line local formula
    T = (0.5 * (xd**2 + yd**2 + zd**2)
         + 0.5 * b * ep**2 * (bed**2 + (1.0 + ald) ** 2 * np.cos(be) ** 2) + 0.5 * b * epd**2
         + (x * yd - y * xd) + 0.5 * ((x + 1.0 - nu) ** 2 + y**2))
    V = -(1.0 - nu) / r1 - nu / r2 - b * ep**2 * ((1.0 - nu) * P2(c1) / r1**3 + nu * P2(c2) / r2**3)
    return T - V


def _momenta(q: np.ndarray, qd: np.ndarray, b: float) -> np.ndarray:
    """dL/dqd of docs/model.md §2 (read off T)."""
    x, y, z, al, be, ep = q
    xd, yd, zd, ald, bed, epd = qd
    return np.array([xd - y, yd + x, zd, b * ep**2 * (1.0 + ald) * np.cos(be) ** 2,
                     b * ep**2 * bed, b * epd])


def test_drift_from_lagrangian(ctl: C.ReferenceController, rng: np.random.Generator) -> None:
    """f(X) against the Euler-Lagrange equations of docs/model.md §2, differentiated by complex
    step (exact to rounding): qdd = (dp/dqd)^-1 (dL/dq - (dp/dq) qd)."""
    nu, b = ctl.nu, ctl.b
    h = 1e-30
    rels = []
    for X in _random_states(rng, 40, (1e-3, 0.1)):
        q, qd = X[:6], X[6:]
        dLdq = np.array([(_lagrangian(q + 1j * h * e, qd, nu, b)).imag / h for e in np.eye(6)])
        dpdq = np.column_stack([_momenta(q + 1j * h * e, qd, b).imag / h for e in np.eye(6)])
        dpdqd = np.column_stack([_momenta(q, qd + 1j * h * e, b).imag / h for e in np.eye(6)])
        qdd = np.linalg.solve(dpdqd, dLdq - dpdq @ qd)
        fx = C.f(X, ctl.p)[6:]
        rels.append(np.max(np.abs(qdd - fx) / (np.abs(fx) + 1.0)))
    worst = _worst(rels)
    assert worst < 1e-11, f"f(X) differs from the Euler-Lagrange equations by {worst:.3g}"


def _worst(values: list[float]) -> float:
    """The largest value, NaN if any is NaN (Python's max() drops a NaN unless it comes
    first; np.max keeps it, so a NaN fails the `<` check)."""
    return float(np.max(np.asarray(values, dtype=float)))


def test_worst_keeps_a_nan() -> None:
    nan = float("nan")
    assert max(0.0, nan) == 0.0  # the trap: Python's max dropped the NaN
    for vals in ([nan, 0.0, 1e-20], [0.0, nan, 1e-20], [1e-20, 0.0, nan]):
        assert math.isnan(_worst(vals)) and not _worst(vals) < 1e-11, vals
    assert _worst([1e-20, 3e-12, 0.0]) == 3e-12


def test_input_matrices(ctl: C.ReferenceController, rng: np.random.Generator) -> None:
    for X in _path_states(ctl, rng, 20):
        Bx = C.B(X, ctl.p)
        Bp = C.B_pinv(X, ctl.p)
        np.testing.assert_allclose(Bp, np.linalg.pinv(Bx), rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(Bp @ Bx, np.eye(6), rtol=0, atol=1e-14)
        Ld = X[5] * ctl.l
        assert Bx[9, 3] == pytest.approx(1.0 / (Ld**2 * math.cos(X[4]) ** 2), rel=1e-14)
        assert Bx[10, 4] == pytest.approx(1.0 / Ld**2, rel=1e-14)
        Bmx = C.Bm(X, ctl.p)
        assert Bmx.shape == (12, 18)
        np.testing.assert_array_equal(Bmx[:, 6:], np.diag([1.0] * 6 + [0.0] * 6))
        np.testing.assert_array_equal(Bmx[:, :6], Bx)


# --- the design (T0, Acl) and the online series ------------------------------------------------


def _independent_T0(ctl: C.ReferenceController) -> np.ndarray:
    """T0 by another route: scipy's unbalanced Schur solution (residual ~1e-7 here), refined
    by three Newton-Kleinman steps (each a Lyapunov solve with the current closed loop)."""
    d = ctl.d
    P = sla.solve_continuous_are(d.A0, d.Bm0, d.Q, d.R, balanced=False)
    G = d.Bm0 @ np.linalg.solve(d.R, d.Bm0.T)
    for _ in range(3):
        P = sla.solve_continuous_lyapunov((d.A0 - G @ P).T, -(d.Q + P @ G @ P))
        P = 0.5 * (P + P.T)
    return P


def test_riccati_and_closed_loop(ctl: C.ReferenceController) -> None:
    d = ctl.d
    res = C.care_residual(d.A0, d.G0, d.Q, d.T0)
    assert res < 1e-10, f"Riccati residual of T0 relative to ||Q||: {res:.3g}"
    assert np.allclose(d.T0, d.T0.T, rtol=0, atol=1e-12 * np.abs(d.T0).max())
    assert np.all(np.linalg.eigvalsh(d.T0) > 0.0), "T0 not positive definite"
    np.testing.assert_allclose(d.Acl, d.A0 - d.G0 @ d.T0, rtol=0, atol=0)
    re = np.linalg.eigvals(d.Acl).real
    assert np.all(re < 0.0), f"Acl not Hurwitz: max real part {re.max():.3g}"
    # an independent solve (no balancing, then Newton-Kleinman) gives the same T0
    T0b = _independent_T0(ctl)
    err = np.max(np.abs(T0b - d.T0) / np.abs(T0b).max(axis=0))
    assert err < 1e-9, f"two Riccati solutions differ by {err:.3g} (relative, per column)"
    # the design inputs
    assert np.array_equal(d.A0, C.F(ctl.X0, ctl.p)) and np.array_equal(d.Bm0, C.Bm(ctl.X0, ctl.p))
    np.testing.assert_allclose(d.Rinv, [1 / 200.0] * 6 + [1 / 4e4] * 12, rtol=1e-15)


def test_series_lyapunov_residuals(ctl: C.ReferenceController, rng: np.random.Generator) -> None:
    d = ctl.d
    for X in _path_states(ctl, rng, 12):
        tau = float(rng.uniform(0.0, 1.0))
        z1, z2 = ctl.zeta(tau)
        assert z1 == pytest.approx(1.0 - math.exp(-10.0 * tau), rel=1e-14, abs=1e-16)
        T1, T2 = ctl.series(tau, X)
        Ad = C.F(X, ctl.p) - d.A0
        Bd = C.Bm(X, ctl.p) - d.Bm0
        Ri = np.diag(d.Rinv)
        G1 = d.Bm0 @ Ri @ Bd.T + Bd @ Ri @ d.Bm0.T
        G2 = Bd @ Ri @ Bd.T
        T0 = d.T0
        C1 = z1 * (-T0 @ Ad - Ad.T @ T0 + T0 @ G1 @ T0)
        C2 = z2 * (-T1 @ Ad - Ad.T @ T1 + T1 @ d.G0 @ T1 + T1 @ G1 @ T0 + T0 @ G1 @ T1
                   + T0 @ G2 @ T0)
        r1 = C.lyapunov_residual(d.Acl, T1, C1)
        r2 = C.lyapunov_residual(d.Acl, T2, C2)
        assert r1 < 1e-14 and r2 < 1e-14, f"Lyapunov backward errors {r1:.3g}, {r2:.3g}"
        # scipy's convention (a X + X a^H = q): the transpose-convention solution is wrong
        wrong = sla.solve_continuous_lyapunov(d.Acl, C1)
        if np.linalg.norm(C1) > 0:
            assert C.lyapunov_residual(d.Acl, wrong, C1) > 1e-6


def test_tau0_is_lqr(scn: S.Scenario, ctl: C.ReferenceController, rng: np.random.Generator) -> None:
    """At tau = 0 with k_i = 1, zeta_i = 0: the theta-D command is the LQR law of (A0, Bm0),
    U = -R_u^-1 B(X)^T T0 (X - Xr), computed here from a separate Riccati solve."""
    assert ctl.k.tolist() == [1.0, 1.0]
    lqr = C.ReferenceController(scn, design="lqr")
    d = ctl.d
    T0 = _independent_T0(ctl)
    for X in _path_states(ctl, rng, 30):
        u_td = ctl.control(0.0, X)
        assert np.array_equal(u_td, lqr.control(0.0, X))
        u_ref = -(np.diag(d.Rinv[:6]) @ C.B(X, ctl.p).T @ T0 @ (X - ctl.Xr))
        np.testing.assert_allclose(u_td, u_ref, rtol=1e-9, atol=1e-9 * np.abs(u_ref).max())
        # and later the corrections act (the test can tell the designs apart)
        assert not np.allclose(ctl.control(1.0, X), lqr.control(1.0, X), rtol=1e-9, atol=0)


def test_series_approaches_sdre_third_order(ctl: C.ReferenceController,
                                            rng: np.random.Generator) -> None:
    """With zeta = 1, T0 + T1 + T2 is the Riccati solution of (F(X), Bm(X)) to O(d^3) as
    X -> X0 (T0 + T1 to O(d^2)): the errors fall by ~8 (~4) per halving of the distance."""
    X0, Xr = ctl.X0, ctl.Xr
    scale = np.array([1e-3, 1e-3, 1e-3, 0.1, 0.1, X0[5], 0.1, 0.1, 0.1, 0.1, 0.1, X0[5]])
    T0 = ctl.d.T0
    for direction in (Xr - X0, scale * rng.normal(size=12)):
        e3, e2 = [], []
        for h in (0.1, 0.05, 0.025):
            X = X0 + h * direction
            T1, T2 = ctl.series(math.inf, X)
            Ps = ctl.sdre_P(X)
            e3.append(np.linalg.norm(Ps - (T0 + T1 + T2)) / np.linalg.norm(T0))
            e2.append(np.linalg.norm(Ps - (T0 + T1)) / np.linalg.norm(T0))
        q3 = [e3[i] / e3[i + 1] for i in range(2)]
        q2 = [e2[i] / e2[i + 1] for i in range(2)]
        assert all(6.5 < r < 9.5 for r in q3), f"errors {e3}, ratios {q3} (expected ~8)"
        assert all(3.3 < r < 4.7 for r in q2), f"errors {e2}, ratios {q2} (expected ~4)"
    # the SDRE design applies that P
    sd = C.ReferenceController(ctl.scenario, design="sdre")
    X = X0 + 0.05 * (Xr - X0)
    M = -sd.d.Rinv * (C.Bm(X, ctl.p).T @ (sd.sdre_P(X) @ (X - Xr)))
    np.testing.assert_allclose(sd.control(3.0, X), M[:6], rtol=1e-12)
    res = C.care_residual(C.F(X, ctl.p), (C.Bm(X, ctl.p) * sd.d.Rinv) @ C.Bm(X, ctl.p).T,
                          sd.d.Q, sd.sdre_P(X))
    assert res < 1e-10, res


def test_feedforward_holds_the_target(scn: S.Scenario) -> None:
    """With the feed-forward at e = 0 the design model's acceleration vanishes
    (docs/control.md §7)."""
    ff = C.ReferenceController(_with(scn, control={"feedforward": True}))
    Xr = ff.Xr
    U = ff.control(2.0, Xr)
    acc = C.f(Xr, ff.p) + C.B(Xr, ff.p) @ U
    assert np.max(np.abs(acc[6:])) < 1e-15, acc
    # closed forms at the target (tether along X at L2, c1 = c2 = 1, P2 = 1, S2 = 6):
    # the tether's tidal stretch needs an attractive force, eps'' = eps (1 + 2 k) with
    # k = (1-nu)/(1+x)^3 + nu/x^3; the gravity gradient on C, eps^2 b Gx = -3 eps^2 b K4 with
    # K4 = (1-nu)/(1+x)^4 + nu/x^4, moves the equilibrium of C by a hair
    x, eps, nu, b = Xr[0], Xr[5], ff.nu, ff.b
    k3 = (1 - nu) / (1 + x) ** 3 + nu / x**3
    k4 = (1 - nu) / (1 + x) ** 4 + nu / x**4
    assert U[5] == pytest.approx(-eps * (1.0 + 2.0 * k3), rel=1e-13)
    assert U[0] == pytest.approx(3.0 * eps**2 * b * k4 - model.collinear_accel(x, nu),
                                 rel=0, abs=5e-16)  # rounding of O(1) terms
    np.testing.assert_array_equal(U[1:5], 0.0)


# --- physical commands, limits, charge law, validation -----------------------------------------


def test_physical_commands_and_charge_law(ctl: C.ReferenceController,
                                          rng: np.random.Generator) -> None:
    mw2 = 300.0 * 2.662e-6**2
    for X in _path_states(ctl, rng, 30):
        tau = float(rng.uniform(0, 5))
        cmd = ctl.step(tau, X)
        u = ctl.control(tau, X)
        np.testing.assert_array_equal(cmd.u, u)
        np.testing.assert_allclose(cmd.thrust_N, mw2 * 3.89e8 * u[:3], rtol=1e-14)
        np.testing.assert_allclose(cmd.torque_Nm, 0.25 * mw2 * u[3:5], rtol=1e-14)
        TL = 0.25 * mw2 * 3.89e8 * u[5]
        Ld, lam = X[5] * 3.89e8, 20.0
        # the charges really produce the commanded force (assumed Debye length), equal size
        q1, q2 = cmd.q_C
        assert abs(q1) == abs(q2) and q1 >= 0.0 and (q1 * q2 >= 0.0) == (TL >= 0.0)
        force = 8.99e9 * q1 * q2 / Ld**2 * math.exp(-Ld / lam) * (1.0 + Ld / lam)
        assert force == pytest.approx(TL, rel=1e-13)
        assert cmd.coulomb_N == pytest.approx(TL, rel=1e-13)
        assert cmd.flags == 0


def test_limits_and_flags(scn: S.Scenario, rng: np.random.Generator) -> None:
    tight = C.ReferenceController(_with(scn, limits={"thrust_N": 0.2, "torque_Nm": 1e-13,
                                                     "charge_C": 1e-5}))
    X = tight.X0.copy()
    cmd = tight.step(0.0, X)
    u = tight.control(0.0, X)
    assert cmd.flags == C.FLAG_LIMIT_THRUST | C.FLAG_LIMIT_TORQUE | C.FLAG_LIMIT_CHARGE
    assert np.all(np.abs(cmd.thrust_N) <= 0.2) and np.max(np.abs(cmd.thrust_N)) == 0.2
    np.testing.assert_array_equal(cmd.u, u)  # u is reported before the limits
    big = np.abs(tight.scale_thrust * u[:3]) > 0.2
    np.testing.assert_array_equal(cmd.thrust_N[big], 0.2 * np.sign(u[:3][big]))
    np.testing.assert_allclose(cmd.thrust_N[~big], tight.scale_thrust * u[:3][~big], rtol=1e-15)
    assert abs(cmd.q_C[0]) == 1e-5 and abs(cmd.q_C[1]) == 1e-5
    Ld, lam = X[5] * tight.l, 20.0
    TL = 8.99e9 * cmd.q_C[0] * cmd.q_C[1] / Ld**2 * math.exp(-Ld / lam) * (1 + Ld / lam)
    assert cmd.coulomb_N == pytest.approx(TL, rel=1e-14)
    assert np.sign(cmd.coulomb_N) == np.sign(u[5])


@pytest.mark.parametrize("index,value", [(0, float("nan")), (7, float("inf")), (5, 0.0),
                                         (5, -1e-7), (4, math.pi / 2), (0, 0.0)])
def test_invalid_state_gives_safe_command(ctl: C.ReferenceController, index: int,
                                          value: float) -> None:
    X = ctl.X0.copy()
    X[index] = value
    cmd = ctl.step(0.5, X)
    assert cmd.flags == C.FLAG_SAFE | C.FLAG_INPUT_ERROR
    assert not np.any(cmd.row()[:-1])


# --- diagnostics -------------------------------------------------------------------------------


def test_diagnostics_computed(ctl: C.ReferenceController) -> None:
    dg = C.diagnostics(ctl)
    assert dg["hurwitz"] and dg["care_residual"] < 1e-10
    assert dg["eig_fastest"].real < dg["eig_slowest"].real < 0
    assert all(math.isfinite(v) for v in (dg["tconst_fastest_s"], dg["tconst_slowest_s"]))
    for name, r in dg["ratios"].items():
        assert all(math.isfinite(v) for v in r.values()), name
    assert dg["ratios"]["X0"]["T1/T0"] == 0.0
    assert dg["transient"]["success"] and dg["transient"]["eps_rate_ratio"] > 0
    # the series' corrections grow with eps'/eps (docs/control.md §8)
    big = dg["ratios"]["transient peak eps'/eps, zeta=1"]
    assert big["T2/T0"] > big["T1/T0"] > dg["ratios"]["X0 with eps'/eps=1"]["T1/T0"]


# --- the C flight software against the reference ----------------------------------------------


def _build_dir() -> Path:
    b = Path(os.environ.get("CTF_BUILD", "build"))
    return b if b.is_absolute() else REPO / b


def _binaries() -> tuple[Path, Path]:
    bdir = _build_dir()
    gen, fsw = bdir / "bin" / "ctf-gen", bdir / "bin" / "ctf-fsw"
    missing = [str(p) for p in (gen, fsw) if not os.access(p, os.X_OK)]
    if missing:
        pytest.fail(f"C programs missing: {', '.join(missing)} (CTF_BUILD={bdir}); build them "
                    f"with `make BUILD={bdir.name} {bdir.name}/bin/ctf-gen "
                    f"{bdir.name}/bin/ctf-fsw`",
                    pytrace=False)
    return gen, fsw


def _scaled_err(c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """|c - p| / max(|p|, scale) per entry, scale = the column's largest |p| over the sample.

    An entry much smaller than its column's typical size is the difference of larger terms
    (P e with |P| ~ 1e6 and e -> 0 along the path), so its rounding error is set by the
    column's magnitude, not by its own; holding it to its own size would test rounding."""
    scale = np.max(np.abs(p), axis=0, keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    return np.abs(c - p) / np.maximum(np.abs(p), scale)


VARIANTS = {
    "paper": {},
    "feedforward": {"control": {"feedforward": True}},
    "lqr": {"control": {"design": "lqr"}},
    "tight_limits": {"limits": {"thrust_N": 0.5, "torque_Nm": 2e-12, "charge_C": 1.5e-4}},
    "sdc_target": {"control": {"sdc": "target", "feedforward": True}},
    # the default design (paper-tuned.json): Bryson weights, sdc target, feed-forward, limits
    "paper_tuned": {"_file": "paper-tuned.json"},
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_c_flight_software_matches_reference(variant: str, scn: S.Scenario,
                                             tmp_path: Path) -> None:
    gen, fsw = _binaries()
    v = dict(VARIANTS[variant])
    base = S.load_scenario(PAPER.parent / v.pop("_file")) if "_file" in v else scn
    s = _with(base, **v)
    scn_file = tmp_path / f"{variant}.json"
    scn_file.write_text(json.dumps(S.as_mapping(s), indent=1))
    table = tmp_path / "table.bin"
    r = subprocess.run([str(gen), "--scenario", str(scn_file), "--out", str(table)],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 0, f"ctf-gen failed ({r.returncode}): {r.stderr.strip()}"

    ref = C.ReferenceController(S.load_scenario(scn_file))
    rng = np.random.default_rng(7 + list(VARIANTS).index(variant))
    Xs = _path_states(ref, rng, N_C_SAMPLES)
    taus = rng.uniform(0.0, 5.0, N_C_SAMPLES)
    taus[:20] = 0.0  # the start (zeta = 0)
    # invalid inputs: each validation rule once
    bad = np.repeat(ref.X0[None, :], 6, axis=0)
    bad[0, 0], bad[1, 8], bad[2, 5], bad[3, 5], bad[4, 4], bad[5, 0] = (
        np.nan, np.inf, 0.0, -1e-7, math.pi / 2, 0.0)
    Xs = np.vstack([Xs, bad])
    taus = np.concatenate([taus, np.full(6, 0.5)])
    text = "".join(" ".join(f"{v:.17g}" for v in [t, *x]) + "\n" for t, x in zip(taus, Xs))
    r = subprocess.run([str(fsw), "eval", "--table", str(table), "--independent"], input=text,
                       capture_output=True, text=True, timeout=120, cwd=REPO)
    assert r.returncode == 0, f"ctf-fsw eval failed ({r.returncode}): {r.stderr.strip()}"
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert len(lines) == len(taus), f"{len(lines)} output lines for {len(taus)} inputs"
    out_c = np.array([[float(v) for v in ln.split()] for ln in lines])
    assert out_c.shape == (len(taus), C.NOUT + 2), out_c.shape  # then mode and reason

    out_p = ref.eval_rows(taus, Xs)
    names = ["u1", "u2", "u3", "u4", "u5", "u6", "TX", "TY", "TZ", "Talpha", "Tbeta", "TL",
             "q1", "q2"]
    fl_c, fl_p = out_c[:, 14].astype(int), out_p[:, 14].astype(int)
    wrong = np.nonzero(fl_c != fl_p)[0]
    assert wrong.size == 0, (f"flags differ in {wrong.size} rows, first row {wrong[0]}: "
                             f"C {fl_c[wrong[0]]} vs reference {fl_p[wrong[0]]}")
    ok = (fl_p & C.FLAG_INPUT_ERROR) == 0
    assert np.all(out_c[~ok, :14] == 0.0), "safe command is not all zero"
    # each line on its own (--independent): a rejected state is SAFE with its reason (the
    # non-finite rows before the domain rows), an accepted one NOMINAL with reason 0
    mode_c, reason_c = out_c[:, 15].astype(int), out_c[:, 16].astype(int)
    assert np.all(mode_c[ok] == codes.MODE_NOMINAL) and np.all(reason_c[ok] == 0)
    assert np.all(mode_c[~ok] == codes.MODE_SAFE)
    names_c = [codes.status_name(r) for r in reason_c[-6:]]
    assert names_c == ["E_INPUT_NONFINITE", "E_INPUT_NONFINITE"] + ["E_INPUT_DOMAIN"] * 4, names_c
    err = _scaled_err(out_c[ok, :14], out_p[ok, :14])
    worst = np.max(err, axis=0)
    bad_cols = [f"{names[j]}: {worst[j]:.3g} (row {int(np.argmax(err[:, j]))})"
                for j in range(14) if worst[j] > C_RTOL]
    assert not bad_cols, "C vs reference beyond 1e-8: " + ", ".join(bad_cols)
    if variant == "tight_limits":  # the limiter paths were exercised
        assert np.any(fl_p & C.FLAG_LIMIT_THRUST) and np.any(fl_p & C.FLAG_LIMIT_TORQUE)
        assert np.any(fl_p & C.FLAG_LIMIT_CHARGE) and np.any(fl_p[ok] == 0)
