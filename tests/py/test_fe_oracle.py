"""F_e about the target against an independent construction (docs/control.md, "F_e: the
integrated-Jacobian oracle").

The flight software's F_e (fsw/core/ctf_sdc.c `ctf_sdc_Fe`) and the reference's
`ctfsil.control.sdc_target_matrix` are the same rule (divided differences along a path that
sets one component at a time), so their agreement checks the transliteration only. The
oracle `ctfsil.sdc_oracle.fe_integrated` is int_0^1 J(Xr + s (X - Xr)) ds with J by complex
step and Gauss-Legendre quadrature: a different matrix, so what is compared is what every
valid factorization must share.

- J (complex step of the controller's drift) against a central difference of the plant
  oracle ctfsil.model.deriv, and the quadrature's convergence in the number of nodes;
- the identity f(X) - f(Xr) = F_e(X)(X - Xr) with f from the plant oracle, for both
  constructions, relative to the rows' term scale;
- F_e(Xr) = J(Xr) for both, and J(Xr) against its closed form at L2 (every entry: the CRTBP
  linearization 1 + 2s, 1 - s, -s, +-2 (Szebehely), the libration and length stiffnesses
  -3s, -1 - 3s, 1 + 2s, and the b eps^2 gravity-gradient entries);
- the closed loop of paper-tuned.json over its first day with the integrated F_e in the
  reference controller against the path-wise one and against the C flight software
  (ctf-batch): the same claim verdicts, and metrics and states within a tolerance derived
  from the two controllers' command difference at the same states.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ctfsil import batch, control, design, model, report
from ctfsil import sdc_oracle as oracle
from ctfsil.closedloop import run_closed_loop
from ctfsil.scenario import load_scenario
from test_controller_reference import _path_states

REPO = Path(__file__).resolve().parents[2]
TUNED = REPO / "harness" / "scenarios" / "paper-tuned.json"


@pytest.fixture(scope="module")
def tuned():
    return load_scenario(TUNED)


@pytest.fixture(scope="module")
def ctl(tuned) -> control.ReferenceController:
    return control.ReferenceController(tuned)


@pytest.fixture(scope="module")
def ctl_int(tuned) -> control.ReferenceController:
    return control.ReferenceController(tuned, fe=oracle.fe_integrated)


@pytest.fixture(scope="module")
def plant(tuned) -> model.PlantParams:
    return model.PlantParams.from_scenario(tuned)


def _near_path_states(ctl: control.ReferenceController, rng: np.random.Generator,
                      n: int) -> np.ndarray:
    """States near the closed loop's path: X0 perturbed, points between X0 and Xr perturbed,
    and (one in four) states with some offsets X_j - Xr_j exactly zero or below the path-wise
    rule's step h_j, where that rule switches to central differences."""
    X = _path_states(ctl, rng, n)
    Xr = ctl.Xr
    h = control.fe_steps(Xr)
    for k in range(0, n, 4):
        cols = rng.choice(12, size=3, replace=False)
        X[k, cols[0]] = Xr[cols[0]]
        X[k, cols[1:]] = Xr[cols[1:]] + h[cols[1:]] * rng.uniform(-1.0, 1.0, 2)
    return X


def _wide_states(ctl: control.ReferenceController, rng: np.random.Generator,
                 n: int) -> np.ndarray:
    """States farther out: angles to 0.5 rad, eps from half to twice the target's, rates to
    1 and eps' to 5 eps (x stays on L2's side of the Moon, so the segment to Xr is valid)."""
    Xr = ctl.Xr
    X = np.tile(Xr, (n, 1))
    X[:, 0:3] += rng.uniform(-2e-3, 2e-3, (n, 3))
    X[:, 3:5] = rng.uniform(-0.5, 0.5, (n, 2))
    X[:, 5] = Xr[5] * np.exp(rng.uniform(math.log(0.5), math.log(2.0), n))
    X[:, 6:9] = rng.uniform(-2e-3, 2e-3, (n, 3))
    X[:, 9:11] = rng.uniform(-1.0, 1.0, (n, 2))
    X[:, 11] = X[:, 5] * rng.uniform(-5.0, 5.0, n)
    return X


