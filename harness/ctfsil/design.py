"""The sound default design (docs/control.md §8; docs/design.md): Bryson weights from physical
scales, and the physical lower bound on the thrust that any controller needs at the start.

Bryson's rule: Q_ii = 1 / s_i^2 and R_jj = 1 / s_j^2, with s the largest acceptable excursion
of each state and control, here chosen on physical scales and converted to the
non-dimensional state and controls of docs/model.md (lengths in l, time in 1/omega, thrust in
m omega^2 l, torques in b m omega^2, the Coulomb force in b m omega^2 l). The numbers of
harness/scenarios/paper-tuned.json are `bryson_weights(BRYSON_SCALES, scenario)` rounded to
six digits (checked by tests/py/test_design.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from . import control, model
from .scenario import Scenario

NX, NU = 12, 6

# The physical scales of the default design (docs/control.md §8 gives the ranges) and why:
BRYSON_SCALES: dict[str, float] = {
    "position_m": 22e3,  # the periodic SRP response at L2 is ~0.6 km; 22 km keeps thrust low
    "velocity_mps": 0.075,  # the initial 0.1 m/s must be removed within hours, not minutes
    "angle_rad": 0.004,  # the SRP libration response stays < 0.01 rad with SRP areas +50 %
    "angle_rate_radps": 1.2e-6,  # angle / (a few 1e3 s)
    "length_m": 0.05,  # the SRP length response stays < 0.1 m (the claim) at SRP areas +50 %
    "length_rate_mps": 5e-5,  # length / (~1500 s)
    "thrust_N": 1.3e-3,  # the paper's thrust level (1-1.6 mN)
    "torque_Nm": 9e-5,  # the differential SRP torque (up to ~9e-5 N m)
    "coulomb_N": 3e-6,  # the differential SRP force along the tether (~3e-6 N)
}


def _params(s: Any) -> tuple[float, float, float, float]:
    l, w = float(s.l_m), float(s.omega)
    m = float(s.m1) + float(s.m2)
    b = float(s.m1) * float(s.m2) / (m * m)
    return l, w, m, b


def state_scales(scales: Mapping[str, float], s: Scenario) -> np.ndarray:
    """The 12 non-dimensional state scales of `scales` (docs/model.md §1, Eq. 33 order)."""
    l, w, _m, _b = _params(s)
    pos, ang, eps = scales["position_m"] / l, scales["angle_rad"], scales["length_m"] / l
    vel, angr = scales["velocity_mps"] / (l * w), scales["angle_rate_radps"] / w
    epsr = scales["length_rate_mps"] / (l * w)
    return np.array([pos, pos, pos, ang, ang, eps, vel, vel, vel, angr, angr, epsr])


def control_scales(scales: Mapping[str, float], s: Scenario) -> np.ndarray:
    """The 6 non-dimensional control scales (docs/control.md §6 conversions inverted)."""
    l, w, m, b = _params(s)
    mw2 = m * w * w
    th = scales["thrust_N"] / (mw2 * l)
    tq = scales["torque_Nm"] / (b * mw2)
    cf = scales["coulomb_N"] / (b * mw2 * l)
    return np.array([th, th, th, tq, tq, cf])


def bryson_weights(scales: Mapping[str, float], s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(Q diagonal (12), R_u diagonal (6)) of Bryson's rule on `scales`."""
    return 1.0 / state_scales(scales, s) ** 2, 1.0 / control_scales(scales, s) ** 2


@dataclass(frozen=True)
class ThrustBound:
    """The least per-axis thrust that keeps the unstable L2 mode from growing at t = 0."""

    lam: float  # the unstable eigenvalue (per unit tau)
    mode0: float  # w^T (X0 - Xr) on the translational states, w the left eigenvector
    per_axis_N: float  # the bound [N]
    doubling_days: float  # ln 2 / (lam omega), the growth time of the mode without control

    def catch_N(self, days: float) -> float:
        """The least per-axis peak with which any controller can drive the unstable mode from
        mode0 to zero within `days` (docs/claims.md §4): with |a_i| <= A the fastest descent
        is m' = lam (m - k m0), k = A / a_min, so m(t) = m0 (k - (k - 1) e^{lam t}) reaches 0
        at e^{lam t} = k / (k - 1); that is within T for A >= a_min / (1 - e^{-lam T})."""
        return self.per_axis_N / (1.0 - 2.0 ** (-float(days) / self.doubling_days))


