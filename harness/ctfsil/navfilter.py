"""The independent Python navigation filter (docs/navigation.md §3), its parameters and a
measurement generator (docs/navigation.md §2).

Written from docs/navigation.md and docs/model.md alone, not from the flight filter: it is the
reference the flight filter (fsw/core/ctf_nav.h) is compared with (docs/navigation.md §4).

* `NavParams.from_scenario`: the filter's constants in model units from a scenario's
  `sensors` and `nav` sections (docs/navigation.md §3.5 defaults, the unit conversions of
  §2 and §3.3).
* `design_deriv`: the design model g(xi) of §3.3, complex-safe (the Jacobian is taken by
  complex-step differentiation, `design_jacobian`): the plant's equations (docs/model.md §3)
  without SRP, the assumed Debye length for the held charges, plus the empirical
  accelerations a (first-order Gauss-Markov).
* `run_filter`: the filter over a sequence of `NavInput` records, vectorised over R
  independent runs that share the time grid (the Monte Carlo of docs/navigation.md §4).
* `generate_measurements`: the sensors of §2 (the counter-based random numbers, epochs,
  latency, dropout) applied to a truth trajectory.

Units are the model's (docs/model.md §1): lengths / l, rates / (l omega), tau = omega t.
Filter state xi = [X (12); a (6)]; the full state [xi; c] adds the clone c of
[x y z x' y' z'] taken at an OD epoch (stochastic cloning, §3.1). P is kept scaled,
P = D^-1 P_phys D^-1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from . import model
from .scenario import NX, Scenario

__all__ = [
    "NXI", "NFULL", "CLONE_IDX", "GROUPS", "GROUP_M", "GROUP_ID", "VALID_BITS",
    "STATUS_NONE", "STATUS_ACCEPTED", "STATUS_REJECTED", "STATUS_UNMATCHED",
    "SensorGroup", "SensorsConfig", "NavConfig", "NavParams", "NavInput", "NavResult",
    "sensors_config", "nav_config", "component_units", "design_deriv", "design_jacobian",
    "central_jacobian", "rk4_design", "process_noise", "run_filter", "splitmix64",
    "uniform", "normal", "generate_measurements", "simulate_truth", "hold_law", "NEES_BAND_12",
]

Array = NDArray[np.float64]

NXI = 18  # filter state xi = [X; a] (docs/navigation.md §3.1)
NA = 6  # empirical accelerations
NC = 6  # clone of x y z x' y' z'
NFULL = NXI + NC
CLONE_IDX = (0, 1, 2, 6, 7, 8)
GROUPS = ("od", "range", "angles")  # the update order of §3.4
GROUP_M = (6, 1, 2)
GROUP_ID = (1, 2, 3)  # the group ids of the random numbers (docs/navigation.md §1, §2)
VALID_BITS = (1, 2, 4)  # state_t VALID_OD, VALID_RANGE, VALID_ANGLES
Z_SLICES = (slice(0, 6), slice(6, 7), slice(7, 9))  # each group's part of innov[9]
STATUS_NONE, STATUS_ACCEPTED, STATUS_REJECTED, STATUS_UNMATCHED = 0, 1, 2, 3
MAX_SUBSTEPS = 64  # §3.3: more re-initialises the filter
NEES_BAND_12 = (4.404, 23.337)  # chi-square(12) 95 % interval (docs/navigation.md §4)
# complex-step increment relative to each component's scale D: no cancellation, so any
# small value gives the derivative to rounding; 1e-20 D keeps far from underflow
CSTEP_REL = 1e-20


# --- configuration (physical units, as in the scenario file) ------------------------------------


@dataclass(frozen=True)
class SensorGroup:
    """One sensor group of the `sensors` section (docs/navigation.md §2), physical units."""

    enabled: bool
    sigma: tuple[float, ...]
    bias: tuple[float, ...]
    interval_s: float
    latency_s: float
    dropout: float


@dataclass(frozen=True)
class SensorsConfig:
    seed: int
    od: SensorGroup
    range: SensorGroup
    angles: SensorGroup

    def groups(self) -> tuple[SensorGroup, SensorGroup, SensorGroup]:
        return (self.od, self.range, self.angles)


@dataclass(frozen=True)
class NavConfig:
    """The `nav` section (docs/navigation.md §3.5), physical units: p0_sigma m x3, rad x2, m;
    m/s x3, rad/s x2, m/s; then the accelerations (m/s^2, rad/s^2); q in m^2/s^3 (rad^2/s^3
    for the angles); bias_sigma of the 9 measured components (m, m/s, m, rad)."""

    p0_sigma: tuple[float, ...]
    tau_a_s: float
    sigma_a: tuple[float, ...]
    q: tuple[float, ...]
    bias_sigma: tuple[float, ...]
    gate: tuple[float, float, float]
    reject_hold: int
    reject_safe: int


# docs/navigation.md §1 table and §2 (sensor defaults), §3.5 (nav defaults)
_SIGMA_A_DEFAULT = (7.6e-8, 7.6e-8, 7.6e-8, 1.2e-9, 1.2e-9, 4e-8)
# tau_a = 2 / (ws^2 T_od) of the default scenario, 4 digits (docs/navigation.md §3.5 table)
_TAU_A_DEFAULT = 3.816e6
_P0_DEFAULT = (1e3, 1e3, 1e3, 1e-3, 1e-3, 0.01, 1e-3, 1e-3, 1e-3, 1e-6, 1e-6, 1e-3)
# q is not given on the page ("see ctf-gen"): the ground tool's defaults (white acceleration
# densities, m^2/s^3 and rad^2/s^3); tests/py/test_navfilter_params.py checks them against
# the ground tool's dump when it is built
_Q_DEFAULT = (1e-14, 1e-14, 1e-14, 1e-22, 1e-22, 1e-15)
_GATE_DEFAULT = (22.458, 10.828, 13.816)  # chi-square 99.9 % points for m = 6, 1, 2
_REJECT_HOLD_DEFAULT = 30
_REJECT_SAFE_DEFAULT = 360


def _get(d: Mapping[str, Any] | None, key: str, default: Any) -> Any:
    if d is None or key not in d:
        return default
    return d[key]


def _group(d: Mapping[str, Any] | None, m: int, sigma: Sequence[float], interval_s: float,
           latency_s: float) -> SensorGroup:
    return SensorGroup(enabled=bool(_get(d, "enabled", True)),
                       sigma=tuple(float(v) for v in _get(d, "sigma", sigma))[:m],
                       bias=tuple(float(v) for v in _get(d, "bias", [0.0] * m))[:m],
                       interval_s=float(_get(d, "interval_s", interval_s)),
                       latency_s=float(_get(d, "latency_s", latency_s)),
                       dropout=float(_get(d, "dropout", 0.0)))


def sensors_config(doc: Mapping[str, Any] | None, period_s: float) -> SensorsConfig:
    """The `sensors` section (a JSON object as in docs/navigation.md §2) with its defaults;
    range and angles default to one control period."""
    return SensorsConfig(
        seed=int(_get(doc, "seed", 1)),
        od=_group(_get(doc, "od", None), 6, (100.0,) * 3 + (1e-3,) * 3, 86400.0, 14400.0),
        range=_group(_get(doc, "range", None), 1, (0.01,), period_s, 0.0),
        angles=_group(_get(doc, "angles", None), 2, (3e-5, 3e-5), period_s, 0.0))


def nav_config(doc: Mapping[str, Any] | None) -> NavConfig:
    """The `nav` section (docs/navigation.md §3.5) with its defaults; the accelerations'
    p0_sigma default to sigma_a (their steady state)."""
    sigma_a = tuple(float(v) for v in _get(doc, "sigma_a", _SIGMA_A_DEFAULT))
    p0 = tuple(float(v) for v in _get(doc, "p0_sigma", _P0_DEFAULT + sigma_a))
    return NavConfig(p0_sigma=p0, tau_a_s=float(_get(doc, "tau_a_s", _TAU_A_DEFAULT)),
                     sigma_a=sigma_a,
                     q=tuple(float(v) for v in _get(doc, "q", _Q_DEFAULT)),
                     bias_sigma=tuple(float(v) for v in _get(doc, "bias_sigma", [0.0] * 9)),
                     gate=tuple(float(v) for v in _get(doc, "gate", _GATE_DEFAULT)),  # type: ignore[arg-type]
                     reject_hold=int(_get(doc, "reject_hold", _REJECT_HOLD_DEFAULT)),
                     reject_safe=int(_get(doc, "reject_safe", _REJECT_SAFE_DEFAULT)))


def _section(s: Any, name: str) -> Any:
    """A scenario's parsed section (an attribute) or None."""
    return getattr(s, name, None)