def _identity_residual(Fe: np.ndarray, X: np.ndarray, Xr: np.ndarray,
                       plant: model.PlantParams) -> np.ndarray:
    """|F_e(X)(X - Xr) - (f(X) - f(Xr))| per row over the rows' term scale at X and Xr, f
    from the plant oracle without SRP and inputs. Fe: (N, 12, 12), X: (N, 12) -> (N, 12)."""
    fx, sx = model.deriv_and_scale(plant, 0.0, X, srp=False)
    fr, sr = model.deriv_and_scale(plant, 0.0, Xr, srp=False)
    lhs = np.einsum("kij,kj->ki", Fe, X - Xr)
    return np.abs(lhs - (fx - fr)) / np.maximum(sx + sr, np.finfo(float).tiny)


def _path_fe(X: np.ndarray, Xr: np.ndarray, p) -> np.ndarray:
    return np.array([control.sdc_target_matrix(x, Xr, p) for x in X])


# --- J and the quadrature ------------------------------------------------------------------


def test_complex_step_jacobian_against_plant_central_difference(ctl, plant):
    """J of the controller's drift by complex step equals a central difference of the plant
    oracle (other code: model.deriv). Step h_j = 1e-5 of the component's scale: truncation
    (h/scale)^2 ~ 1e-10, rounding 1e-16/1e-5 ~ 1e-11 of the column's scale; 1e-8 then fails
    on any dropped dependency (a lost imaginary part is a zero column)."""
    rng = np.random.default_rng(11)
    X = np.vstack([_near_path_states(ctl, rng, 60), _wide_states(ctl, rng, 40)])
    J = oracle.drift_jacobian(X, ctl.p)
    scale = np.array([0.2, 0.2, 0.2, 1.0, 1.0, ctl.Xr[5], 1.0, 1.0, 1.0, 1.0, 1.0, ctl.Xr[5]])
    worst = 0.0
    for j in range(12):
        h = 1e-5 * scale[j]
        Xp, Xm = X.copy(), X.copy()
        Xp[:, j] += h
        Xm[:, j] -= h
        fp, sp = model.deriv_and_scale(plant, 0.0, Xp, srp=False)
        fm, _ = model.deriv_and_scale(plant, 0.0, Xm, srp=False)
        Jcd = (fp - fm) / (2.0 * h)
        # a column's entries are compared at the size of the row's terms per unit of X_j
        err = np.abs(J[:, :, j] - Jcd) / np.maximum(np.abs(Jcd) + sp / scale[j],
                                                    np.finfo(float).tiny)
        assert np.all(np.isfinite(err)), j
        worst = max(worst, float(np.max(err)))
    assert worst < 1e-8, worst
    # the kinematic rows are exactly [0, I]
    assert np.array_equal(J[:, :6, :], np.broadcast_to(np.eye(12)[6:], (len(X), 6, 12)))


def test_quadrature_converges(ctl):
    """Doubling the Gauss-Legendre nodes from the default changes F_e by less than 1e-13 of
    its norm (near the path and farther out); the default is past the exponential phase."""
    rng = np.random.default_rng(12)
    X = np.vstack([_near_path_states(ctl, rng, 50), _wide_states(ctl, rng, 50), ctl.X0])
    n = oracle.FE_NODES
    A = oracle.fe_integrated(X, ctl.Xr, ctl.p, nodes=n)
    B = oracle.fe_integrated(X, ctl.Xr, ctl.p, nodes=2 * n)
    rel = np.linalg.norm(A - B, axis=(1, 2)) / np.linalg.norm(B, axis=(1, 2))
    assert np.max(rel) < 1e-13, np.max(rel)
    # and the rule is really converging, not flat: 2 nodes are far off at X0
    C2 = oracle.fe_integrated(ctl.X0, ctl.Xr, ctl.p, nodes=2)
    assert np.linalg.norm(C2 - B[-1]) > 1e-6 * np.linalg.norm(B[-1])
    # a stack equals the single-state evaluations
    np.testing.assert_array_equal(oracle.fe_integrated(X[7], ctl.Xr, ctl.p), A[7])


# --- the identity and the Jacobian at the target ----------------------------------------------