@dataclass(frozen=True)
class UnstableMode:
    """The unstable mode of the translational motion of C linearised about L2."""

    lam: float  # the unstable eigenvalue (per unit tau)
    w: np.ndarray  # its left eigenvector on (x, y, z, x', y', z')
    w_B_l1: float  # ||B^T w||_1, B = [0; I3]
    Xr: np.ndarray  # the target state (12,)
    X0: np.ndarray  # the scenario's initial state (12,)
    scale_thrust_N: float  # m omega^2 l, N per unit non-dimensional acceleration
    omega: float


_TRANSLATIONAL = [0, 1, 2, 6, 7, 8]


def unstable_mode(s: Scenario) -> UnstableMode:
    """Linearise the translational motion of C about L2 (the x, y, z rows of F_e(Xr), which is
    the Jacobian there): z' = A z + B a with B = [0; I3]; the unstable eigenvalue lam > 0 and
    its left eigenvector w give the mode m = w^T z with m' = lam m + w^T B a."""
    ctl = control.ReferenceController(s, design="lqr")
    A = control.sdc_target_matrix(ctl.Xr, ctl.Xr, ctl.p)
    At = A[np.ix_(_TRANSLATIONAL, _TRANSLATIONAL)]
    ev, W = np.linalg.eig(At.T)
    k = int(np.argmax(ev.real))
    w = np.real(W[:, k])
    Bt = np.zeros((6, 3))
    Bt[3:, :] = np.eye(3)
    return UnstableMode(lam=float(ev[k].real), w=w, w_B_l1=float(np.sum(np.abs(Bt.T @ w))),
                        Xr=np.asarray(ctl.Xr, dtype=float), X0=np.asarray(ctl.X0, dtype=float),
                        scale_thrust_N=float(ctl.scale_thrust), omega=float(ctl.omega))


def hold_thrust(mode: UnstableMode, X: np.ndarray) -> np.ndarray:
    """The least per-axis thrust [N] that keeps the unstable mode from growing at state(s) X
    (..., 12), with any controller: with |a_i| <= a_max on each axis, |w^T B a| <= a_max
    ||B^T w||_1, so m = w^T z (z the translational deviation from Xr) grows unless
    a_max >= lam |m| / ||B^T w||_1 (times m omega^2 l). Zero at L2, linear in the deviation."""
    X = np.asarray(X, dtype=float)
    z = (X - mode.Xr)[..., _TRANSLATIONAL]
    return mode.lam * np.abs(z @ mode.w) / mode.w_B_l1 * mode.scale_thrust_N


def thrust_lower_bound(s: Scenario) -> ThrustBound:
    """Physical lower bound on the thrust (any controller), from the unstable eigenvector:
    `hold_thrust` at the scenario's X0. Unless the per-axis thrust reaches it, the mode grows
    from t = 0 on, and then faster: it is the least per-axis thrust with which any controller
    can catch the formation from X0 (docs/design.md §4).
    """
    md = unstable_mode(s)
    mode0 = float(md.w @ (md.X0 - md.Xr)[_TRANSLATIONAL])
    return ThrustBound(lam=md.lam, mode0=mode0, per_axis_N=float(hold_thrust(md, md.X0)),
                       doubling_days=math.log(2.0) / (md.lam * md.omega) / 86400.0)