def _as_mapping(obj: Any) -> Mapping[str, Any] | None:
    """A section given as a mapping or as a dataclass-like object (its attributes)."""
    if obj is None or isinstance(obj, Mapping):
        return obj
    if hasattr(obj, "__dataclass_fields__"):
        return {k: _as_mapping(getattr(obj, k)) if hasattr(getattr(obj, k), "__dataclass_fields__")
                else getattr(obj, k) for k in obj.__dataclass_fields__}
    return None


def component_units(l_m: float, omega: float) -> tuple[Array, Array]:
    """c of each state component X (12) and of each acceleration a (6) (docs/navigation.md
    §2): X / c is model units; l for x y z eps, 1 for the angles; times omega for the rates,
    omega^2 for the accelerations."""
    pos = np.array([l_m, l_m, l_m, 1.0, 1.0, l_m])
    return np.r_[pos, pos * omega], pos * omega**2


# --- the parameters in model units --------------------------------------------------------------


@dataclass(frozen=True)
class NavParams:
    """Every constant the filter uses, in model units (docs/navigation.md §3.5)."""

    # the design model (docs/model.md §3, §4): nominal masses, assumed Debye length, no SRP
    nu: float
    l: float
    omega: float
    m: float
    b: float
    kc: float
    debye: float
    T: float  # control period [tau]
    x0: tuple[float, ...]  # the table's nominal initial state X0 (12)
    D: tuple[float, ...]  # scales (24): p0_sigma (18) and the clone's (6)
    tau_a: float
    sigma_a: tuple[float, ...]  # (6) model units
    q: tuple[float, ...]  # (6) white acceleration densities, model units
    r_sigma: tuple[float, ...]  # (9) sqrt(sigma^2 + bias_sigma^2) / c: R's diagonal, rooted
    sensor_sigma: tuple[float, ...]  # (9) sigma / c (the table's sensor sigmas)
    bias_sigma: tuple[float, ...]  # (9) bias_sigma / c (the filter's assumed bias sigmas)
    sensor_bias: tuple[float, ...]  # (9) bias / c
    gate: tuple[float, float, float]
    enabled: tuple[bool, bool, bool]
    interval_steps: tuple[int, int, int]
    latency_steps: tuple[int, int, int]
    dropout: tuple[float, float, float]
    seed: int
    T_od: float  # OD interval [tau]
    latency: tuple[float, float, float]  # [tau]
    reject_hold: int
    reject_safe: int

    @classmethod
    def from_scenario(cls, s: Scenario, sensors: Mapping[str, Any] | Any = None,
                      nav: Mapping[str, Any] | Any = None) -> "NavParams":
        """From the scenario's nominal values (what the ground tool puts in the table: m1,
        m2, control.debye_m, control.period_s, initial) and its `sensors` and `nav` sections:
        the loader's parsed sections (ctfsil.scenario, with config/ctf_nav_defaults.h for
        absent keys), or, when given here, mappings in the file's format whose absent keys
        take docs/navigation.md's defaults (the synthetic cases of the tests)."""
        sec_s = _as_mapping(sensors if sensors is not None else _section(s, "sensors"))
        sec_n = _as_mapping(nav if nav is not None else _section(s, "nav"))
        period_s = s.control.period_s
        sc = sensors_config(sec_s, period_s)
        nc = nav_config(sec_n)
        return cls.from_configs(s, sc, nc)

    @classmethod
    def from_configs(cls, s: Scenario, sc: SensorsConfig, nc: NavConfig) -> "NavParams":
        l, w = s.l_m, s.omega
        m = s.m1 + s.m2
        cX, ca = component_units(l, w)
        p0 = np.asarray(nc.p0_sigma, float)
        D18 = np.r_[p0[:12] / cX, p0[12:] / ca]
        D = np.r_[D18, D18[list(CLONE_IDX)]]
        cz = np.r_[cX[list(CLONE_IDX)], l, 1.0, 1.0]  # OD 6, range (eps), angles
        sig = np.concatenate([np.asarray(g.sigma, float) for g in sc.groups()])
        bias = np.concatenate([np.asarray(g.bias, float) for g in sc.groups()])
        bsig = np.asarray(nc.bias_sigma, float)
        pos_c = np.array([l, l, l, 1.0, 1.0, l])
        q_nd = np.asarray(nc.q, float) / (pos_c**2 * w**3)
        period_tau = s.control.period_s * w
        p = model.PlantParams(nu=s.nu, l=l, omega=w, omega_B=s.omega_B, m1=s.m1, m2=s.m2,
                              kc=s.kc, debye=s.control.debye_m, srp_enabled=False)
        x0 = model.initial_state(p, s)
        per = s.control.period_s
        return cls(
            nu=s.nu, l=l, omega=w, m=m, b=s.m1 * s.m2 / (m * m), kc=s.kc,
            debye=s.control.debye_m, T=period_tau, x0=tuple(float(v) for v in x0),
            D=tuple(float(v) for v in D), tau_a=nc.tau_a_s * w,
            sigma_a=tuple(float(v) for v in np.asarray(nc.sigma_a, float) / ca),
            q=tuple(float(v) for v in q_nd),
            r_sigma=tuple(float(v) for v in np.sqrt(sig**2 + bsig**2) / cz),
            sensor_sigma=tuple(float(v) for v in sig / cz),
            bias_sigma=tuple(float(v) for v in bsig / cz),
            sensor_bias=tuple(float(v) for v in bias / cz),
            gate=nc.gate, enabled=tuple(g.enabled for g in sc.groups()),  # type: ignore[arg-type]
            interval_steps=tuple(int(round(g.interval_s / per)) for g in sc.groups()),  # type: ignore[arg-type]
            latency_steps=tuple(int(round(g.latency_s / per)) for g in sc.groups()),  # type: ignore[arg-type]
            dropout=tuple(g.dropout for g in sc.groups()),  # type: ignore[arg-type]
            seed=sc.seed, T_od=sc.od.interval_s * w,
            latency=tuple(g.latency_s * w for g in sc.groups()),  # type: ignore[arg-type]
            reject_hold=nc.reject_hold, reject_safe=nc.reject_safe)

    def with_(self, **kw: Any) -> "NavParams":
        return replace(self, **kw)