def test_identity_both_constructions(ctl, plant):
    """f(X) - f(Xr) = F_e(X)(X - Xr) on 600 states (f from the plant oracle).

    Integrated: exact by the fundamental theorem of calculus, so rounding only (1e-13 of the
    row's term scale). Path-wise (the C rule): exact telescoping, except that a column whose
    offset is below h_j is a central difference of step h_j, whose truncation is
    (h_j / scale_j)^2 ~ 1e-8 (angles: h = 1e-4 rad) of that column's terms; with z = 0 in X
    and Xr the z'' row has only its gravity-gradient terms (1e-18), which then are all of
    its scale, so 1e-8 of the scale is the bound (measured 2.3e-9 there)."""
    rng = np.random.default_rng(13)
    X = np.vstack([_near_path_states(ctl, rng, 400), _wide_states(ctl, rng, 200)])
    r_int = _identity_residual(oracle.fe_integrated(X, ctl.Xr, ctl.p), X, ctl.Xr, plant)
    r_path = _identity_residual(_path_fe(X, ctl.Xr, ctl.p), X, ctl.Xr, plant)
    where = lambda r: np.unravel_index(np.argmax(r), r.shape)  # noqa: E731 - (state, row)
    assert np.max(r_int) < 1e-13, (np.max(r_int), where(r_int))
    assert np.max(r_path) < 1e-8, (np.max(r_path), where(r_path))
    # the two are different matrices (else the oracle would be the rule again) ...
    Fi = oracle.fe_integrated(ctl.X0, ctl.Xr, ctl.p)
    Fp = control.sdc_target_matrix(ctl.X0, ctl.Xr, ctl.p)
    assert np.linalg.norm(Fi - Fp) > 0.05 * np.linalg.norm(Fi)
    # ... with the same product along X0 - Xr
    e = ctl.X0 - ctl.Xr
    np.testing.assert_allclose(Fi @ e, Fp @ e, rtol=1e-12, atol=1e-15)


def _jacobian_at_l2(ctl: control.ReferenceController) -> np.ndarray:
    """J(Xr) in closed form: C at L2 (x = x_L2 > 0, y = z = 0), tether along X (alpha =
    beta = 0), at rest. With r1 = 1 + x, r2 = x, mu1 = 1 - nu, mu2 = nu,
    s = sum mu_i / r_i^3, k4 = sum mu_i / r_i^4, k5 = sum mu_i / r_i^5, g = b eps^2
    (docs/model.md §3, differentiated by hand):
    x'': 1 + 2s + 12 g k5 (x), -6 b eps k4 (eps), 2 (y');   y'': 1 - s - 6 g k5 (y),
    3 g k4 (alpha), -2 (x');   z'': -s - 6 g k5 (z), 3 g k4 (beta);
    alpha'': 3 k4 (y), -3s (alpha), -2/eps (eps');   beta'': 3 k4 (z), -1 - 3s (beta);
    eps'': -6 eps k4 (x), 1 + 2s (eps), 2 eps (alpha'). Every other entry of rows 6..11 is 0."""
    x, eps, nu, b = ctl.x_L2, ctl.Xr[5], ctl.nu, ctl.b
    r = np.array([1.0 + x, x])
    mu = np.array([1.0 - nu, nu])
    s, k4, k5 = (float(np.sum(mu / r**k)) for k in (3, 4, 5))
    g = b * eps * eps
    J = np.zeros((12, 12))
    J[np.arange(6), np.arange(6) + 6] = 1.0
    J[6, 0], J[6, 5], J[6, 7] = 1.0 + 2.0 * s + 12.0 * g * k5, -6.0 * b * eps * k4, 2.0
    J[7, 1], J[7, 3], J[7, 6] = 1.0 - s - 6.0 * g * k5, 3.0 * g * k4, -2.0
    J[8, 2], J[8, 4] = -s - 6.0 * g * k5, 3.0 * g * k4
    J[9, 1], J[9, 3], J[9, 11] = 3.0 * k4, -3.0 * s, -2.0 / eps
    J[10, 2], J[10, 4] = 3.0 * k4, -1.0 - 3.0 * s
    J[11, 0], J[11, 5], J[11, 9] = -6.0 * eps * k4, 1.0 + 2.0 * s, 2.0 * eps
    return J


