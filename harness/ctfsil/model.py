"""Reference model of the plant (docs/model.md §1-§5): the oracle of the pytest comparisons.

Written from docs/model.md alone (not from the C plant under sim/). Two independent forms of the
accelerations are provided:

* `deriv` / `deriv_terms`: the closed-form equations of motion of docs/model.md §3, evaluated
  term by term (so that a comparison can scale its tolerance by the largest additive term of
  each row). This is the main oracle.
* `deriv_lagrange`: the Euler-Lagrange equations formed mechanically from the Lagrangian of
  docs/model.md §2 with exact (forward-mode, second-order) automatic differentiation, and the
  generalised forces (thrust, torques, Coulomb, SRP) obtained by virtual work from the
  Jacobians of the satellite positions. It shares no algebra with the closed form and checks
  it (and with it docs/model.md §3, §5).

Conventions (docs/model.md §1): origin at the Moon, Earth at x = -1, l in metres,
tau = omega t, state X = [x, y, z, alpha, beta, eps, x', y', z', alpha', beta', eps'].
Arrays broadcast over leading dimensions: X has shape (..., 12), tau (...) or scalar,
thrust (..., 3) [N], torque (..., 2) [N m], charges (..., 2) [C].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .scenario import Scenario, initial_rates

__all__ = [
    "NX",
    "ROW_NAMES",
    "PlantParams",
    "x_l2",
    "collinear_accel",
    "initial_state",
    "target_state",
    "tether_frame",
    "coulomb_force",
    "srp_forces",
    "srp_generalised",
    "controls_to_U",
    "applied_inputs",
    "rotation_matrix",
    "deriv_terms",
    "deriv",
    "deriv_and_scale",
    "deriv_lagrange",
    "gravity_gradient_force",
    "kinetic_energy",
    "potential_energy",
    "gravity_gradient_potential",
    "jacobi_integral",
    "satellite_positions",
    "satellite_offsets",
    "propagate",
    "rk4_step",
    "Jet",
]

from .scenario import NX  # noqa: E402 - the state size, defined once in scenario.py

ROW_NAMES = ("x", "y", "z", "alpha", "beta", "eps",
             "x'", "y'", "z'", "alpha'", "beta'", "eps'")
Array = NDArray[np.float64]


# --- parameters --------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantParams:
    """Plant parameters in SI units (docs/model.md §6) with the derived constants."""

    nu: float
    l: float  # Earth-Moon distance [m]
    omega: float  # [rad/s]
    omega_B: float  # [rad/s]
    m1: float  # [kg]
    m2: float
    kc: float = 8.99e9  # [N m^2/C^2]
    debye: float = 20.0  # true Debye length [m]
    srp_enabled: bool = True
    A1: float = 1.0  # true sun-facing areas [m^2]
    A2: float = 2.0
    Cr: float = 1.3
    flux: float = 1372.5398  # [W/m^2]
    c_light: float = 2.997e8  # [m/s]
    gamma: float = math.radians(15.0)  # cone angle [rad]
    delta: float = math.radians(30.0)  # clock angle [rad]
    # truth-side input errors (docs/model.md §11); the defaults are the nominal plant
    thrust_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    thrust_rot_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # misalignment rotation vector
    torque_scale: tuple[float, float] = (1.0, 1.0)
    coulomb_scale: float = 1.0
    # derived
    m: float = field(init=False)
    b: float = field(init=False)
    ws: float = field(init=False)
    x_l2: float = field(init=False)
    thrust_matrix: tuple[tuple[float, ...], ...] = field(init=False)  # R diag(thrust_scale)

    def __post_init__(self) -> None:
        m = self.m1 + self.m2
        object.__setattr__(self, "m", m)
        object.__setattr__(self, "b", self.m1 * self.m2 / (m * m))
        object.__setattr__(self, "ws", self.omega - self.omega_B)
        object.__setattr__(self, "x_l2", x_l2(self.nu))
        M = rotation_matrix(self.thrust_rot_rad) * np.asarray(self.thrust_scale, float)[None, :]
        object.__setattr__(self, "thrust_matrix", tuple(tuple(float(v) for v in r) for r in M))

    @classmethod
    def from_scenario(cls, s: Scenario) -> "PlantParams":
        """The plant of a scenario: its masses and inputs with the plant_errors section (the
        flight software's table keeps s.m1, s.m2 and the nominal inputs)."""
        e = s.plant_errors
        return cls(nu=s.nu, l=s.l_m, omega=s.omega, omega_B=s.omega_B,
                   m1=s.m1 * e.mass_scale[0], m2=s.m2 * e.mass_scale[1],
                   kc=s.kc, debye=s.debye_m, srp_enabled=s.srp.enabled, A1=s.srp.A1,
                   A2=s.srp.A2, Cr=s.Cr, flux=s.solar_flux, c_light=s.c_light,
                   gamma=math.radians(s.srp.cone_deg), delta=math.radians(s.srp.clock_deg),
                   thrust_scale=tuple(e.thrust_scale), thrust_rot_rad=tuple(e.thrust_rot_rad),
                   torque_scale=tuple(e.torque_scale), coulomb_scale=e.coulomb_scale)

    @property
    def acc_scale(self) -> float:
        """m omega^2 l [N]: the force that gives a unit non-dimensional acceleration of C."""
        return self.m * self.omega**2 * self.l


def rotation_matrix(rot: ArrayLike) -> Array:
    """The rotation by |rot| rad about rot/|rot| (matrix exponential of the skew matrix of rot,
    summed as a series to convergence: no Rodrigues closed form, so it checks the C plant's)."""
    r = np.asarray(rot, dtype=float)
    K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    R, term = np.eye(3), np.eye(3)
    for n in range(1, 40):  # |rot| <= 1 rad (the scenario's range): 40 terms are exact
        term = term @ K / n
        R = R + term
    return R


def applied_inputs(p: PlantParams, thrust_N: ArrayLike,
                   torque_Nm: ArrayLike) -> tuple[Array, Array]:
    """The thrust and torques that act on the plant (docs/model.md §11): R (k o T), k_t o T."""
    T = np.asarray(thrust_N, dtype=float)
    M = np.asarray(torque_Nm, dtype=float)
    return (T @ np.asarray(p.thrust_matrix).T if T.shape[-1:] == (3,) else T,
            M * np.asarray(p.torque_scale))


# --- the collinear point and the states --------------------------------------------------------


def collinear_accel(x: float, nu: float) -> float:
    """x'' of a point at rest on the x axis (y = z = 0), origin at the Moon."""
    return (1.0 - nu + x) - (1.0 - nu) * (1.0 + x) / abs(1.0 + x) ** 3 - nu * x / abs(x) ** 3


def x_l2(nu: float) -> float:
    """CRTBP L2 (non-dimensional, from the Moon): the root of `collinear_accel` beyond the Moon
    (docs/model.md §6). The harness's one x_L2; the C programs' one is config/ctf_l2.c
    (Newton from Hill's estimate), and tests/py/test_constants.py holds the two to 1e-15.

    On (0, 1) the function goes from -inf (x -> 0+) to a positive value, with one root:
    bracketed by brentq, then one Newton step with the analytic derivative (brentq stops at
    its tolerance).
    """
    root = brentq(collinear_accel, 1e-6, 1.0, args=(nu,), xtol=1e-17, rtol=8.9e-16, maxiter=200)
    d = 1.0 + 2.0 * (1.0 - nu) / (1.0 + root) ** 3 + 2.0 * nu / root**3
    return float(root - collinear_accel(root, nu) / d)


def initial_state(p: PlantParams, s: Scenario) -> Array:
    """X0 of the scenario: C at L2 + dpos, eps = Ld/l, the given non-dimensional rates."""
    X = np.zeros(NX)
    X[0] = p.x_l2 + s.initial.dpos_km[0] * 1e3 / p.l
    X[1] = s.initial.dpos_km[1] * 1e3 / p.l
    X[2] = s.initial.dpos_km[2] * 1e3 / p.l
    X[3] = s.initial.alpha
    X[4] = s.initial.beta
    X[5] = s.initial.Ld_m / p.l
    X[6:] = initial_rates(s)
    return X


def target_state(p: PlantParams, s: Scenario) -> Array:
    """Xr (docs/model.md §7, Eq. 64): C at L2, alpha = beta = 0, eps = target Ld / l, rates zero."""
    X = np.zeros(NX)
    X[0] = p.x_l2
    X[5] = s.target.Ld_m / p.l
    return X


# --- forces ------------------------------------------------------------------------------------


def tether_frame(alpha: ArrayLike, beta: ArrayLike) -> tuple[Array, Array, Array]:
    """u1, u2, u3 (docs/model.md §1, Eq. 4), each of shape (..., 3)."""
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    z = np.zeros_like(a)
    u1 = np.stack([cb * ca, cb * sa, sb], axis=-1)
    u2 = np.stack([-sa, ca, z], axis=-1)
    u3 = np.stack([-sb * ca, -sb * sa, cb], axis=-1)
    return u1, u2, u3


def coulomb_force(p: PlantParams, Ld_m: ArrayLike, q1: ArrayLike, q2: ArrayLike) -> Array:
    """T_L [N] (docs/model.md §4, Eq. 25) with the plant's true Debye length; > 0 repulsive."""
    Ld = np.asarray(Ld_m, dtype=float)
    r = Ld / p.debye
    return p.coulomb_scale * p.kc * np.asarray(q1) * np.asarray(q2) * np.exp(-r) / (Ld * Ld) \
        * (1.0 + r)


def srp_forces(p: PlantParams, tau: ArrayLike, shape: tuple[int, ...] = ()) -> tuple[Array, Array]:
    """SRP force on each satellite [N], rotating frame (docs/model.md §5, Eqs. 29-30),
    shape (..., 3).

    Both satellites have the same cone and clock angles; only the areas differ.
    """
    t = np.broadcast_to(np.asarray(tau, dtype=float), shape) if shape else np.asarray(tau, float)
    phase = (p.ws / p.omega) * t - p.gamma  # ws t - gamma
    dirn = np.stack([np.cos(phase),
                     -np.sin(phase) * math.sin(p.delta),
                     np.sin(phase) * math.cos(p.delta)], axis=-1)
    c2 = math.cos(p.gamma) ** 2
    fs1 = p.Cr * p.A1 * p.flux / p.c_light
    fs2 = p.Cr * p.A2 * p.flux / p.c_light
    return fs1 * c2 * dirn, fs2 * c2 * dirn


def srp_generalised(p: PlantParams, tau: ArrayLike, X: ArrayLike) -> Array:
    """d7..d12 (docs/model.md §5, Eqs. 31-32 corrected in §8: virtual-work mapping),
    shape (..., 6)."""
    X = np.asarray(X, dtype=float)
    F1, F2 = srp_forces(p, tau, X.shape[:-1])
    alpha, beta, eps = X[..., 3], X[..., 4], X[..., 5]
    u1, u2, u3 = tether_frame(alpha, beta)
    Ld = eps * p.l
    cb = np.cos(beta)
    Fd = (p.m2 / p.m) * F1 - (p.m1 / p.m) * F2
    Q_xyz = F1 + F2
    Q_alpha = Ld * cb * np.sum(Fd * u2, axis=-1)
    Q_beta = Ld * np.sum(Fd * u3, axis=-1)
    Q_L = np.sum(Fd * u1, axis=-1)
    mw2 = p.m * p.omega**2
    d = np.empty(X.shape[:-1] + (6,))
    d[..., 0:3] = Q_xyz / (mw2 * p.l)
    d[..., 3] = Q_alpha / (p.b * mw2 * Ld * Ld * cb * cb)
    d[..., 4] = Q_beta / (p.b * mw2 * Ld * Ld)
    d[..., 5] = Q_L / (p.b * mw2 * p.l)
    return d


def controls_to_U(p: PlantParams, X: ArrayLike, thrust_N: ArrayLike, torque_Nm: ArrayLike,
                  q_C: ArrayLike) -> Array:
    """U1..U6 (docs/model.md §3) from thrust [N], torques [N m] and charges [C], through the
    plant's input errors (docs/model.md §11)."""
    X = np.asarray(X, dtype=float)
    shp = X.shape[:-1]
    T, M = applied_inputs(p, np.broadcast_to(np.asarray(thrust_N, dtype=float), shp + (3,)),
                          np.broadcast_to(np.asarray(torque_Nm, dtype=float), shp + (2,)))
    q = np.broadcast_to(np.asarray(q_C, dtype=float), shp + (2,))
    mw2 = p.m * p.omega**2
    TL = coulomb_force(p, X[..., 5] * p.l, q[..., 0], q[..., 1])
    U = np.empty(shp + (6,))
    U[..., 0:3] = T / (mw2 * p.l)
    U[..., 3] = M[..., 0] / (p.b * mw2)
    U[..., 4] = M[..., 1] / (p.b * mw2)
    U[..., 5] = TL / (p.b * mw2 * p.l)
    return U


def _dot(a: Array, b: Array) -> Array:
    return np.sum(a * b, axis=-1)


def gravity_gradient_force(p: PlantParams, X: ArrayLike) -> Array:
    """(Gx, Gy, Gz) of docs/model.md §3 (the eps^2 b terms of Eqs. 18-20), shape (..., 3)."""
    X = np.asarray(X, dtype=float)
    nu = p.nu
    R1 = np.stack([1.0 + X[..., 0], X[..., 1], X[..., 2]], axis=-1)
    R2 = X[..., 0:3]
    r1 = np.sqrt(_dot(R1, R1))
    r2 = np.sqrt(_dot(R2, R2))
    u1, _, _ = tether_frame(X[..., 3], X[..., 4])
    d1, d2 = _dot(R1, u1), _dot(R2, u1)
    c1, c2 = d1 / r1, d2 / r2
    S1, S2 = 1.5 * (5.0 * c1 * c1 - 1.0), 1.5 * (5.0 * c2 * c2 - 1.0)
    return ((1.0 - nu) / r1**5)[..., None] * (3.0 * d1[..., None] * u1 - R1 * S1[..., None]) \
        + (nu / r2**5)[..., None] * (3.0 * d2[..., None] * u1 - R2 * S2[..., None])


def deriv_terms(p: PlantParams, tau: ArrayLike, X: ArrayLike, thrust_N: ArrayLike = 0.0,
                torque_Nm: ArrayLike = 0.0, q_C: ArrayLike = 0.0,
                srp: bool | None = None) -> list[list[Array]]:
    """The additive terms of each of the 12 rows of dX/dtau (docs/model.md §3, Eqs. 18-23, 33).

    Returns 12 lists of arrays of shape (...); row i of dX/dtau is the sum of list i. Rows
    0..5 have the single term X[i+6]. U and d are one term each per row.
    """
    X = np.asarray(X, dtype=float)
    if srp is None:
        srp = p.srp_enabled
    shp = X.shape[:-1]
    nu = p.nu
    x, y, z, alpha, beta, eps = (X[..., i] for i in range(6))
    xp, yp, zp, ap, bp, ep = (X[..., i] for i in range(6, 12))

    R1 = np.stack([1.0 + x, y, z], axis=-1)
    R2 = X[..., 0:3]
    r1 = np.sqrt(_dot(R1, R1))
    r2 = np.sqrt(_dot(R2, R2))
    r1_3, r2_3 = r1**3, r2**3
    r1_5, r2_5 = r1**5, r2**5
    u1, u2, u3 = tether_frame(alpha, beta)
    d11, d21 = _dot(R1, u1), _dot(R2, u1)  # r_i . u1
    d12, d22 = _dot(R1, u2), _dot(R2, u2)
    d13, d23 = _dot(R1, u3), _dot(R2, u3)
    c1, c2 = d11 / r1, d21 / r2
    P2_1, P2_2 = 0.5 * (3.0 * c1 * c1 - 1.0), 0.5 * (3.0 * c2 * c2 - 1.0)
    sb, cb = np.sin(beta), np.cos(beta)
    tb = np.tan(beta)
    be2 = p.b * eps * eps
    G = gravity_gradient_force(p, X)
    U = controls_to_U(p, X, thrust_N, torque_Nm, q_C)
    d = srp_generalised(p, tau, X) if srp else np.zeros(shp + (6,))
    el2 = (eps * p.l) ** 2  # eps^2 l^2 = Ld^2 [m^2]
    one_a = 1.0 + ap

    rows: list[list[Array]] = [[X[..., 6 + i]] for i in range(6)]
    rows.append([2.0 * yp, 1.0 - nu + x, -(1.0 - nu) * (1.0 + x) / r1_3, -nu * x / r2_3,
                 be2 * G[..., 0], U[..., 0], d[..., 0]])
    rows.append([-2.0 * xp, y, -(1.0 - nu) * y / r1_3, -nu * y / r2_3,
                 be2 * G[..., 1], U[..., 1], d[..., 1]])
    rows.append([-(1.0 - nu) * z / r1_3, -nu * z / r2_3,
                 be2 * G[..., 2], U[..., 2], d[..., 2]])
    rows.append([2.0 * one_a * bp * tb, -(2.0 * ep / eps) * one_a,
                 (3.0 / cb) * (1.0 - nu) * d11 * d12 / r1_5,
                 (3.0 / cb) * nu * d21 * d22 / r2_5,
                 U[..., 3] / (el2 * cb * cb), d[..., 3]])
    rows.append([-(2.0 * ep / eps) * bp, -one_a * one_a * sb * cb,
                 3.0 * (1.0 - nu) * d11 * d13 / r1_5,
                 3.0 * nu * d21 * d23 / r2_5,
                 U[..., 4] / el2, d[..., 4]])
    rows.append([eps * bp * bp, eps * one_a * one_a * cb * cb,
                 2.0 * eps * (1.0 - nu) * P2_1 / r1_3,
                 2.0 * eps * nu * P2_2 / r2_3,
                 U[..., 5], d[..., 5]])
    return rows


def deriv_and_scale(p: PlantParams, tau: ArrayLike, X: ArrayLike, thrust_N: ArrayLike = 0.0,
                    torque_Nm: ArrayLike = 0.0, q_C: ArrayLike = 0.0,
                    srp: bool | None = None) -> tuple[Array, Array]:
    """dX/dtau and, per row, the largest magnitude among its additive terms."""
    rows = deriv_terms(p, tau, X, thrust_N, torque_Nm, q_C, srp)
    shp = np.shape(X)[:-1]
    dX = np.empty(shp + (NX,))
    scale = np.empty(shp + (NX,))
    for i, terms in enumerate(rows):
        t = np.stack([np.broadcast_to(v, shp) for v in terms], axis=-1)
        dX[..., i] = np.sum(t, axis=-1)
        scale[..., i] = np.max(np.abs(t), axis=-1)
    return dX, scale


def deriv(p: PlantParams, tau: ArrayLike, X: ArrayLike, thrust_N: ArrayLike = 0.0,
          torque_Nm: ArrayLike = 0.0, q_C: ArrayLike = 0.0, srp: bool | None = None) -> Array:
    """dX/dtau, closed form of docs/model.md §3 (the oracle). srp=None: as the parameters say."""
    return deriv_and_scale(p, tau, X, thrust_N, torque_Nm, q_C, srp)[0]


# --- the Lagrangian form -----------------------------------------------------------------------


class Jet:
    """Second-order forward-mode AD value: v (N,), gradient g (N, n), Hessian H (N, n, n).

    Exact to rounding (no truncation), vectorised over N evaluation points. Supports the
    operations the Lagrangian needs: + - * / ** (constant exponent), sin, cos, sqrt.
    """

    __slots__ = ("v", "g", "H")

    def __init__(self, v: Array, g: Array, H: Array) -> None:
        self.v, self.g, self.H = v, g, H

    @staticmethod
    def variables(values: Array) -> list["Jet"]:
        """Independent variables from values of shape (N, n)."""
        N, n = values.shape
        out = []
        for k in range(n):
            g = np.zeros((N, n))
            g[:, k] = 1.0
            out.append(Jet(values[:, k].copy(), g, np.zeros((N, n, n))))
        return out

    # helpers
    def _unary(self, f0: Array, f1: Array, f2: Array) -> "Jet":
        g = f1[:, None] * self.g
        H = (f1[:, None, None] * self.H
             + f2[:, None, None] * (self.g[:, :, None] * self.g[:, None, :]))
        return Jet(f0, g, H)

    def __add__(self, o: Any) -> "Jet":
        if isinstance(o, Jet):
            return Jet(self.v + o.v, self.g + o.g, self.H + o.H)
        return Jet(self.v + o, self.g, self.H)

    __radd__ = __add__

    def __neg__(self) -> "Jet":
        return Jet(-self.v, -self.g, -self.H)

    def __sub__(self, o: Any) -> "Jet":
        return self + (-o)

    def __rsub__(self, o: Any) -> "Jet":
        return (-self) + o

    def __mul__(self, o: Any) -> "Jet":
        if isinstance(o, Jet):
            gg = self.g[:, :, None] * o.g[:, None, :]
            return Jet(self.v * o.v,
                       self.v[:, None] * o.g + o.v[:, None] * self.g,
                       self.v[:, None, None] * o.H + o.v[:, None, None] * self.H
                       + gg + np.swapaxes(gg, 1, 2))
        c = np.asarray(o, dtype=float)
        return Jet(self.v * c, self.g * c[..., None], self.H * c[..., None, None])

    __rmul__ = __mul__

    def reciprocal(self) -> "Jet":
        v = self.v
        return self._unary(1.0 / v, -1.0 / (v * v), 2.0 / (v * v * v))

    def __truediv__(self, o: Any) -> "Jet":
        if isinstance(o, Jet):
            return self * o.reciprocal()
        return self * (1.0 / np.asarray(o, dtype=float))

    def __rtruediv__(self, o: Any) -> "Jet":
        return self.reciprocal() * o

    def __pow__(self, k: float) -> "Jet":
        v = self.v
        if k == 2:
            return self * self
        return self._unary(v**k, k * v ** (k - 1), k * (k - 1) * v ** (k - 2))

    def sin(self) -> "Jet":
        s, c = np.sin(self.v), np.cos(self.v)
        return self._unary(s, c, -s)

    def cos(self) -> "Jet":
        s, c = np.sin(self.v), np.cos(self.v)
        return self._unary(c, -s, -c)

    def sqrt(self) -> "Jet":
        r = np.sqrt(self.v)
        return self._unary(r, 0.5 / r, -0.25 / (r * self.v))


def _jdot(a: Sequence[Any], b: Sequence[Any]) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _frame_jets(alpha: Jet, beta: Jet) -> tuple[list[Jet], list[Any], list[Jet]]:
    sa, ca, sb, cb = alpha.sin(), alpha.cos(), beta.sin(), beta.cos()
    u1 = [cb * ca, cb * sa, sb]
    u2 = [-sa, ca, 0.0]
    u3 = [-(sb * ca), -(sb * sa), cb]
    return u1, u2, u3


def _P2(c: Any) -> Any:
    return 0.5 * (3.0 * (c * c) - 1.0)


def kinetic_energy(p: PlantParams, q: Sequence[Any], qd: Sequence[Any]) -> Any:
    """T of docs/model.md §2 (Eqs. 3, 5: per unit m omega^2 l^2); works on floats, arrays
    and Jets."""
    x, y, z, alpha, beta, eps = q
    xp, yp, zp, ap, bp, ep = qd
    cb = beta.cos() if isinstance(beta, Jet) else np.cos(beta)
    one_a = ap + 1.0
    return (0.5 * (xp * xp + yp * yp + zp * zp)
            + 0.5 * p.b * (eps * eps) * (bp * bp + (one_a * one_a) * (cb * cb))
            + 0.5 * p.b * (ep * ep)
            + (x * yp - y * xp)
            + 0.5 * ((x + (1.0 - p.nu)) * (x + (1.0 - p.nu)) + y * y))


def potential_energy(p: PlantParams, q: Sequence[Any]) -> Any:
    """V of docs/model.md §2 (Eqs. 7, 13, 24: gravity to the second Legendre term), per unit
    m omega^2 l^2."""
    return _potential(p, q, monopole=True)


def gravity_gradient_potential(p: PlantParams, q: Sequence[Any]) -> Any:
    """The second-Legendre part of V: -b eps^2 [(1-nu) P2(c1)/r1^3 + nu P2(c2)/r2^3]."""
    return _potential(p, q, monopole=False)


def _potential(p: PlantParams, q: Sequence[Any], monopole: bool) -> Any:
    x, y, z, alpha, beta, eps = q
    nu = p.nu
    if isinstance(alpha, Jet):
        u1, _, _ = _frame_jets(alpha, beta)
        R1 = [x + 1.0, y, z]
        R2 = [x, y, z]
        r1 = _jdot(R1, R1).sqrt()
        r2 = _jdot(R2, R2).sqrt()
    else:
        u1v, _, _ = tether_frame(alpha, beta)
        u1 = [u1v[..., 0], u1v[..., 1], u1v[..., 2]]
        R1 = [x + 1.0, y, z]
        R2 = [x, y, z]
        r1 = np.sqrt(_jdot(R1, R1))
        r2 = np.sqrt(_jdot(R2, R2))
    c1 = _jdot(R1, u1) / r1
    c2 = _jdot(R2, u1) / r2
    quad = (1.0 - nu) * _P2(c1) / (r1 * r1 * r1) + nu * _P2(c2) / (r2 * r2 * r2)
    vgg = -p.b * (eps * eps) * quad
    return -(1.0 - nu) / r1 - nu / r2 + vgg if monopole else vgg


def satellite_offsets(p: PlantParams, q: Sequence[Any]) -> tuple[list[Any], list[Any]]:
    """rho_1 = (m2/m) Ld u1 and rho_2 = -(m1/m) Ld u1 [m]: the satellites from C."""
    alpha, beta, eps = q[3], q[4], q[5]
    if isinstance(alpha, Jet):
        u1, _, _ = _frame_jets(alpha, beta)
    else:
        u1v, _, _ = tether_frame(alpha, beta)
        u1 = [u1v[..., 0], u1v[..., 1], u1v[..., 2]]
    k1 = (p.m2 / p.m) * p.l
    k2 = (p.m1 / p.m) * p.l
    return [(eps * k1) * u1[i] for i in range(3)], [-((eps * k2) * u1[i]) for i in range(3)]


def satellite_positions(p: PlantParams, q: Sequence[Any]) -> tuple[list[Any], list[Any], list[Any]]:
    """R_C, R_1, R_2 in metres from the Moon (rotating frame): R_C = l (x, y, z),
    R_1 = R_C + (m2/m) Ld u1, R_2 = R_C - (m1/m) Ld u1 (docs/model.md §1, §5)."""
    x, y, z = q[0], q[1], q[2]
    RC = [x * p.l, y * p.l, z * p.l]
    o1, o2 = satellite_offsets(p, q)
    return RC, [RC[i] + o1[i] for i in range(3)], [RC[i] + o2[i] for i in range(3)]


def _jac(comp: Sequence[Any], N: int) -> Array:
    """Jacobian (N, 3, 6) of a 3-vector of Jets w.r.t. the first 6 variables (q)."""
    J = np.zeros((N, 3, 6))
    for i, c in enumerate(comp):
        if isinstance(c, Jet):
            J[:, i, :] = c.g[:, :6]
    return J


def deriv_lagrange(p: PlantParams, tau: ArrayLike, X: ArrayLike, thrust_N: ArrayLike = 0.0,
                   torque_Nm: ArrayLike = 0.0, q_C: ArrayLike = 0.0,
                   srp: bool | None = None) -> Array:
    """dX/dtau from the Euler-Lagrange equations of L = T - V (docs/model.md §2).

        M(q) q'' = dL/dq - (d2L/dq' dq) q' + Q,   M = d2L/dq'^2

    with exact derivatives (Jet) and the generalised forces by virtual work,
    Q_j = [T . dR_C/dq_j + sum_i F_i . dR_i/dq_j + T_L u1 . d(R_1 - R_2)/dq_j] / (m omega^2 l^2)
    + [0, 0, 0, T_alpha, T_beta, 0]_j / (m omega^2 l^2), with F_i the SRP forces and T_L the
    Coulomb force (repulsive > 0, on satellite 1 along +u1). X of shape (N, 12) or (12,).
    """
    X = np.asarray(X, dtype=float)
    single = X.ndim == 1
    Xb = np.atleast_2d(X)
    N = Xb.shape[0]
    if srp is None:
        srp = p.srp_enabled
    thrust, torque = applied_inputs(p, np.broadcast_to(np.asarray(thrust_N, float), (N, 3)),
                                    np.broadcast_to(np.asarray(torque_Nm, float), (N, 2)))
    q = np.broadcast_to(np.asarray(q_C, float), (N, 2))
    taub = np.broadcast_to(np.asarray(tau, float), (N,))

    s = Jet.variables(Xb)
    qj, qdj = s[:6], s[6:]
    L = kinetic_energy(p, qj, qdj) - potential_energy(p, qj)
    dLdq = L.g[:, :6]
    M = L.H[:, 6:, 6:]
    C = L.H[:, 6:, :6]
    rhs = dLdq - np.einsum("nij,nj->ni", C, Xb[:, 6:])

    RC, R1, R2 = satellite_positions(p, qj)
    JC, J1, J2 = _jac(RC, N), _jac(R1, N), _jac(R2, N)
    u1, _, _ = tether_frame(Xb[:, 3], Xb[:, 4])
    TL = coulomb_force(p, Xb[:, 5] * p.l, q[:, 0], q[:, 1])
    Qd = np.einsum("ni,nij->nj", thrust, JC)
    Qd += np.einsum("ni,nij->nj", TL[:, None] * u1, J1 - J2)
    Qd[:, 3] += torque[:, 0]
    Qd[:, 4] += torque[:, 1]
    if srp:
        F1, F2 = srp_forces(p, taub, (N,))
        Qd += np.einsum("ni,nij->nj", F1, J1) + np.einsum("ni,nij->nj", F2, J2)
    rhs = rhs + Qd / (p.m * p.omega**2 * p.l**2)

    qdd = np.linalg.solve(M, rhs[:, :, None])[:, :, 0]
    out = np.concatenate([Xb[:, 6:], qdd], axis=1)
    return out[0] if single else out


def jacobi_integral(p: PlantParams, X: ArrayLike, q_C: ArrayLike = 0.0) -> Array:
    """h = sum q' dL/dq' - L + V_c (V_c of Eq. 14) (per unit m omega^2 l^2): conserved without
    SRP, thrust or torques and with constant charges. V_c = kc q1 q2 exp(-Ld/lambda)/Ld (Coulomb,
    Eq. 14)."""
    X = np.asarray(X, dtype=float)
    x, y, z, alpha, beta, eps = (X[..., i] for i in range(6))
    xp, yp, zp, ap, bp, ep = (X[..., i] for i in range(6, 12))
    qC = np.broadcast_to(np.asarray(q_C, float), X.shape[:-1] + (2,))
    cb = np.cos(beta)
    # quadratic part T2 minus the velocity-free part T0 of T (T1 drops out of h)
    T2 = 0.5 * (xp * xp + yp * yp + zp * zp) \
        + 0.5 * p.b * eps * eps * (bp * bp + ap * ap * cb * cb) + 0.5 * p.b * ep * ep
    T0 = 0.5 * p.b * eps * eps * cb * cb + 0.5 * ((x + 1.0 - p.nu) ** 2 + y * y)
    V = potential_energy(p, [x, y, z, alpha, beta, eps])
    Ld = eps * p.l
    Vc = p.coulomb_scale * p.kc * qC[..., 0] * qC[..., 1] * np.exp(-Ld / p.debye) / Ld \
        / (p.m * p.omega**2 * p.l**2)
    return T2 - T0 + V + Vc


# --- integration -------------------------------------------------------------------------------


def propagate(p: PlantParams, X0: ArrayLike, tau_end: float, *, tau0: float = 0.0,
              srp: bool | None = None, thrust_N: ArrayLike = 0.0, torque_Nm: ArrayLike = 0.0,
              q_C: ArrayLike = 0.0, rtol: float = 1e-12, atol: ArrayLike | None = None,
              t_eval: ArrayLike | None = None, origin: ArrayLike | None = None) -> Any:
    """Integrates the closed-form EOMs with DOP853 (constant inputs).

    The integration variable is Y = X - origin (default origin: C at L2, everything else 0),
    so that the relative tolerance applies to the offset from L2, the meaningful scale of
    x. Returns scipy's OdeResult with .y converted back to X (shape (12, n)).
    """
    X0 = np.asarray(X0, dtype=float)
    if origin is None:
        origin = np.zeros(NX)
        origin[0] = p.x_l2
    org = np.asarray(origin, dtype=float)
    if atol is None:
        atol = np.full(NX, 1e-22)
        atol[[5, 11]] = 1e-28
    thr = np.asarray(thrust_N, float)
    tq = np.asarray(torque_Nm, float)
    qc = np.asarray(q_C, float)

    def f(t: float, Y: Array) -> Array:
        return deriv(p, t, org + Y, thr, tq, qc, srp)

    sol = solve_ivp(f, (tau0, tau_end), X0 - org, method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval, dense_output=False)
    if not sol.success:
        raise RuntimeError(f"propagate: DOP853 failed: {sol.message}")
    sol.y = sol.y + org[:, None]
    return sol


def rk4_step(p: PlantParams, tau: float, h: float, X: Array, thrust_N: ArrayLike = 0.0,
             torque_Nm: ArrayLike = 0.0, q_C: ArrayLike = 0.0,
             srp: bool | None = None) -> Array:
    """One classical RK4 step (for measurements of the fixed-step plant's truncation error)."""
    def f(t: float, Y: Array) -> Array:
        return deriv(p, t, Y, thrust_N, torque_Nm, q_C, srp)

    k1 = f(tau, X)
    k2 = f(tau + 0.5 * h, X + 0.5 * h * k1)
    k3 = f(tau + 0.5 * h, X + 0.5 * h * k2)
    k4 = f(tau + h, X + h * k3)
    return X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