# --- the design model (docs/navigation.md §3.3, docs/model.md §3) -------------------------------


def design_deriv(p: NavParams, xi: NDArray[Any], thrust_N: NDArray[Any],
                 torque_Nm: NDArray[Any], q_C: NDArray[Any]) -> NDArray[Any]:
    """g(xi) = [f(X) + B(X) U(X) + [0 (6); a]; -a / tau_a] (docs/navigation.md §3.3 step 1).

    xi (..., 18), real or complex (only complex-analytic operations, so that complex-step
    differentiation is exact); commands broadcast against xi[..., 0]: thrust (..., 3) [N],
    torques (..., 2) [N m], charges (..., 2) [C]. The rows are those of docs/model.md §3
    without SRP (d = 0); U6 is the Coulomb force of the held charges at the current
    separation with the assumed Debye length (docs/model.md §4), so it varies with
    eps inside the period.
    """
    nu = p.nu
    x, y, z, al, be, eps = (xi[..., i] for i in range(6))
    xp, yp, zp, ap, bp, ep = (xi[..., i] for i in range(6, 12))
    a = xi[..., 12:18]
    sa, ca, sb, cb = np.sin(al), np.cos(al), np.sin(be), np.cos(be)
    # tether frame (docs/model.md §1)
    u1 = (cb * ca, cb * sa, sb)
    u2 = (-sa, ca, 0.0 * sa)
    u3 = (-sb * ca, -sb * sa, cb)
    R1 = (1.0 + x, y, z)
    R2 = (x, y, z)
    r1sq = R1[0] * R1[0] + R1[1] * R1[1] + R1[2] * R1[2]
    r2sq = x * x + y * y + z * z
    r1 = np.sqrt(r1sq)
    r2 = np.sqrt(r2sq)
    r1_3, r2_3 = r1sq * r1, r2sq * r2
    r1_5, r2_5 = r1_3 * r1sq, r2_3 * r2sq
    d11 = R1[0] * u1[0] + R1[1] * u1[1] + R1[2] * u1[2]
    d21 = R2[0] * u1[0] + R2[1] * u1[1] + R2[2] * u1[2]
    d12 = R1[0] * u2[0] + R1[1] * u2[1]
    d22 = R2[0] * u2[0] + R2[1] * u2[1]
    d13 = R1[0] * u3[0] + R1[1] * u3[1] + R1[2] * u3[2]
    d23 = R2[0] * u3[0] + R2[1] * u3[1] + R2[2] * u3[2]
    c1, c2 = d11 / r1, d21 / r2
    P2_1, P2_2 = 0.5 * (3.0 * c1 * c1 - 1.0), 0.5 * (3.0 * c2 * c2 - 1.0)
    S2_1, S2_2 = 1.5 * (5.0 * c1 * c1 - 1.0), 1.5 * (5.0 * c2 * c2 - 1.0)
    k1, k2 = (1.0 - nu) / r1_5, nu / r2_5
    be2 = p.b * eps * eps
    G = [k1 * (3.0 * d11 * u1[i] - R1[i] * S2_1) + k2 * (3.0 * d21 * u1[i] - R2[i] * S2_2)
         for i in range(3)]
    # inputs (docs/model.md §3.1, §4): thrust, torques and the Coulomb force of the charges
    mw2 = p.m * p.omega**2
    T = np.asarray(thrust_N)
    M = np.asarray(torque_Nm)
    q = np.asarray(q_C)
    Ld = eps * p.l
    rD = Ld / p.debye
    TL = p.kc * q[..., 0] * q[..., 1] * np.exp(-rD) / (Ld * Ld) * (1.0 + rD)
    U1, U2, U3 = (T[..., i] / (mw2 * p.l) for i in range(3))
    U4 = M[..., 0] / (p.b * mw2)
    U5 = M[..., 1] / (p.b * mw2)
    U6 = TL / (p.b * mw2 * p.l)
    el2 = Ld * Ld
    one_a = 1.0 + ap
    out = np.empty(np.broadcast_shapes(xi.shape, np.shape(TL) + (NXI,)),
                   dtype=np.result_type(xi, T, q, float))
    out[..., 0:6] = xi[..., 6:12]
    out[..., 6] = (2.0 * yp + (1.0 - nu + x) - (1.0 - nu) * (1.0 + x) / r1_3 - nu * x / r2_3
                   + be2 * G[0] + U1 + a[..., 0])
    out[..., 7] = (-2.0 * xp + y - (1.0 - nu) * y / r1_3 - nu * y / r2_3 + be2 * G[1] + U2
                   + a[..., 1])
    out[..., 8] = -(1.0 - nu) * z / r1_3 - nu * z / r2_3 + be2 * G[2] + U3 + a[..., 2]
    out[..., 9] = (2.0 * one_a * bp * np.tan(be) - (2.0 * ep / eps) * one_a
                   + (3.0 / cb) * (k1 * d11 * d12 + k2 * d21 * d22)
                   + U4 / (el2 * cb * cb) + a[..., 3])
    out[..., 10] = (-(2.0 * ep / eps) * bp - one_a * one_a * sb * cb
                    + 3.0 * (k1 * d11 * d13 + k2 * d21 * d23) + U5 / el2 + a[..., 4])
    out[..., 11] = (eps * (bp * bp + one_a * one_a * cb * cb)
                    + 2.0 * eps * ((1.0 - nu) * P2_1 / r1_3 + nu * P2_2 / r2_3) + U6
                    + a[..., 5])
    out[..., 12:18] = -a / p.tau_a
    return out