def test_fe_at_target_is_the_jacobian_closed_forms(ctl):
    """At X = Xr both constructions are J(Xr), and J(Xr) is its closed form at L2 entry by
    entry (the 1e-12..1e-15 gravity-gradient entries included, each to its own size).
    Complex step and quadrature: rounding (1e-13 relative). Path-wise: central differences
    of step h_j (1e-6, 1e-4 rad, 1 % of eps), truncation (h_j / scale)^2 <= 1e-8 relative."""
    Jc = _jacobian_at_l2(ctl)
    Xr = ctl.Xr
    J = oracle.drift_jacobian(Xr, ctl.p)
    Fi = oracle.fe_integrated(Xr, Xr, ctl.p)
    Fp = control.sdc_target_matrix(Xr, Xr, ctl.p)
    nz = Jc != 0.0
    for name, A, rtol in (("J", J, 1e-13), ("integrated", Fi, 1e-13), ("path", Fp, 1e-8)):
        rel = np.abs(A[nz] - Jc[nz]) / np.abs(Jc[nz])
        assert np.max(rel) < rtol, (name, np.max(rel), np.argwhere(nz)[np.argmax(rel)])
        # the zero entries: zero to rounding of their row (CRTBP terms ~1, 1/eps ~ 1e7)
        row = np.max(np.abs(Jc), axis=1, keepdims=True)
        off = np.abs(A - Jc)[~nz] / np.broadcast_to(row, Jc.shape)[~nz]
        assert np.max(off) < rtol, (name, np.max(off), np.argwhere(~nz)[np.argmax(off)])
    np.testing.assert_allclose(Fi, J, rtol=1e-15, atol=0.0)


def test_controller_option(tuned, ctl, ctl_int):
    """fe="path" is the default and unchanged; an fe function (the integrated oracle) is used
    for A0 and online, and is refused where it means nothing (sdc "moon") or is misspelt."""
    assert ctl.fe == "path"
    X = ctl.X0 + 1e-3 * np.r_[np.zeros(3), 1.0, -1.0, 0.0, np.zeros(6)]
    np.testing.assert_array_equal(ctl.design_matrix(X), control.sdc_target_matrix(X, ctl.Xr, ctl.p))
    np.testing.assert_array_equal(ctl.d.A0, control.sdc_target_matrix(ctl.X0, ctl.Xr, ctl.p))
    np.testing.assert_array_equal(ctl_int.design_matrix(X), oracle.fe_integrated(X, ctl.Xr, ctl.p))
    np.testing.assert_array_equal(ctl_int.d.A0, oracle.fe_integrated(ctl.X0, ctl.Xr, ctl.p))
    assert ctl_int.d.care_residual < 1e-12
    assert np.max(np.linalg.eigvals(ctl_int.d.Acl).real) < -1.0
    with pytest.raises(ValueError, match="fe"):
        control.ReferenceController(tuned, fe="pathwise")
    moon = dataclasses.replace(tuned, control=dataclasses.replace(tuned.control, sdc="moon"))
    with pytest.raises(ValueError, match="target"):
        control.ReferenceController(moon, fe=oracle.fe_integrated)


# --- the closed loop at the claims level -----------------------------------------------------

STEPS = 8640  # the first simulated day (10-s periods): both claims evaluable in it are covered
KAPPA = 3.0  # closed-loop gain of the command difference into the states (derivation below)
RHO_EVERY = 8  # the command difference is sampled every 8th step


@pytest.fixture(scope="module")
def loops(tuned, ctl, ctl_int, tmp_path_factory):
    """The reference closed loop with each construction, the C flight software's (ctf-batch,
    the lockstep SIL loop in one process) over the same steps, and rho: the largest command
    difference of the two reference controllers at the same states (the path-wise run's),
    per channel relative to the channel's largest command, maximised over the channels."""
    path = run_closed_loop(tuned, steps=STEPS, controller=ctl)
    integ = run_closed_loop(tuned, steps=STEPS, controller=ctl_int)
    hp = tmp_path_factory.mktemp("fe_oracle") / "c.hist"
    r = batch.run(TUNED, history=hp, steps=STEPS)
    assert r["returncode"] == 0 and r["exit"] == "ok", r
    c_run = batch.HistoryLog(batch.read_history(hp))
    ks = np.arange(0, STEPS, RHO_EVERY)
    u_path = path.command["u"][ks]
    u_int = np.array([ctl_int.control(float(path.tau[k]), path.X[k]) for k in ks])
    rho = float(np.max(np.max(np.abs(u_int - u_path), axis=0)
                       / np.max(np.abs(u_path), axis=0)))
    return path, integ, c_run, rho


def _claims(run, tuned) -> tuple[dict, dict]:
    h = report.histories(run, tuned)
    bound = design.thrust_lower_bound(tuned).per_axis_N
    return ({c.key: c.verdict for c in report.evaluate_claims(h, thrust_bound_N=bound)},
            report.metrics(h))


