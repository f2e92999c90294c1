"""The plant: the Python reference model (docs/model.md §1-§5) and the C program against it.

Reference-only tests check the oracle itself by independent routes (the collinear point by
the classical quintic, the closed-form EOMs against Euler-Lagrange equations formed by exact
automatic differentiation of the Lagrangian, the kinetic energy against the satellites'
kinematics, the truncated potential against two point masses in 50-digit arithmetic, a
conservation law). The comparison tests run `ctf-sim deriv` and `ctf-sim propagate` (contract
in the docstrings) and compare with the reference.
"""

from __future__ import annotations

from decimal import Decimal, getcontext
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from ctfsil import model
from ctfsil.model import PlantParams
from ctfsil.scenario import load_scenario

SEED = 20140601
N_STATES = 1000
TERM_NAMES: tuple[tuple[str, ...], ...] = (
    ("2y'", "1-nu+x", "-(1-nu)(1+x)/r1^3", "-nu x/r2^3", "eps^2 b Gx", "U1", "d7"),
    ("-2x'", "y", "-(1-nu)y/r1^3", "-nu y/r2^3", "eps^2 b Gy", "U2", "d8"),
    ("-(1-nu)z/r1^3", "-nu z/r2^3", "eps^2 b Gz", "U3", "d9"),
    ("2(1+a')b' tan b", "-(2eps'/eps)(1+a')", "3/cb (1-nu)(r1.u1)(r1.u2)/r1^5",
     "3/cb nu(r2.u1)(r2.u2)/r2^5", "U4/(eps^2 l^2 cb^2)", "d10"),
    ("-(2eps'/eps)b'", "-(1+a')^2 sb cb", "3(1-nu)(r1.u1)(r1.u3)/r1^5",
     "3nu(r2.u1)(r2.u3)/r2^5", "U5/(eps^2 l^2)", "d11"),
    ("eps b'^2", "eps(1+a')^2 cb^2", "2eps(1-nu)P2(c1)/r1^3", "2eps nu P2(c2)/r2^3",
     "U6", "d12"),
)
# A modified scenario that exercises what the paper's does not: unequal masses (b != 1/4,
# the m2/m, m1/m weights of SRP), other SRP angles, a Debye length different from the flight
# software's (the plant must use its own, debye_m), another omega_B.
UNEQUAL: dict[str, Any] = {
    "m1": 120.0, "m2": 180.0, "debye_m": 13.0, "omega_B": 2.5e-7, "Cr": 1.1,
    "srp": {"enabled": True, "A1": 0.7, "A2": 2.9, "cone_deg": 25.0, "clock_deg": -40.0},
}
# Initial rates for the 2-day free propagation (see test_propagate_matches_reference).
FREE_RATES = [9.657e-5, -9.657e-5, 0.0, 0.1, -0.1, 0.0]