def design_jacobian(p: NavParams, xi: Array, thrust_N: Array, torque_Nm: Array,
                    q_C: Array) -> Array:
    """J = dg/dxi (..., 18, 18) by complex-step differentiation: J[:, j] = Im g(xi + i h_j
    e_j) / h_j, exact to rounding for any small h_j (no difference is taken), h_j = 1e-20 D_j.
    The 18 perturbed copies are evaluated at once."""
    D = np.asarray(p.D[:NXI])
    h = CSTEP_REL * D
    xc = xi[..., None, :].astype(complex) + 1j * np.diag(h)  # (..., 18 (j), 18)
    g = design_deriv(p, xc, thrust_N[..., None, :], torque_Nm[..., None, :], q_C[..., None, :])
    return np.swapaxes(g.imag / h[:, None], -1, -2)


def central_jacobian(p: NavParams, xi: Array, thrust_N: Array, torque_Nm: Array,
                     q_C: Array, rel: float = 1e-5) -> Array:
    """J by central differences with steps rel * D_j (the check of the complex step)."""
    D = np.asarray(p.D[:NXI])
    J = np.empty(xi.shape[:-1] + (NXI, NXI))
    for j in range(NXI):
        e = np.zeros(NXI)
        e[j] = rel * D[j]
        gp = design_deriv(p, xi + e, thrust_N, torque_Nm, q_C)
        gm = design_deriv(p, xi - e, thrust_N, torque_Nm, q_C)
        J[..., :, j] = (gp - gm) / (2.0 * rel * D[j])
    return J


def rk4_design(p: NavParams, xi: Array, h: float, thrust_N: Array, torque_Nm: Array,
               q_C: Array) -> Array:
    """One RK4 step of h on xi' = g(xi), the commands held (§3.3 step 1)."""
    k1 = design_deriv(p, xi, thrust_N, torque_Nm, q_C)
    k2 = design_deriv(p, xi + 0.5 * h * k1, thrust_N, torque_Nm, q_C)
    k3 = design_deriv(p, xi + 0.5 * h * k2, thrust_N, torque_Nm, q_C)
    k4 = design_deriv(p, xi + h * k3, thrust_N, torque_Nm, q_C)
    return xi + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def process_noise(p: NavParams, h: float) -> Array:
    """Qd of one substep (18 x 18), physical model units (§3.3 step 3): white acceleration
    noise of density q_i on each (position, rate) pair, the Gauss-Markov driving noise
    sigma_a^2 (1 - exp(-2 h / tau_a)) on each a_i."""
    Q = np.zeros((NXI, NXI))
    q = np.asarray(p.q)
    sa = np.asarray(p.sigma_a)
    for i in range(NA):
        Q[i, i] += q[i] * h**3 / 3.0
        Q[i, 6 + i] += q[i] * h**2 / 2.0
        Q[6 + i, i] += q[i] * h**2 / 2.0
        Q[6 + i, 6 + i] += q[i] * h
        Q[12 + i, 12 + i] += sa[i] ** 2 * (1.0 - math.exp(-2.0 * h / p.tau_a))
    return Q