def test_closed_loop_integrated_fe_same_claims(loops, tuned, ctl):
    """The closed loop of the default design with the oracle F_e gives the verdicts, metrics
    and states of the path-wise F_e (and of C).

    Tolerance. Both are factorizations of the same f(X) - f(Xr) and equal J(Xr) at the
    target, so F_e,int(X) - F_e,path(X) = O(|e|) and the two controllers' commands at the
    same state differ by O(|e| |e0|): rho (the `loops` fixture) measures that difference
    directly, both controllers at the same (the path-wise run's) states, per channel
    relative to the channel's largest command; it does not use the difference of the runs.
    A relative command change rho moves a trajectory whose excursion from the target is the
    controlled one by about rho of that excursion, grown at most by the unstable L2 mode
    over the window (exp(lambda T) = 1.64 for lambda = 2.16 and one day) and passed between
    the channels (the angle rates drive eps'' through eps (1 + alpha')^2 cos^2 beta):
    KAPPA = 3 covers these (measured: 1.16 rho at most, on alpha'). States:
    |X_int - X_path| <= KAPPA rho * excursion, per component. C and
    the path-wise reference agree to 1e-6 (tests/py/test_design.py), added to the bound
    against C. Metrics: a peak of commands moves by at most KAPPA rho of itself; a settling
    time moves by at most the bound on its error signal divided by that signal's rate of
    decay at the crossing, plus one control period."""
    path, integ, c_run, rho = loops
    assert path.status == integ.status == "ok" and path.steps == integ.steps == STEPS
    assert 1e-5 < rho < 1e-2, rho  # second order: small, but the constructions do differ
    exc = np.max(np.abs(path.X - ctl.Xr), axis=0)
    tol = KAPPA * rho * exc
    dX = np.max(np.abs(integ.X - path.X), axis=0)
    assert np.all(dX <= tol), {model.ROW_NAMES[i]: (dX[i], tol[i]) for i in range(12)
                               if dX[i] > tol[i]}
    Xc = c_run.truth["x"]
    assert len(Xc) == STEPS
    dXc = np.max(np.abs(integ.X[:STEPS] - Xc), axis=0)
    assert np.all(dXc <= tol + 1e-6 * exc), {model.ROW_NAMES[i]: (dXc[i], tol[i])
                                             for i in range(12) if dXc[i] > tol[i] + 1e-6 * exc[i]}

    v_path, m_path = _claims(path, tuned)
    v_int, m_int = _claims(integ, tuned)
    v_c, _ = _claims(c_run, tuned)
    assert v_int == v_path == v_c, (v_int, v_path, v_c)
    # the claims this window can evaluate are evaluated
    # (the peak charge is the 3 uC limit, outside "about 2.3 uC": docs/claims.md §7)
    assert v_path["thrust_max"] == "not physically possible"
    assert v_path["charge"] == "NOT reproduced"

    for k in ("thrust_peak_mN", "charge_peak_uC"):
        assert abs(m_int[k] - m_path[k]) <= KAPPA * rho * m_path[k], (k, m_int[k], m_path[k])
    h = report.histories(path, tuned)
    t, period_d = h["t_days"], tuned.control.period_s / 86400.0
    signals = {"settle_angles_days": (np.maximum(np.abs(h["alpha"]), np.abs(h["beta"])),
                                      max(tol[3], tol[4])),
               "settle_length_days": (np.abs(h["Ld_m"] - tuned.target.Ld_m), tol[5] * tuned.l_m)}
    for k, (err, bound) in signals.items():
        assert math.isfinite(m_path[k]) and math.isfinite(m_int[k]), (k, m_path[k], m_int[k])
        i = int(np.searchsorted(t, m_path[k]))
        w = slice(max(i - 30, 0), min(i + 30, len(t) - 1))
        rate = abs(err[w.stop] - err[w.start]) / (t[w.stop] - t[w.start])
        assert abs(m_int[k] - m_path[k]) <= bound / rate + period_d, (k, m_int[k], m_path[k])
    # every other metric is not evaluable in one day, for both
    for k in m_path:
        if k not in signals and k not in ("thrust_peak_mN", "charge_peak_uC", "t_end_days"):
            assert math.isnan(m_path[k]) and math.isnan(m_int[k]), (k, m_path[k], m_int[k])