def _merge(d: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    for k, v in patch.items():
        if isinstance(v, dict):
            _merge(d[k], v)
        else:
            d[k] = v
    return d


def _signed_logu(rng: np.random.Generator, lo: float, hi: float, shape: Any,
                 p_zero: float = 0.0) -> np.ndarray:
    """Random sign times 10^U(lo, hi); a fraction p_zero of exact zeros."""
    v = rng.choice([-1.0, 1.0], size=shape) * 10.0 ** rng.uniform(lo, hi, size=shape)
    if p_zero > 0:
        v[rng.uniform(size=shape) < p_zero] = 0.0
    return v


def random_inputs(p: PlantParams, rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """n random (tau, X, thrust, torque, charges) near L2.

    |x - x_L2|, |y|, |z| < 0.01; |alpha|, |beta| < 1.2; Ld 5..50 m; x'..beta' up to 1e-2
    and eps' up to 1e-2 in magnitude, log-uniform so that every additive term dominates its
    row in some states (eps'/eps from ~1e-5 to ~1e5); thrust up to 1e-2 N, torques up to
    1e-4 N m, charges up to 1e-5 C, log-uniform down to 1e-6 N, 1e-12 N m, 1e-10 C, and a
    quarter of them exactly zero (then the gravity terms dominate).
    """
    X = np.empty((n, 12))
    X[:, 0] = p.x_l2 + rng.uniform(-0.01, 0.01, n)
    X[:, 1:3] = rng.uniform(-0.01, 0.01, (n, 2))
    X[:, 3:5] = rng.uniform(-1.2, 1.2, (n, 2))
    X[:, 5] = rng.uniform(5.0, 50.0, n) / p.l
    X[:, 6:11] = _signed_logu(rng, -6, -2, (n, 5))
    X[:, 11] = _signed_logu(rng, -12, -2, n)
    thrust = _signed_logu(rng, -6, -2, (n, 3), 0.25)
    torque = _signed_logu(rng, -12, -4, (n, 2), 0.25)
    charge = _signed_logu(rng, -10, -5, (n, 2), 0.25)
    tau = rng.uniform(0.0, 20.0, n)
    return tau, X, thrust, torque, charge


def _params(path: Path) -> PlantParams:
    return PlantParams.from_scenario(load_scenario(path))


@pytest.fixture
def unequal_scenario(scenario_dict: dict[str, Any], write_scenario: Callable[..., Path]) -> Path:
    return write_scenario(_merge(scenario_dict, UNEQUAL), "unequal.json")


# --- the reference on its own ------------------------------------------------------------------


def test_x_l2_reference() -> None:
    """x_L2 for the Earth-Moon nu: 0.1678327 +- 1e-6, the Table 1 check value 0.16789 to 1e-3,
    and the root of the classical quintic for the L2 distance gamma from the small primary,
    gamma^5 + (3-nu) gamma^4 + (3-2nu) gamma^3 - nu gamma^2 - 2nu gamma - nu = 0."""
    nu = 0.012150585
    x = model.x_l2(nu)
    assert abs(x - 0.1678327) <= 1e-6
    assert abs(x / 0.16789 - 1.0) <= 1e-3
    assert abs(model.collinear_accel(x, nu)) <= 1e-14
    roots = np.roots([1.0, 3.0 - nu, 3.0 - 2.0 * nu, -nu, -2.0 * nu, -nu])
    gamma = [r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0]
    assert len(gamma) == 1
    assert abs(gamma[0] - x) <= 1e-12
    # the equilibrium really is one: zero acceleration of a point at rest there
    X = np.zeros(12)
    X[0] = x
    X[5] = 35.0 / 3.89e8
    p = PlantParams(nu=nu, l=3.89e8, omega=2.662e-6, omega_B=1.991e-7, m1=150.0, m2=150.0)
    assert np.max(np.abs(model.deriv(p, 0.0, X, srp=False)[6:9])) <= 1e-13


@pytest.mark.parametrize("case", ["paper", "unequal"])
@pytest.mark.parametrize("srp", [True, False], ids=["srp", "no-srp"])
def test_closed_form_equals_lagrangian(case: str, srp: bool, paper_scenario: Path,
                                       request: pytest.FixtureRequest) -> None:
    """docs/model.md §3 (closed form, Eqs. 18-23) = Euler-Lagrange equations of the §2
    Lagrangian with generalised forces by virtual work (§4, §5 and the U definitions;
    Eqs. 25, 31-32), at random states.

    The Lagrangian route shares no algebra with the closed form: exact AD of L, the mass
    matrix d2L/dq'^2 solved for q'', and the thrust, torques, Coulomb and SRP forces projected
    on the Jacobians of the satellite positions. It is exact to rounding, but its alpha and
    beta rows divide by b eps^2 cos^2 beta ~ 1e-15 quantities built from sums of virtual-work
    terms whose mathematically-zero parts (the Coulomb force along u1 projected on du1/dalpha)
    carry a rounding of ~1e-16 |T_L| Ld; measured worst case ~3e-13 of the largest term of
    the row, so the tolerance is 1e-11 of it (the C comparison below uses 1e-12 against the
    closed form, which has no such amplification).
    """
    path = paper_scenario if case == "paper" else request.getfixturevalue("unequal_scenario")
    p = _params(path)
    rng = np.random.default_rng(SEED + 1)
    tau, X, thrust, torque, charge = random_inputs(p, rng, N_STATES)
    dX, scale = model.deriv_and_scale(p, tau, X, thrust, torque, charge, srp)
    dL = model.deriv_lagrange(p, tau, X, thrust, torque, charge, srp)
    err = np.abs(dX - dL) / np.where(scale > 0, scale, 1.0)
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= 1e-11, (
        f"row {model.ROW_NAMES[worst[1]]}'' at state {worst[0]}: closed form {dX[worst]!r}, "
        f"Lagrangian {dL[worst]!r}, |diff|/max term = {err.max():.3g}")


def test_gravity_gradient_force_is_minus_grad_of_potential() -> None:
    """Gk of docs/model.md §3 = d/dr_k of the quadrupole part of V divided by -b eps^2, by exact
    AD of the potential (relative to |G|, tolerance 1e-13). The C comparison cannot see this
    term (it is ~1e-13 of the x'' row), so it is checked here."""
    p = PlantParams(nu=0.012150585, l=3.89e8, omega=2.662e-6, omega_B=1.991e-7,
                    m1=120.0, m2=180.0)
    rng = np.random.default_rng(SEED + 2)
    _, X, *_ = random_inputs(p, rng, 200)
    jets = model.Jet.variables(X[:, :6])
    Vgg = model.gravity_gradient_potential(p, jets)  # = -b eps^2 W, and G = grad_r W
    G_ad = Vgg.g[:, :3] / (-p.b * X[:, 5:6] ** 2)
    G = model.gravity_gradient_force(p, X)
    err = np.max(np.abs(G_ad - G), axis=1) / np.max(np.abs(G), axis=1)
    assert err.max() <= 1e-13, f"worst {err.max():.3g}"


def test_kinetic_energy_matches_satellite_kinematics() -> None:
    """T of docs/model.md §2 from the inertial velocities of the two point masses.

    Satellite i is at rho_C + w_i from the barycentre Gp, rho_C = (x + 1 - nu, y, z),
    w_1 = (m2/m) eps u1, w_2 = -(m1/m) eps u1; inertial velocity v = (d/dtau in the rotating
    frame) + z x (position). The velocities of w_i come from the AD Jacobians of w_i(q), not
    from the derivatives of u1 that docs/model.md's T is written with. Checked: the tether part
    sum m_i/m |w_i' + z x w_i|^2 / 2 against 1/2 b eps^2 (beta'^2 + (1+alpha')^2 cos^2 beta)
    + 1/2 b eps'^2 (1e-13 relative; it is 1e-15 of T, hence separately), the mass-weighted
    sum of those velocities is zero (C is the centre of mass), and the whole sum against
    T + (1-nu) y' (a total derivative, no effect on the EOMs; 1e-13 relative)."""
    p = PlantParams(nu=0.012150585, l=3.89e8, omega=2.662e-6, omega_B=1.991e-7,
                    m1=120.0, m2=180.0)
    rng = np.random.default_rng(SEED + 3)
    n = 300
    _, X, *_ = random_inputs(p, rng, n)
    X[:, 6:] = rng.uniform(-0.1, 0.1, (n, 6))
    X[:, 11] = X[:, 5] * rng.uniform(-0.5, 0.5, n)
    x, y, z, a, b, e = X[:, :6].T
    xp, yp, zp, ap, bp, ep = X[:, 6:].T
    zhat = np.array([0.0, 0.0, 1.0])
    o1, o2 = model.satellite_offsets(p, model.Jet.variables(X[:, :6]))
    w = []
    for o in (o1, o2):
        pos = np.stack([c.v for c in o], axis=1) / p.l
        vel = np.stack([np.einsum("nj,nj->n", c.g, X[:, 6:]) for c in o], axis=1) / p.l
        w.append(vel + np.cross(zhat, pos))
    f1, f2 = p.m1 / p.m, p.m2 / p.m
    t_rel = 0.5 * (f1 * np.sum(w[0] ** 2, axis=1) + f2 * np.sum(w[1] ** 2, axis=1))
    t_tether = 0.5 * p.b * e**2 * (bp**2 + (1 + ap) ** 2 * np.cos(b) ** 2) + 0.5 * p.b * ep**2
    assert np.allclose(t_rel, t_tether, rtol=1e-13, atol=0)
    mom = f1 * w[0] + f2 * w[1]
    assert np.max(np.abs(mom)) <= 1e-15 * np.max(np.abs(w[0]))
    rc = np.stack([x + 1.0 - p.nu, y, z], axis=1)
    vc = X[:, 6:9] + np.cross(zhat, rc)
    t_all = sum(f * 0.5 * np.sum((vc + wi) ** 2, axis=1) for f, wi in ((f1, w[0]), (f2, w[1])))
    Tm = model.kinetic_energy(p, list(X[:, :6].T), list(X[:, 6:].T))
    assert np.allclose(t_all, Tm + (1.0 - p.nu) * yp, rtol=1e-13, atol=0)


def test_potential_matches_two_point_masses() -> None:
    """V_gg (the second-Legendre part of V, docs/model.md §2) against the exact potential of two
    point masses minus the monopole, computed with 50-digit decimals: relative agreement
    O(eps/r2) ~ 1e-6 for unequal masses (the octupole), O(eps^2/r2^2) ~ 1e-12 for equal ones
    (tolerances 1e-5 and 1e-10)."""
    getcontext().prec = 50
    for m1, m2, tol in ((150.0, 150.0, 1e-10), (120.0, 180.0, 1e-5)):
        p = PlantParams(nu=0.012150585, l=3.89e8, omega=2.662e-6, omega_B=1.991e-7,
                        m1=m1, m2=m2)
        rng = np.random.default_rng(SEED + 4)
        _, X, *_ = random_inputs(p, rng, 20)
        vgg = model.gravity_gradient_potential(p, list(X[:, :6].T))
        u1, _, _ = model.tether_frame(X[:, 3], X[:, 4])
        nu = Decimal(p.nu)
        for k in range(len(X)):
            x, y, z, eps = (Decimal(float(v)) for v in (X[k, 0], X[k, 1], X[k, 2], X[k, 5]))
            u = [Decimal(float(c)) for c in u1[k]]
            M = Decimal(m1) + Decimal(m2)

            def inv(a: Decimal, b: Decimal, c: Decimal) -> Decimal:
                return 1 / (a * a + b * b + c * c).sqrt()

            def point(s: Decimal) -> Decimal:  # -(1-nu)/|r1 + s u| - nu/|r2 + s u|
                return (-(1 - nu) * inv(1 + x + s * u[0], y + s * u[1], z + s * u[2])
                        - nu * inv(x + s * u[0], y + s * u[1], z + s * u[2]))

            exact = (Decimal(m1) / M) * point(Decimal(m2) / M * eps) \
                + (Decimal(m2) / M) * point(-Decimal(m1) / M * eps) - point(Decimal(0))
            rel = abs(float(exact) / vgg[k] - 1.0)
            assert rel <= tol, f"m1={m1} m2={m2} state {k}: relative {rel:.3g}"


def test_jacobi_integral_conserved_by_reference_integration(paper_scenario: Path) -> None:
    """Without SRP, thrust or torques and with constant charges the Jacobi integral
    h = sum q' dL/dq' - L + V_c is constant: checks the DOP853 integration (rtol 1e-12) of the
    closed form over 2 days to 1e-12 relative to |h| (it sees the CoM motion; the tether
    energy is ~1e-15 of h)."""
    s = load_scenario(paper_scenario)
    p = PlantParams.from_scenario(s)
    X0 = model.initial_state(p, s)
    X0[6:] = FREE_RATES
    q = np.array([2e-7, 3e-7])
    sol = model.propagate(p, X0, p.omega * 172800.0, srp=False, q_C=q,
                          t_eval=np.linspace(0.0, p.omega * 172800.0, 50))
    h = model.jacobi_integral(p, sol.y.T, q)
    assert np.max(np.abs(h - h[0])) <= 1e-12 * abs(h[0])


def test_deriv_sample_covers_every_term(paper_scenario: Path) -> None:
    """The random states of the C comparison can detect an error in any term: for every
    additive term of every row there are states where it is a sizeable share of the row's
    largest term, at least 1e-6 (so an error of that term of relative size 1e-12/share fails the
    1e-12 test). The exception is the gravity-gradient force on C (eps^2 b G, ~1e-13 of the x, y, z
    rows): only an error of it larger than ~10x is visible there (the printed paper's eps b
    instead of eps^2 b is 1e7x); it is checked in the reference by
    test_gravity_gradient_force_is_minus_grad_of_potential."""
    p = _params(paper_scenario)
    rng = np.random.default_rng(SEED)
    tau, X, thrust, torque, charge = random_inputs(p, rng, N_STATES)
    rows = model.deriv_terms(p, tau, X, thrust, torque, charge, True)
    _, scale = model.deriv_and_scale(p, tau, X, thrust, torque, charge, True)
    for i in range(6, 12):
        for j, term in enumerate(rows[i]):
            share = np.max(np.abs(np.broadcast_to(term, tau.shape)) / scale[:, i])
            name = TERM_NAMES[i - 6][j]
            floor = 1e-14 if "Gx" in name or "Gy" in name or "Gz" in name else 1e-6
            assert share >= floor, f"row {model.ROW_NAMES[i]}'' term {name}: share {share:.3g}"


# --- the C program against the reference -------------------------------------------------------


def _run_deriv(ctf_sim: Any, path: Path, srp: bool, tau: np.ndarray, X: np.ndarray,
               thrust: np.ndarray, torque: np.ndarray, charge: np.ndarray) -> np.ndarray:
    lines = []
    for k in range(len(tau)):
        vals = [tau[k], *X[k], *thrust[k], *torque[k], *charge[k]]
        lines.append(" ".join(repr(float(v)) for v in vals))
    args = ["deriv", "--scenario", str(path)] + ([] if srp else ["--no-srp"])
    r = ctf_sim.run(args, stdin="\n".join(lines) + "\n")
    assert r.returncode == 0, f"ctf-sim {' '.join(args)} exited {r.returncode}: {r.stderr}"
    out = [ln.split() for ln in r.stdout.splitlines() if ln.strip()]
    assert len(out) == len(tau), f"{len(out)} output lines for {len(tau)} input lines"
    bad = [k for k, row in enumerate(out) if len(row) != 12]
    assert not bad, f"line {bad[0] + 1} has {len(out[bad[0]])} fields, expected 12"
    return np.array(out, dtype=float)


@pytest.mark.parametrize("case", ["paper", "unequal"])
@pytest.mark.parametrize("srp", [True, False], ids=["srp", "no-srp"])
def test_deriv_matches_reference(ctf_sim: Any, case: str, srp: bool, paper_scenario: Path,
                                 request: pytest.FixtureRequest) -> None:
    """`ctf-sim deriv --scenario FILE [--no-srp]`: stdin lines of 20 numbers
    `tau x y z alpha beta eps x' y' z' alpha' beta' eps' TX TY TZ Talpha Tbeta q1 q2`
    (non-dimensional state and time; N, N m, C); stdout per line the 12 components of dX/dtau
    (%.17g). 1000 random states near L2 (random_inputs), one process per batch.

    Tolerance: |c - p| <= 1e-12 * s for each component, where s is the largest magnitude
    among the additive terms of that row of docs/model.md §3 (e.g. for x'': 2y', 1-nu+x, the
    two point-mass terms, eps^2 b Gx, U1, d7), computed term by term in the reference. Two
    correct double-precision implementations differ by a few ulps of s (their rounding of the
    sum), not of the result, which can be much smaller than s after cancellation (x'' near
    L2). 1e-12 leaves four orders of margin for that and still catches any wrong factor,
    sign or term that is at least ~1e-12 of its row (see test_deriv_sample_covers_every_term).
    Rows 0..5 (dx/dtau = x', ...) must be exact copies.
    """
    path = paper_scenario if case == "paper" else request.getfixturevalue("unequal_scenario")
    p = _params(path)
    rng = np.random.default_rng(SEED)
    tau, X, thrust, torque, charge = random_inputs(p, rng, N_STATES)
    c = _run_deriv(ctf_sim, path, srp, tau, X, thrust, torque, charge)
    ref, scale = model.deriv_and_scale(p, tau, X, thrust, torque, charge, srp)
    assert np.array_equal(c[:, :6], ref[:, :6]), "rows 0..5 must copy the rates"
    rel = np.abs(c - ref) / np.where(scale > 0, scale, 1.0)
    if rel.max() > 1e-12:
        k, i = np.unravel_index(np.argmax(rel), rel.shape)
        terms = model.deriv_terms(p, tau[k], X[k], thrust[k], torque[k], charge[k], srp)[i]
        names = TERM_NAMES[i - 6] if i >= 6 else ("rate",)
        detail = ", ".join(f"{n} = {float(t):.17g}" for n, t in zip(names, terms))
        per_row = ", ".join(f"{model.ROW_NAMES[j]}'' {rel[:, j].max():.2g}" for j in range(6, 12))
        pytest.fail(f"row {model.ROW_NAMES[i]}'' at state {k}: ctf-sim {c[k, i]!r}, "
                    f"reference {ref[k, i]!r}, |diff| = {abs(c[k, i] - ref[k, i]):.3g} = "
                    f"{rel[k, i]:.3g} of the largest term. Terms: {detail}. "
                    f"Worst per row: {per_row}. Input line: "
                    + " ".join(repr(float(v)) for v in
                               [tau[k], *X[k], *thrust[k], *torque[k], *charge[k]]),
                    pytrace=False)


def _free_scenario(scenario_dict: dict[str, Any], srp: bool) -> dict[str, Any]:
    d = scenario_dict
    d["initial"]["rates"] = list(FREE_RATES)
    d["srp"]["enabled"] = srp
    # areas swapped from the paper's plant (1.5, 2.6): the differential SRP then pushes the
    # satellites apart (Ld 25 -> ~720 m in 2 days) instead of through a near-collision with
    # beta -> 1.4 rad and alpha flipping by pi within an hour (not a smooth test case)
    d["srp"]["A1"], d["srp"]["A2"] = 2.6, 1.5
    return d


@pytest.mark.parametrize("srp", [True, False], ids=["srp", "no-srp"])
def test_propagate_matches_reference(ctf_sim: Any, scenario_dict: dict[str, Any],
                                     write_scenario: Callable[..., Path], srp: bool) -> None:
    """`ctf-sim propagate --scenario FILE --duration-s T`: from the scenario's initial state,
    zero thrust, torques and charges, fixed RK4 step sim.rk4_step_s (1 s), prints one line
    `tau` + 12 states (%.17g) at T. Compared over 2 days (172800 s, 172800 steps) with the
    reference integrated by DOP853 (rtol 1e-12 on the offset from L2, atol 1e-22, 1e-28 on eps).

    Scenario: the paper's start with rates (9.657e-5, -9.657e-5, 0, 0.1, -0.1, 0) (the
    printed 0.1 for x', y' is ~100 m/s and carries C 25 000 km away; 9.657e-5 is 0.1 m/s)
    and SRP areas A1 = 2.6, A2 = 1.5 (see _free_scenario); C stays within ~400 km of L2,
    alpha, beta within 0.3 rad, Ld grows to ~46 m without SRP and ~720 m with it.

    Tolerance per component: |c - p| <= 1e-9 * s_i, s_i = max(|X_i(0) - o_i|, |X_i(T) - o_i|)
    (o = L2 for x, 0 otherwise: the offset from L2 is the meaningful scale of x). Error budget:
    the RK4 truncation error at h = omega * 1 s = 2.7e-6 is ~(h/timescale)^4 ~ 1e-21 per unit
    tau, negligible; the DOP853 reference moves by < 3e-13 of s_i from rtol 1e-12 to 1e-13;
    what remains is the rounding of 172800 state updates X + h/6 (...) (x ~ 0.17 has a
    half-ulp of 1.4e-17: random walk ~1e-14, systematic at most 2.4e-12 = 3e-9 of s_x).
    Measured (2 days, SRP on / off): the C result and an independent Python RK4 of the same
    step both differ from DOP853 by at most 8e-12 / 6e-12 of s_i (x resp. y'), and from each
    other by far less. 1e-9 is ~100x the measured error and well below the ~1e-3 of s_i by
    which any modelling error (an SRP term, a wrong factor) moves the state in 2 days.
    """
    path = write_scenario(_free_scenario(scenario_dict, srp), "free.json")
    s = load_scenario(path)
    p = PlantParams.from_scenario(s)
    T = 172800.0
    r = ctf_sim.run(["propagate", "--scenario", str(path), "--duration-s", repr(T)], timeout=120)
    assert r.returncode == 0, f"ctf-sim propagate exited {r.returncode}: {r.stderr}"
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line, got {len(lines)}"
    c = np.array(lines[0].split(), dtype=float)
    assert c.shape == (13,), f"expected 13 numbers, got {c.shape[0]}"
    tau_end = p.omega * T
    assert abs(c[0] - tau_end) <= 1e-12 * tau_end, f"tau {c[0]!r}, expected {tau_end!r}"
    X0 = model.initial_state(p, s)
    ref = model.propagate(p, X0, tau_end, srp=srp).y[:, -1]
    o = np.zeros(12)
    o[0] = p.x_l2
    scale = np.maximum(np.abs(X0 - o), np.abs(ref - o))
    rel = np.abs(c[1:] - ref) / scale
    worst = int(np.argmax(rel))
    assert rel.max() <= 1e-9, (
        f"{model.ROW_NAMES[worst]}: ctf-sim {c[1 + worst]!r}, reference {ref[worst]!r}, "
        f"|diff| = {rel[worst]:.3g} of its scale {scale[worst]:.3g}; per component: "
        + ", ".join(f"{n} {v:.2g}" for n, v in zip(model.ROW_NAMES, rel)))


def test_cli_propagate(scenario_dict: dict[str, Any], write_scenario: Callable[..., Path],
                       tmp_path: Path, repo_root: Path) -> None:
    """`python -m ctfsil propagate` prints one line `tau` + 12 states = model.propagate, and
    --plot writes a PNG; a broken scenario gives exit 2 and one line on stderr."""
    import os
    import subprocess
    import sys

    path = write_scenario(_free_scenario(scenario_dict, True), "free.json")
    png = tmp_path / "traj.png"
    env = dict(os.environ, PYTHONPATH=str(repo_root / "harness"))
    r = subprocess.run([sys.executable, "-m", "ctfsil", "propagate", "--scenario", str(path),
                        "--duration-s", "3600", "--plot", str(png)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 1
    out = np.array(lines[0].split(), dtype=float)
    s = load_scenario(path)
    p = PlantParams.from_scenario(s)
    ref = model.propagate(p, model.initial_state(p, s), p.omega * 3600.0).y[:, -1]
    assert out[0] == p.omega * 3600.0
    assert np.allclose(out[1:], ref, rtol=1e-14, atol=0)
    assert png.stat().st_size > 10000
    bad = write_scenario("{}", "empty_object.json")
    r = subprocess.run([sys.executable, "-m", "ctfsil", "propagate", "--scenario", str(bad)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    assert r.stderr.splitlines() == [f"scenario {bad}: key nu: value (missing): "
                                     "expected a number in (0, 0.5)"]


# --- the fast_deriv check of the reference closed loop keeps a NaN -------------------------------


def test_fast_deriv_check_fails_on_a_nan(paper_scenario: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """closedloop.check_fast_deriv is the guard of the scalar plant of the reference closed
    loop: a NaN difference (in any state, in any order) must come out as NaN, which fails
    its `<= 1e-12` check, and the closed loop must then refuse to run."""
    from ctfsil import closedloop

    p = _params(paper_scenario)
    s = load_scenario(paper_scenario)
    X0 = model.initial_state(p, s)
    Xr = model.target_state(p, s)
    assert closedloop.check_fast_deriv(p, np.array([X0, Xr])) <= 1e-12  # the working case
    bad = X0.copy()
    bad[7] = np.nan  # a NaN state: both right-hand sides NaN
    for states in ([bad, X0], [X0, bad], [X0, Xr, bad]):
        assert np.isnan(closedloop.check_fast_deriv(p, np.array(states))), len(states)
    good_fast = closedloop.fast_deriv
    calls = [0]

    def fast_nan_once(*args: Any) -> list[float]:
        """The true fast_deriv, with one NaN row on its fourth call (a later state)."""
        out = list(good_fast(*args))
        calls[0] += 1
        if calls[0] == 4:
            out[9] = float("nan")
        return out

    monkeypatch.setattr(closedloop, "fast_deriv", fast_nan_once)
    assert np.isnan(closedloop.check_fast_deriv(p, np.array([X0, Xr])))
    calls[0] = 0
    with pytest.raises(RuntimeError, match="fast_deriv differs from model.deriv by nan"):
        closedloop.run_closed_loop(paper_scenario, steps=1)