# --- the filter (docs/navigation.md §3.2-§3.4) --------------------------------------------------


@dataclass
class NavInput:
    """The filter's input per control step k = 0..K-1, for R runs on one time grid.

    tau (K,); valid (R, K) VALID_* bits; per group the epoch and values as in state_t
    (od_tau, od (R, K, 6), range_tau, range_eps, angles_tau, angles (R, K, 2)); and the
    command held over (tau_{k-1}, tau_k]: the one the flight software sent at step k - 1
    (thrust_N (R, K, 3), torque_Nm (R, K, 2), q_C (R, K, 2); row 0 is not used).
    """

    tau: Array
    valid: NDArray[np.int64]
    od_tau: Array
    od: Array
    range_tau: Array
    range_eps: Array
    angles_tau: Array
    angles: Array
    thrust_N: Array
    torque_Nm: Array
    q_C: Array

    def __post_init__(self) -> None:
        self.tau = np.asarray(self.tau, float)
        K = self.tau.shape[0]
        one = np.asarray(self.valid).ndim == 1
        for name, width in (("valid", 0), ("od_tau", 0), ("od", 6), ("range_tau", 0),
                            ("range_eps", 0), ("angles_tau", 0), ("angles", 2),
                            ("thrust_N", 3), ("torque_Nm", 2), ("q_C", 2)):
            v = np.asarray(getattr(self, name))
            v = v.astype(np.int64) if name == "valid" else v.astype(float)
            if one:
                v = v[None]
            want = (K,) if width == 0 else (K, width)
            if v.shape[1:] != want:
                raise ValueError(f"NavInput.{name}: shape {v.shape}, expected (R,) + {want}")
            setattr(self, name, v)

    @property
    def runs(self) -> int:
        return int(self.valid.shape[0])


@dataclass
class NavResult:
    """Per step, after the updates: xhat (R, K, 18), the scaled covariance's diagonal pdiag
    (R, K, 18) (and P (R, K, 18, 18) when kept), D (24), per group status (R, K, 3), NIS
    (R, K, 3; NaN without an update), innovations and their sigmas (R, K, 9, model units;
    NaN without an update), the consecutive-rejection counters (R, K, 3), resets (R, K), NEES
    of the 12 physical states (R, K) when a truth was given, and the covariance P_12
    (scaled) at the steps asked for."""

    tau: Array
    xhat: Array
    pdiag: Array
    D: Array
    status: NDArray[np.int8]
    nis: Array
    innov: Array
    innov_sigma: Array
    reject_run: NDArray[np.int64]
    resets: NDArray[np.int64]
    accepted: NDArray[np.int64]  # (R, 3) totals
    rejected: NDArray[np.int64]
    unmatched: NDArray[np.int64]
    P: Array | None = None
    nees: Array | None = None
    cov_at: dict[int, Array] = field(default_factory=dict)

    def sigma_phys(self) -> Array:
        """1-sigma of each xi component in model units (R, K, 18)."""
        return np.sqrt(self.pdiag) * self.D[:NXI]


def _init_state(p: NavParams, R: int) -> tuple[Array, Array]:
    """§3.2 with docs/navigation.md §3.7: xi = [X0; 0], P = I over all 24 components (the
    clone block is not read before a clone overwrites it)."""
    xi = np.zeros((R, NFULL))
    xi[:, :NX] = np.asarray(p.x0)
    P = np.broadcast_to(np.eye(NFULL), (R, NFULL, NFULL)).copy()
    return xi, P


def _cholesky(C: Array) -> tuple[Array, Array]:
    """Batched Cholesky factors and, per run, whether C was positive definite (a failed
    run gets the identity, its update is not applied and the filter restarts, §3.7)."""
    try:
        return np.linalg.cholesky(C), np.ones(C.shape[0], bool)
    except np.linalg.LinAlgError:
        L = np.broadcast_to(np.eye(C.shape[-1]), C.shape).copy()
        ok = np.zeros(C.shape[0], bool)
        for i in range(C.shape[0]):
            try:
                L[i] = np.linalg.cholesky(C[i])
                ok[i] = True
            except np.linalg.LinAlgError:
                pass
        return L, ok


def _update_group(p: NavParams, g: int, xi: Array, P: Array, active: Array, z: Array,
                  zhat: Array, Hs: Array
                  ) -> tuple[Array, Array, Array, Array, Array, Array, Array]:
    """One group's update (§3.4) on every run where `active`; the gate decides per run.
    Returns xi, P, accepted (R,), nis (R,), r (R, m), sqrt(diag C) (R, m), and per run
    whether C was positive definite."""
    m = GROUP_M[g]
    sl = Z_SLICES[g]
    Rm = np.diag(np.asarray(p.r_sigma[sl]) ** 2)
    D = np.asarray(p.D)
    r = z - zhat
    PHt = P @ np.swapaxes(Hs, -1, -2)  # (R, N, m)
    C = Hs @ PHt + Rm
    L, pd = _cholesky(C)
    w = np.linalg.solve(L, r[..., None])[..., 0]
    nis = np.sum(w * w, axis=-1)
    acc = active & pd & (nis <= p.gate[g])
    Linv = np.linalg.solve(L, np.broadcast_to(np.eye(m), C.shape))
    Cinv = np.swapaxes(Linv, -1, -2) @ Linv
    K = PHt @ Cinv  # (R, N, m)
    dxi = D * np.einsum("rnm,rm->rn", K, r)
    IKH = np.eye(NFULL) - K @ Hs
    Pn = IKH @ P @ np.swapaxes(IKH, -1, -2) + K @ Rm @ np.swapaxes(K, -1, -2)
    Pn = 0.5 * (Pn + np.swapaxes(Pn, -1, -2))
    xi = np.where(acc[:, None], xi + dxi, xi)
    P = np.where(acc[:, None, None], Pn, P)
    sd = np.sqrt(np.abs(np.diagonal(C, axis1=-2, axis2=-1)))
    return xi, P, acc, nis, r, sd, pd | ~active