def hold_forces(s: Scenario, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The transverse forces (K, 2) [N, T_alpha, T_beta over the arm Ld/2] and the Coulomb
    force (K,) [N] that hold the target configuration (alpha = beta = 0, Ld = target, C at
    L2, at rest) against gravity and the SRP of the plant at times tau (K,): the controls
    that cancel alpha'', beta'', eps'' of the uncontrolled plant there (docs/model.md §3:
    U4 / (Ld^2 cos^2 beta), U5 / Ld^2 and U6 enter those rows). Any controller that holds the
    configuration needs them (docs/claims.md §6)."""
    p = model.PlantParams.from_scenario(s)
    tau = np.asarray(tau, dtype=float).reshape(-1)
    Xr = np.tile(model.target_state(p, s), (tau.size, 1))
    d = model.deriv(p, tau, Xr)
    mw2 = p.m * p.omega**2
    Ld = float(s.target.Ld_m)
    M = np.c_[-d[:, 9] * p.b * mw2 * Ld * Ld, -d[:, 10] * p.b * mw2 * Ld * Ld]
    return M / (Ld / 2.0), -d[:, 11] * p.b * mw2 * p.l


# The tuning set (docs/design.md Sec. 6): the cases on which BRYSON_SCALES were chosen (the
# angle and length scales were set so that the SRP +-50 % cases meet the claims). Each entry:
# name -> overrides of the scenario (dotted key paths; "scale:" multiplies). The Debye length
# is set in both the plant and the flight software's charge law (control.debye_m), so those
# cases are the nominal design in another environment, not a model error.
SWEEP: dict[str, dict[str, Any]] = {
    "nominal (Debye 20 m)": {},
    "Debye 10 m": {"debye_m": 10.0, "control.debye_m": 10.0},
    "Debye 30 m": {"debye_m": 30.0, "control.debye_m": 30.0},
    "Debye 40 m": {"debye_m": 40.0, "control.debye_m": 40.0},
    "offset x2": {"initial.dpos_km": "scale:2"},
    "SRP areas -50 %": {"srp.A1": "scale:0.5", "srp.A2": "scale:0.5"},
    "SRP areas +50 %": {"srp.A1": "scale:1.5", "srp.A2": "scale:1.5"},
}
TUNING = SWEEP

# The held-out robustness set (docs/design.md Sec. 6): cases NOT used to choose the weights,
# fixed before any of them was run, each a model error the flight software does not know
# (the plant_errors section and plant-only keys, docs/model.md §11; the table is generated
# from the nominal values) or another condition (start, control period). A failing case is a
# result: none is removed for failing. The Debye cases keep control.debye_m = 20 m.
_MIS_AXIS = np.ones(3) / math.sqrt(3.0)  # misalignment axis: no preferred direction


def _misalign(deg: float) -> list[float]:
    return [float(v) for v in math.radians(deg) * _MIS_AXIS]


HELDOUT: dict[str, dict[str, Any]] = {
    "plant Debye 10 m, assumed 20 m": {"debye_m": 10.0},
    "plant Debye 15 m, assumed 20 m": {"debye_m": 15.0},
    "plant Debye 25 m, assumed 20 m": {"debye_m": 25.0},
    "plant Debye 30 m, assumed 20 m": {"debye_m": 30.0},
    "mass m1 +20 %": {"plant_errors": {"mass_scale": [1.2, 1.0]}},
    "mass m2 -20 %": {"plant_errors": {"mass_scale": [1.0, 0.8]}},
    "masses +10 %": {"plant_errors": {"mass_scale": [1.1, 1.1]}},
    "masses -10 %": {"plant_errors": {"mass_scale": [0.9, 0.9]}},
    "Cr 1.0": {"Cr": 1.0},
    "Cr 1.8": {"Cr": 1.8},
    "SRP cone 0 deg": {"srp.cone_deg": 0.0},
    "SRP cone 30 deg": {"srp.cone_deg": 30.0},
    "SRP clock 120 deg": {"srp.clock_deg": 120.0},
    "offset sign-flipped": {"initial.dpos_km": [190.0, -155.6, 155.6]},
    "offset permuted": {"initial.dpos_km": [155.6, -155.6, -190.0]},
    "angles 0.3 rad": {"initial.alpha": 0.3, "initial.beta": 0.3},
    "Ld start 30 m": {"initial.Ld_m": 30.0},
    "Ld start 20 m": {"initial.Ld_m": 20.0},
    "thrust misaligned 1 deg": {"plant_errors": {"thrust_rot_rad": _misalign(1.0)}},
    "thrust misaligned 3 deg": {"plant_errors": {"thrust_rot_rad": _misalign(3.0)}},
    "thrust -10 %": {"plant_errors": {"thrust_scale": [0.9, 0.9, 0.9]}},
    "thrust +10 %": {"plant_errors": {"thrust_scale": [1.1, 1.1, 1.1]}},
    "thrust per axis 0.9/1.1/1.0": {"plant_errors": {"thrust_scale": [0.9, 1.1, 1.0]}},
    "torque -20 %": {"plant_errors": {"torque_scale": [0.8, 0.8]}},
    "torque +20 %": {"plant_errors": {"torque_scale": [1.2, 1.2]}},
    "Coulomb force -20 %": {"plant_errors": {"coulomb_scale": 0.8}},
    "Coulomb force +20 %": {"plant_errors": {"coulomb_scale": 1.2}},
    "control period 5 s": {"control.period_s": 5.0},
    "control period 20 s": {"control.period_s": 20.0},
}


def describe_overrides(overrides: Mapping[str, Any]) -> str:
    """The overrides of a case as one line of `key=value` (what differs from the default)."""
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.6g}"
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return str(v)

    parts = []
    for k, v in overrides.items():
        if isinstance(v, Mapping):
            parts += [f"{k}.{kk}={fmt(vv)}" for kk, vv in v.items()]
        else:
            parts.append(f"{k}={fmt(v)}")
    return ", ".join(parts) if parts else "(none)"


# The controllers compared on the default scenario (docs/design.md Sec. 7).
# The sensor-noise sweep of the navigation scenario (paper-tuned-nav.json, docs/navigation.md
# §5): every sensor's sigma scaled by K; the filter's R is made from the same sigmas by the
# ground tool, so the filter knows the noise it flies on. Reported with the claims each case
# keeps, not part of the exit status.
NOISE_FACTORS = (0.5, 1.0, 3.0, 10.0)
NOISE_SWEEP: dict[str, dict[str, Any]] = {
    f"noise x{k:g}": {f"sensors.{g}.sigma": f"scale:{k:g}" for g in ("od", "range", "angles")}
    for k in NOISE_FACTORS
}

COMPARE: dict[str, dict[str, Any]] = {
    "theta-D (T0 + T1 + T2)": {},
    "LQR part only (T0)": {"control.design": "lqr"},
    "SDRE (Riccati every step)": {"control.design": "sdre"},
}


def apply_overrides(doc: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of a scenario document with dotted-path overrides; a value "scale:K"
    multiplies the present number (or every number of an array) by K."""
    import copy

    out = copy.deepcopy(dict(doc))
    for path, val in overrides.items():
        keys = path.split(".")
        cur = out
        for k in keys[:-1]:
            if k not in cur or not isinstance(cur[k], dict):
                raise KeyError(f"override {path!r}: no object {k!r} in the scenario")
            cur = cur[k]
        leaf = keys[-1]
        if isinstance(val, str) and val.startswith("scale:"):
            f = float(val[len("scale:"):])
            if leaf not in cur:
                raise KeyError(f"override {path!r}: no key {leaf!r} to scale")
            old = cur[leaf]
            cur[leaf] = [float(v) * f for v in old] if isinstance(old, list) else float(old) * f
        else:
            cur[leaf] = val
    return out


def bryson_table(s: Scenario, scales: Mapping[str, float] = BRYSON_SCALES) -> str:
    """Markdown table: each physical scale, its non-dimensional value and the weight."""
    sx, su = state_scales(scales, s), control_scales(scales, s)
    Q, R = bryson_weights(scales, s)
    names_x = ["x", "y", "z", "alpha", "beta", "eps", "x'", "y'", "z'", "alpha'", "beta'",
               "eps'"]
    keys_x = ["position_m"] * 3 + ["angle_rad"] * 2 + ["length_m"] + ["velocity_mps"] * 3 \
        + ["angle_rate_radps"] * 2 + ["length_rate_mps"]
    names_u = ["U1 (T_X)", "U2 (T_Y)", "U3 (T_Z)", "U4 (T_alpha)", "U5 (T_beta)", "U6 (T_L)"]
    keys_u = ["thrust_N"] * 3 + ["torque_Nm"] * 2 + ["coulomb_N"]
    L = ["| weight | physical scale | non-dimensional scale | weight = 1/scale^2 |",
         "|---|---|---|---|"]
    for i in range(NX):
        L.append(f"| Q[{i}] ({names_x[i]}) | {keys_x[i]} = {scales[keys_x[i]]:g} | "
                 f"{sx[i]:.6g} | {Q[i]:.6g} |")
    for j in range(NU):
        L.append(f"| R_u[{j}] ({names_u[j]}) | {keys_u[j]} = {scales[keys_u[j]]:g} | "
                 f"{su[j]:.6g} | {R[j]:.6g} |")
    return "\n".join(L)