def run_filter(p: NavParams, inp: NavInput, *, truth: Array | None = None,
               store_cov: bool = False, cov_steps: Sequence[int] = ()) -> NavResult:
    """The filter of docs/navigation.md §3 over the records of `inp` (every record is an
    accepted measured state). truth (R, K, 12) or (K, 12): NEES per step (§4)."""
    tau = inp.tau
    K = tau.shape[0]
    R = inp.runs
    D = np.asarray(p.D)
    D18 = D[:NXI]
    Dinv_outer = 1.0 / np.outer(D18, D18)
    I18 = np.eye(NXI)
    out_x = np.empty((R, K, NXI))
    out_pd = np.empty((R, K, NXI))
    out_P = np.empty((R, K, NXI, NXI)) if store_cov else None
    status = np.zeros((R, K, 3), dtype=np.int8)
    nis_o = np.full((R, K, 3), np.nan)
    inn = np.full((R, K, 9), np.nan)
    inn_sd = np.full((R, K, 9), np.nan)
    rej_o = np.zeros((R, K, 3), dtype=np.int64)
    resets_o = np.zeros((R, K), dtype=np.int64)
    accepted = np.zeros((R, 3), dtype=np.int64)
    rejected = np.zeros((R, 3), dtype=np.int64)
    unmatched = np.zeros((R, 3), dtype=np.int64)
    nees = None
    if truth is not None:
        tr = np.asarray(truth, float)
        tr = tr[None] if tr.ndim == 2 else tr
        nees = np.empty((R, K))
    cov_at: dict[int, Array] = {}
    cov_set = set(int(k) for k in cov_steps)

    xi, P = _init_state(p, R)
    has_clone = np.zeros(R, bool)
    clone_tau = np.zeros(R)
    restart = np.zeros(R, bool)  # a numeric failure at the previous step (§3.7)
    counters = np.zeros((R, 3), dtype=np.int64)
    resets = np.zeros(R, dtype=np.int64)
    Qd_cache: dict[float, Array] = {}
    for k in range(K):
        if k > 0:
            delta = float(tau[k] - tau[k - 1])
            ns = max(1, int(math.ceil(delta / p.T - 1e-9)))  # §3.3, §3.7
            if ns > MAX_SUBSTEPS:  # §3.3: too long a gap re-initialises (§3.2)
                restart[:] = True
            elif not restart.all():
                h = delta / ns
                if h not in Qd_cache:
                    Qd_cache[h] = process_noise(p, h) * Dinv_outer
                Qs = Qd_cache[h]
                cmd = (inp.thrust_N[:, k], inp.torque_Nm[:, k], inp.q_C[:, k])
                with np.errstate(all="ignore"):  # a failing run is caught below (§3.7)
                    for _ in range(ns):
                        x18 = xi[:, :NXI]
                        J = design_jacobian(p, x18, *cmd)
                        A = J * (D18[None, :] / D18[:, None]) * h  # J_s h, J_s = D^-1 J D
                        Phi = I18 + A + 0.5 * (A @ A)
                        xi = xi.copy()
                        xi[:, :NXI] = rk4_design(p, x18, h, *cmd)
                        Pn = P.copy()
                        Pn[:, :NXI, :NXI] = (Phi @ P[:, :NXI, :NXI] @ np.swapaxes(Phi, -1, -2)
                                             + Qs)
                        Pn[:, :NXI, NXI:] = Phi @ P[:, :NXI, NXI:]
                        Pn[:, NXI:, :NXI] = np.swapaxes(Pn[:, :NXI, NXI:], -1, -2)
                        P = Pn
            if restart.any():  # §3.2 again, without the prediction; counted as a reset
                x0, P0 = _init_state(p, 1)
                xi = np.where(restart[:, None], x0, xi)
                P = np.where(restart[:, None, None], P0, P)
                has_clone = has_clone & ~restart
                resets += restart
                restart[:] = False
        # clone at an OD epoch (§3.4), after the prediction and before the updates
        if p.T_od > 0.0:
            j = round(float(tau[k]) / p.T_od)
            if abs(float(tau[k]) - j * p.T_od) <= 0.5 * p.T:
                sel = list(CLONE_IDX)
                xi = xi.copy()
                xi[:, NXI:] = xi[:, sel]
                P = P.copy()
                P[:, NXI:, :] = P[:, sel, :]
                P[:, :, NXI:] = P[:, :, sel]
                has_clone[:] = True
                clone_tau[:] = float(tau[k])
        tk = float(tau[k])
        for g in range(3):
            v = (inp.valid[:, k] & VALID_BITS[g]) != 0
            if not v.any():
                continue
            m = GROUP_M[g]
            Hs = np.zeros((R, m, NFULL))
            if g == 0:
                matched = has_clone & (np.abs(clone_tau - inp.od_tau[:, k]) <= 0.5 * p.T)
                um = v & ~matched
                unmatched[:, 0] += um
                status[:, k, 0] = np.where(um, STATUS_UNMATCHED, status[:, k, 0])
                active = v & matched
                z = inp.od[:, k]
                zhat = xi[:, NXI:]
                for c in range(NC):
                    Hs[:, c, NXI + c] = D[NXI + c]
            else:
                # §3.7: the epoch must lie within [-T/2, latency_max + T/2] of tau_k, else
                # the measurement is dropped as unmatched; a negative dl is taken as 0
                dl = tk - (inp.range_tau[:, k] if g == 1 else inp.angles_tau[:, k])
                ok = (dl >= -0.5 * p.T) & (dl <= p.latency[g] + 0.5 * p.T)
                um = v & ~ok
                unmatched[:, g] += um
                status[:, k, g] = np.where(um, STATUS_UNMATCHED, status[:, k, g])
                active = v & ok
                dl = np.maximum(dl, 0.0)
            if g == 1:
                z = inp.range_eps[:, k][:, None]
                zhat = (xi[:, 5] - dl * xi[:, 11])[:, None]
                Hs[:, 0, 5] = D[5]
                Hs[:, 0, 11] = -dl * D[11]
            elif g == 2:
                z = inp.angles[:, k]
                zhat = np.stack([xi[:, 3] - dl * xi[:, 9], xi[:, 4] - dl * xi[:, 10]], axis=-1)
                Hs[:, 0, 3] = D[3]
                Hs[:, 0, 9] = -dl * D[9]
                Hs[:, 1, 4] = D[4]
                Hs[:, 1, 10] = -dl * D[10]
            if not active.any():
                continue
            xi, P, acc, nis, r, sd, pd = _update_group(p, g, xi, P, active, z, zhat, Hs)
            restart |= ~pd
            rej = active & ~acc
            accepted[:, g] += acc
            rejected[:, g] += rej
            status[:, k, g] = np.where(acc, STATUS_ACCEPTED,
                                       np.where(rej, STATUS_REJECTED, status[:, k, g]))
            nis_o[:, k, g] = np.where(active, nis, np.nan)
            inn[:, k, Z_SLICES[g]] = np.where(active[:, None], r, np.nan)
            inn_sd[:, k, Z_SLICES[g]] = np.where(active[:, None], sd, np.nan)
            counters[:, g] = np.where(acc, 0, counters[:, g] + rej)
            # persistent rejection (§3.4): the scaled initial uncertainty added once, when
            # the counter reaches reject_hold
            bump = rej & (counters[:, g] == p.reject_hold)
            if bump.any():
                P = P.copy()
                P[bump, :NXI, :NXI] += I18
        # a numeric failure (§3.7): a non-finite state or covariance, or the design model's
        # domain (eps > 0) left; the filter starts again at the next step
        restart |= ~(np.all(np.isfinite(xi), axis=1) & np.all(np.isfinite(P), axis=(1, 2))
                     & (xi[:, 5] > 0.0))
        out_x[:, k] = xi[:, :NXI]
        out_pd[:, k] = np.diagonal(P[:, :NXI, :NXI], axis1=-2, axis2=-1)
        if out_P is not None:
            out_P[:, k] = P[:, :NXI, :NXI]
        if k in cov_set:
            cov_at[k] = P[:, :NX, :NX].copy()
        rej_o[:, k] = counters
        resets_o[:, k] = resets
        if nees is not None:
            e = (xi[:, :NX] - tr[:, k]) / D[:NX]
            Pe = np.linalg.solve(P[:, :NX, :NX], e[..., None])[..., 0]
            nees[:, k] = np.einsum("ri,ri->r", e, Pe)
    return NavResult(tau=tau, xhat=out_x, pdiag=out_pd, D=D, status=status, nis=nis_o,
                     innov=inn, innov_sigma=inn_sd, reject_run=rej_o, resets=resets_o,
                     accepted=accepted, rejected=rejected, unmatched=unmatched, P=out_P,
                     nees=nees, cov_at=cov_at)


# --- the sensors (docs/navigation.md §2) --------------------------------------------------------

_U64 = np.uint64


def splitmix64(z: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """SplitMix64's finaliser on uint64 arrays (docs/navigation.md §2, arithmetic mod 2^64)."""
    with np.errstate(over="ignore"):
        z = np.asarray(z, dtype=_U64) + _U64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> _U64(30))) * _U64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> _U64(27))) * _U64(0x94D049BB133111EB)
        return z ^ (z >> _U64(31))


def _key(seed: Any, g: Any, k: Any, j: Any) -> NDArray[np.uint64]:
    s, gg, kk, jj = (np.asarray(v).astype(_U64) for v in (seed, g, k, j))
    return splitmix64(splitmix64(splitmix64(splitmix64(s) ^ gg) ^ kk) ^ jj)


def uniform(seed: Any, g: Any, k: Any, j: Any) -> Array:
    """uniform(seed, g, k, j) in (0, 1) (docs/navigation.md §2), broadcast over the arguments."""
    return ((_key(seed, g, k, j) >> _U64(11)).astype(np.float64) + 0.5) * 2.0**-53


def normal(seed: Any, g: Any, k: Any, j: Any) -> Array:
    """normal(seed, g, k, j) (Box-Muller of two uniforms, docs/navigation.md §2)."""
    jj = np.asarray(j).astype(np.int64)
    u1 = uniform(seed, g, k, 2 * jj)
    u2 = uniform(seed, g, k, 2 * jj + 1)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * math.pi * u2)


def generate_measurements(p: NavParams, tau: Array, X: Array, seeds: Sequence[int] | None,
                          thrust_N: Array, torque_Nm: Array, q_C: Array) -> NavInput:
    """The records the flight software would receive (docs/navigation.md §2) for the truth
    X (R, K, 12) at the start of each step k: group g measures at k mod N_g = 0, the value
    h(X_k) + (bias + sigma n) / c, delivered in record k + L_g with its epoch tau_k, lost when
    uniform(seed, g, k, 1000) < dropout. seeds (R,) (default: the scenario's, for every run);
    the commands (R, K, ...) as in NavInput (the one held over the interval ending at tau_k)."""
    X = np.asarray(X, float)
    X = X[None] if X.ndim == 2 else X
    R, K = X.shape[:2]
    seed_arr = np.asarray([p.seed] * R if seeds is None else list(seeds), dtype=np.int64)
    valid = np.zeros((R, K), dtype=np.int64)
    od_tau, rng_tau, ang_tau = np.zeros((R, K)), np.zeros((R, K)), np.zeros((R, K))
    od, rng, ang = np.zeros((R, K, 6)), np.zeros((R, K)), np.zeros((R, K, 2))
    comps = (list(CLONE_IDX), [5], [3, 4])
    sig = np.asarray(p.sensor_sigma)
    bias = np.asarray(p.sensor_bias)
    for g in range(3):
        if not p.enabled[g]:
            continue
        N, L = p.interval_steps[g], p.latency_steps[g]
        ks = np.arange(0, K - L, N)
        if ks.size == 0:
            continue
        m = GROUP_M[g]
        sl = Z_SLICES[g]
        n = normal(seed_arr[:, None, None], GROUP_ID[g], ks[None, :, None],
                   np.arange(m)[None, None, :])
        z = X[:, ks][..., comps[g]] + bias[sl] + sig[sl] * n
        lost = uniform(seed_arr[:, None], GROUP_ID[g], ks[None, :], 1000) < p.dropout[g]
        kd = ks + L
        valid[:, kd] |= np.where(lost, 0, VALID_BITS[g])
        if g == 0:
            od_tau[:, kd] = tau[ks]
            od[:, kd] = z
        elif g == 1:
            rng_tau[:, kd] = tau[ks]
            rng[:, kd] = z[..., 0]
        else:
            ang_tau[:, kd] = tau[ks]
            ang[:, kd] = z
    return NavInput(tau=tau, valid=valid, od_tau=od_tau, od=od, range_tau=rng_tau,
                    range_eps=rng, angles_tau=ang_tau, angles=ang,
                    thrust_N=np.broadcast_to(thrust_N, (R, K, 3)),
                    torque_Nm=np.broadcast_to(torque_Nm, (R, K, 2)),
                    q_C=np.broadcast_to(q_C, (R, K, 2)))


CommandLaw = Callable[[int, Array], tuple[Array, Array, Array]]


def simulate_truth(pp: model.PlantParams, X0: Array, tau: Array, substeps: int, *,
                   thrust_N: Array | float = 0.0, torque_Nm: Array | float = 0.0,
                   q_C: Array | float = 0.0, law: CommandLaw | None = None,
                   sun_phase_tau: Array | float = 0.0) -> tuple[Array, Array, Array, Array]:
    """A truth trajectory of the reference plant (docs/model.md, SRP as the plant's
    parameters say) and the commands it flew, in NavInput's convention: X (R, K, 12) at each
    tau_k from X0 (R, 12); the command of row k + 1 is held over [tau_k, tau_{k+1}] (RK4 with
    `substeps` per period). The command at step k is the given arrays' row k + 1 plus, with
    `law`, law(k, X_k) (thrust (R, 3), torques (R, 2), charges (R, 2)), a feedback on the
    truth standing in for the flight software's. sun_phase_tau (R,): each run's SRP is that of
    the time tau + sun_phase_tau (the Sun's direction differs between the runs of a Monte
    Carlo; docs/model.md §5)."""
    X0 = np.atleast_2d(np.asarray(X0, float))
    R, K = X0.shape[0], tau.shape[0]
    off = np.broadcast_to(np.asarray(sun_phase_tau, float), (R,))
    th = np.array(np.broadcast_to(thrust_N, (R, K, 3)), dtype=float)
    tq = np.array(np.broadcast_to(torque_Nm, (R, K, 2)), dtype=float)
    qc = np.array(np.broadcast_to(q_C, (R, K, 2)), dtype=float)
    out = np.empty((R, K, NX))
    out[:, 0] = X0
    Xc = X0
    for k in range(K - 1):
        if law is not None:
            dT, dM, dq = law(k, Xc)
            th[:, k + 1] += dT
            tq[:, k + 1] += dM
            qc[:, k + 1] += dq
        h = float(tau[k + 1] - tau[k]) / substeps
        for j in range(substeps):
            t = float(tau[k]) + j * h + off
            Xc = model.rk4_step(pp, t, h, Xc, th[:, k + 1], tq[:, k + 1],  # type: ignore[arg-type]
                                qc[:, k + 1])
        out[:, k + 1] = Xc
    return out, th, tq, qc


def hold_law(pp: model.PlantParams, eps_target: float, gain: float = 100.0) -> CommandLaw:
    """A stand-in controller on the truth for the synthetic runs: critically damped PD laws of
    natural frequency `gain` (in 1/tau) on alpha, beta (torques) and on eps - eps_target (the
    charges, equal magnitudes, docs/model.md §4 charge law with the plant's Debye length), so
    that the tether stays near its nominal attitude under SRP as it does in closed loop."""
    kp, kd = gain * gain, 2.0 * gain
    mw2 = pp.m * pp.omega**2

    def law(k: int, X: Array) -> tuple[Array, Array, Array]:
        Ld = X[:, 5] * pp.l
        cb = np.cos(X[:, 4])
        a_al = -kp * X[:, 3] - kd * X[:, 9]
        a_be = -kp * X[:, 4] - kd * X[:, 10]
        U4 = a_al * Ld * Ld * cb * cb
        U5 = a_be * Ld * Ld
        U6 = -kp * (X[:, 5] - eps_target) - kd * X[:, 11]
        torque = np.stack([U4, U5], axis=-1) * (pp.b * mw2)
        TL = U6 * pp.b * mw2 * pp.l
        r = Ld / pp.debye
        qq = np.abs(TL) * Ld * Ld * np.exp(r) / (pp.kc * (1.0 + r))
        q1 = np.sqrt(qq)
        q = np.stack([q1, np.where(TL >= 0.0, q1, -q1)], axis=-1)
        return np.zeros((X.shape[0], 3)), torque, q

    return law
