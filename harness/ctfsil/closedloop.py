"""The Python reference closed loop: reference plant + reference controller, same sampling.

Same structure as the SIL run (docs/sil.md): at each control step k (period dt = scenario
control.period_s) the reference controller (ctfsil.control.ReferenceController, the oracle of
the flight software) computes the physical commands from X(tau_k) (after limits and the charge
law, with the controller's ASSUMED Debye length); the plant holds thrust, torques and the
CHARGES over [tau_k, tau_k + dt] (zero-order hold) and computes its own Coulomb force from
the charges with its TRUE Debye length (scenario debye_m). Per step the record holds the
state, the command, the charges and the forces applied, in the same arrays (and npz key
names) as a SIL log (ctfsil.logio), so the report reads both the same way.

Integrators (`integrator=`):
- "rk4" (default): the plant's own scheme, classical RK4 with the fixed sub-step
  sim.rk4_step_s, the sub-step times tau_k + j h exactly as the C plant forms them: the SIL
  trajectory must then agree to rounding (the comparison measures the implementations);
- "dop853": scipy DOP853 over each period at rtol (default 1e-12): the comparison then also
  measures the plant's RK4 truncation error.

Plant right-hand side (`plant=`):
- "fast" (default): `fast_deriv`, a scalar pure-Python transcription of docs/model.md §3-§5,
  about 20x faster than model.deriv; it is checked against the oracle ctfsil.model.deriv
  (`check_fast_deriv`, at the start of every run on states around X0, and in the tests), and
  `verify_steps` re-integrates every recorded period with model.deriv itself (vectorised over
  all steps) so that the whole trajectory is checked against the oracle;
- "model": ctfsil.model.deriv directly (slow: about 40 ms per 10-s period with RK4).

Python is slow: about 2 ms per control step with "fast"/"rk4" (plus about 1 ms for the
controller), so the 472 065 steps of the paper's scenario take hours; the default use is a
window (the report's default: the first 2 simulated days, 17 280 steps).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import codes, control, model
from .scenario import NX, Scenario, load_scenario
from .scenario import steps as scenario_steps
from .scenario import substeps as scenario_substeps


# Divergence guards (docs/sil.md "Divergence guard"): the plant node's own rules, read from
# config/sil/ctf_sil_rules.h (|thrust| > factor x limits.thrust_N, |q| > factor x limits.charge_C).
_RULES = codes.sil_rules()
GUARD_LD_M = (_RULES["GUARD_LD_MIN_M"], _RULES["GUARD_LD_MAX_M"])
GUARD_BETA_RAD = _RULES["GUARD_BETA_RAD"]
GUARD_POS_KM = _RULES["GUARD_POS_KM"]
GUARD_LIMIT_FACTOR = _RULES["GUARD_LIMIT_FACTOR"]

__all__ = [
    "ClosedLoopResult",
    "run_closed_loop",
    "fast_deriv",
    "fast_rk4_period",
    "check_fast_deriv",
    "verify_steps",
    "rk4_period_batch",
    "trajectory",
]


# ---------------------------------------------------------------------------------------------
# fast scalar right-hand side (docs/model.md §3-§5), checked against model.deriv


class _Consts:
    """Scalars of the plant used by fast_deriv (from model.PlantParams)."""

    def __init__(self, p: model.PlantParams, srp: bool | None = None) -> None:
        self.p = p
        self.nu = p.nu
        self.mu1 = 1.0 - p.nu
        self.b = p.b
        self.l = p.l
        self.mw2 = p.m * p.omega**2
        self.kc = p.kc
        self.debye = p.debye
        self.srp = p.srp_enabled if srp is None else bool(srp)
        self.ws_over_w = p.ws / p.omega
        self.gamma = p.gamma
        self.sd, self.cd = math.sin(p.delta), math.cos(p.delta)
        c2 = math.cos(p.gamma) ** 2
        self.fs1 = p.Cr * p.A1 * p.flux / p.c_light * c2
        self.fs2 = p.Cr * p.A2 * p.flux / p.c_light * c2
        self.w1 = p.m2 / p.m  # mass weights of the differential force
        self.w2 = p.m1 / p.m
        # input errors (docs/model.md §11): thrust R diag(k), torque and Coulomb scales
        self.tm = p.thrust_matrix
        self.tq = p.torque_scale
        self.kc_true = p.coulomb_scale * p.kc


def _inputs(c: _Consts, thrust_N: Sequence[float], torque_Nm: Sequence[float],
            q_C: Sequence[float]) -> tuple[float, float, float, float, float, float]:
    """U1..U5 (constant over the hold) and kc q1 q2 (the Coulomb factor, Ld-dependent later),
    with the plant's input errors (docs/model.md §11) applied to the commands."""
    s = c.mw2 * c.l
    t = [c.tm[i][0] * thrust_N[0] + c.tm[i][1] * thrust_N[1] + c.tm[i][2] * thrust_N[2]
         for i in range(3)]
    return (t[0] / s, t[1] / s, t[2] / s,
            c.tq[0] * torque_Nm[0] / (c.b * c.mw2), c.tq[1] * torque_Nm[1] / (c.b * c.mw2),
            c.kc_true * q_C[0] * q_C[1])


def fast_deriv(c: _Consts, tau: float, X: Sequence[float],
               u: tuple[float, float, float, float, float, float]) -> list[float]:
    """dX/dtau (docs/model.md §3, Eq. 18-23 with U and d), scalar floats; u from `_inputs`."""
    x, y, z, al, be, ep, xd, yd, zd, ald, bed, epd = X
    nu, mu1 = c.nu, c.mu1
    sa, ca = math.sin(al), math.cos(al)
    sb, cb = math.sin(be), math.cos(be)
    tb = sb / cb
    u1x, u1y, u1z = cb * ca, cb * sa, sb
    u2x, u2y = -sa, ca
    u3x, u3y, u3z = -sb * ca, -sb * sa, cb
    X1 = 1.0 + x
    r1s = X1 * X1 + y * y + z * z
    r2s = x * x + y * y + z * z
    r1 = math.sqrt(r1s)
    r2 = math.sqrt(r2s)
    r1_3, r2_3 = r1s * r1, r2s * r2
    r1_5, r2_5 = r1_3 * r1s, r2_3 * r2s
    d11 = X1 * u1x + y * u1y + z * u1z
    d21 = x * u1x + y * u1y + z * u1z
    d12 = X1 * u2x + y * u2y
    d22 = x * u2x + y * u2y
    d13 = X1 * u3x + y * u3y + z * u3z
    d23 = x * u3x + y * u3y + z * u3z
    c1, c2 = d11 / r1, d21 / r2
    S1, S2 = 1.5 * (5.0 * c1 * c1 - 1.0), 1.5 * (5.0 * c2 * c2 - 1.0)
    P1, P2 = 0.5 * (3.0 * c1 * c1 - 1.0), 0.5 * (3.0 * c2 * c2 - 1.0)
    k1, k2 = mu1 / r1_5, nu / r2_5
    Gx = k1 * (3.0 * d11 * u1x - X1 * S1) + k2 * (3.0 * d21 * u1x - x * S2)
    Gy = k1 * (3.0 * d11 * u1y - y * S1) + k2 * (3.0 * d21 * u1y - y * S2)
    Gz = k1 * (3.0 * d11 * u1z - z * S1) + k2 * (3.0 * d21 * u1z - z * S2)
    g = c.b * ep * ep
    Ld = ep * c.l
    el2 = Ld * Ld
    # Coulomb force from the held charges with the plant's true Debye length
    rr = Ld / c.debye
    TL = u[5] * math.exp(-rr) / el2 * (1.0 + rr)
    U6 = TL / (c.b * c.mw2 * c.l)
    if c.srp:
        ph = c.ws_over_w * tau - c.gamma
        sp, cp = math.sin(ph), math.cos(ph)
        dx_, dy_, dz_ = cp, -sp * c.sd, sp * c.cd
        fsum = c.fs1 + c.fs2
        fd = c.w1 * c.fs1 - c.w2 * c.fs2  # differential force = fd * dir
        s = c.mw2 * c.l
        d7, d8, d9 = fsum * dx_ / s, fsum * dy_ / s, fsum * dz_ / s
        Fu1 = fd * (dx_ * u1x + dy_ * u1y + dz_ * u1z)
        Fu2 = fd * (dx_ * u2x + dy_ * u2y)
        Fu3 = fd * (dx_ * u3x + dy_ * u3y + dz_ * u3z)
        bmw2 = c.b * c.mw2
        d10 = Ld * cb * Fu2 / (bmw2 * el2 * cb * cb)
        d11_ = Ld * Fu3 / (bmw2 * el2)
        d12_ = Fu1 / (bmw2 * c.l)
    else:
        d7 = d8 = d9 = d10 = d11_ = d12_ = 0.0
    one_a = 1.0 + ald
    xdd = (2.0 * yd + (1.0 - nu + x) - mu1 * X1 / r1_3 - nu * x / r2_3 + g * Gx + u[0] + d7)
    ydd = (-2.0 * xd + y - mu1 * y / r1_3 - nu * y / r2_3 + g * Gy + u[1] + d8)
    zdd = (-mu1 * z / r1_3 - nu * z / r2_3 + g * Gz + u[2] + d9)
    add = (2.0 * one_a * bed * tb - (2.0 * epd / ep) * one_a
           + (3.0 / cb) * (mu1 * d11 * d12 / r1_5 + nu * d21 * d22 / r2_5)
           + u[3] / (el2 * cb * cb) + d10)
    bdd = (-(2.0 * epd / ep) * bed - one_a * one_a * sb * cb
           + 3.0 * (mu1 * d11 * d13 / r1_5 + nu * d21 * d23 / r2_5)
           + u[4] / el2 + d11_)
    edd = (ep * (bed * bed + one_a * one_a * cb * cb)
           + 2.0 * ep * (mu1 * P1 / r1_3 + nu * P2 / r2_3) + U6 + d12_)
    return [xd, yd, zd, ald, bed, epd, xdd, ydd, zdd, add, bdd, edd]


def fast_rk4_period(c: _Consts, tau_k: float, h: float, n: int, X: Sequence[float],
                    u: tuple[float, ...]) -> list[float]:
    """n classical RK4 sub-steps of length h from tau_k (sub-step j starts at tau_k + j h)."""
    Xc = list(X)
    r = range(NX)
    for j in range(n):
        t = tau_k + float(j) * h
        hh = 0.5 * h
        k1 = fast_deriv(c, t, Xc, u)
        k2 = fast_deriv(c, t + hh, [Xc[i] + hh * k1[i] for i in r], u)
        k3 = fast_deriv(c, t + hh, [Xc[i] + hh * k2[i] for i in r], u)
        k4 = fast_deriv(c, t + h, [Xc[i] + h * k3[i] for i in r], u)
        h6 = h / 6.0
        Xc = [Xc[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in r]
    return Xc


def check_fast_deriv(p: model.PlantParams, states: np.ndarray, taus: np.ndarray | None = None,
                     rng: np.random.Generator | None = None, n_inputs: int = 3) -> float:
    """Largest difference between fast_deriv and model.deriv over the given states (with a
    few random inputs), per row relative to that row's largest additive term; returns it
    (NaN when any difference is NaN: a NaN must fail a `<= tol` check, not be dropped)."""
    rng = rng if rng is not None else np.random.default_rng(1)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    taus = np.zeros(len(states)) if taus is None else np.asarray(taus, dtype=float)
    c = _Consts(p)
    worst = 0.0
    for X, tau in zip(states, taus):
        for _ in range(n_inputs):
            thr = rng.normal(size=3) * 1e-3
            tq = rng.normal(size=2) * 1e-5
            q = rng.normal(size=2) * 1e-6
            ref, scale = model.deriv_and_scale(p, tau, X, thr, tq, q)
            got = np.array(fast_deriv(c, float(tau), X.tolist(), _inputs(c, thr, tq, q)))
            rel = np.abs(got - ref) / np.maximum(scale, 1e-300)
            worst = float(np.max(np.r_[worst, rel]))  # np.max keeps a NaN (max() drops it)
    return worst


def rk4_period_batch(p: model.PlantParams, tau_k: np.ndarray, X: np.ndarray,
                     thrust_N: np.ndarray, torque_Nm: np.ndarray, q_C: np.ndarray,
                     period_tau: float, n: int) -> np.ndarray:
    """One control period of RK4 (n sub-steps) for many independent steps at once, with the
    oracle model.deriv (vectorised over the leading dimension)."""
    Xc = np.array(X, dtype=float)
    h = period_tau / n
    for j in range(n):
        t = tau_k + j * h
        k1 = model.deriv(p, t, Xc, thrust_N, torque_Nm, q_C)
        k2 = model.deriv(p, t + 0.5 * h, Xc + 0.5 * h * k1, thrust_N, torque_Nm, q_C)
        k3 = model.deriv(p, t + 0.5 * h, Xc + 0.5 * h * k2, thrust_N, torque_Nm, q_C)
        k4 = model.deriv(p, t + h, Xc + h * k3, thrust_N, torque_Nm, q_C)
        Xc = Xc + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return Xc


# ---------------------------------------------------------------------------------------------
# the closed loop


@dataclass
class ClosedLoopResult:
    """Per step k = 0..K-1: `state` (the state at tau_k, plus the final state K as the last
    row), `command` (the controller's output at k), `truth` (state and forces applied over
    [tau_k, tau_k + dt]); the same field names as the SIL log arrays (ctfsil.logio)."""

    state: dict[str, np.ndarray]
    command: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    status: str  # "ok" or "guard"
    guard: dict | None
    steps: int  # control steps done
    integrator: str
    plant: str
    wall_s: float
    fast_deriv_check: float | None = None
    meta: dict = field(default_factory=dict)

    @property
    def X(self) -> np.ndarray:
        """(K+1, 12): X(tau_0) ... X(tau_K)."""
        return self.state["x"]

    @property
    def tau(self) -> np.ndarray:
        return self.state["tau"]

    def save(self, path: str | os.PathLike) -> None:
        arrays: dict[str, Any] = {}
        for attr in ("state", "command", "truth"):
            for k, v in getattr(self, attr).items():
                arrays[f"{attr}.{k}"] = v
        import json  # noqa: PLC0415

        arrays["meta.json"] = np.asarray(json.dumps({
            "status": self.status, "guard": self.guard, "steps": self.steps,
            "integrator": self.integrator, "plant": self.plant, "wall_s": self.wall_s,
            "fast_deriv_check": self.fast_deriv_check, **self.meta}, default=str))
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ClosedLoopResult":
        import json  # noqa: PLC0415

        parts: dict[str, dict[str, np.ndarray]] = {"state": {}, "command": {}, "truth": {}}
        meta: dict = {}
        with np.load(path) as z:
            for key in z.files:
                attr, _, name = key.partition(".")
                if attr == "meta":
                    meta = json.loads(str(z[key]))
                elif attr in parts:
                    parts[attr][name] = z[key]
        known = ("status", "guard", "steps", "integrator", "plant", "wall_s", "fast_deriv_check")
        return cls(state=parts["state"], command=parts["command"], truth=parts["truth"],
                   status=meta.get("status", "ok"), guard=meta.get("guard"),
                   steps=int(meta.get("steps", 0)), integrator=meta.get("integrator", "?"),
                   plant=meta.get("plant", "?"), wall_s=float(meta.get("wall_s", 0.0)),
                   fast_deriv_check=meta.get("fast_deriv_check"),
                   meta={k: v for k, v in meta.items() if k not in known})


def _scenario(s: Scenario | str | os.PathLike) -> Scenario:
    return s if isinstance(s, Scenario) else load_scenario(s)


def run_closed_loop(scenario: Scenario | str | os.PathLike, *, steps: int | None = None,
                    integrator: str = "rk4", plant: str = "fast", rtol: float = 1e-12,
                    controller: Any = None, progress: Callable[[int, int], None] | None = None,
                    guard_limit_factor: float = GUARD_LIMIT_FACTOR,
                    check: bool = True) -> ClosedLoopResult:
    """The reference closed loop of `scenario` over `steps` control steps (default: the
    scenario's whole run). See the module docstring for integrator and plant."""
    s = _scenario(scenario)
    if integrator not in ("rk4", "dop853"):
        raise ValueError(f"integrator {integrator!r}: expected 'rk4' or 'dop853'")
    if plant not in ("fast", "model"):
        raise ValueError(f"plant {plant!r}: expected 'fast' or 'model'")
    p = model.PlantParams.from_scenario(s)
    ctrl = controller if controller is not None else control.ReferenceController(s)
    c = _Consts(p)
    K = scenario_steps(s) if steps is None else int(steps)
    n_sub = scenario_substeps(s)
    period_s = s.control.period_s
    period_tau = period_s * p.omega
    h = period_tau / n_sub
    X = model.initial_state(p, s)
    fcheck = None
    if check:
        probe = np.array([X, model.target_state(p, s)])
        probe[1, 6:] = X[6:] * 0.1
        fcheck = check_fast_deriv(p, probe)
        if not fcheck <= 1e-12:  # a NaN fails too
            raise RuntimeError(f"closedloop: fast_deriv differs from model.deriv by {fcheck:.3g} "
                               f"(relative to the row's largest term): fix fast_deriv")
    thr_g = guard_limit_factor * s.limits.thrust_N
    q_g = guard_limit_factor * s.limits.charge_C

    Xs = np.zeros((K + 1, NX))
    taus = np.zeros(K + 1)
    cmd_u = np.zeros((K, 6))
    cmd_T = np.zeros((K, 3))
    cmd_tq = np.zeros((K, 2))
    cmd_TL = np.zeros(K)
    cmd_q = np.zeros((K, 2))
    cmd_flags = np.zeros(K, dtype=np.int32)
    tr_TL = np.zeros(K)
    tr_d = np.zeros((K, 6))
    tr_F1 = np.zeros((K, 3))
    tr_F2 = np.zeros((K, 3))
    status, guard = "ok", None
    t0 = time.monotonic()
    every = max(1, K // 100)
    n_done = n_cmd = n_truth = 0  # final state index, command rows, truth rows
    for k in range(K):
        if progress is not None and k % every == 0:
            progress(k, K)
        tau_k = float(k) * period_s * p.omega  # as the plant forms it: (k dt) omega
        Xs[k] = X
        taus[k] = tau_k
        cmd = ctrl.step(tau_k, X)
        thrust = np.asarray(cmd.thrust_N, dtype=float)
        torque = np.asarray(cmd.torque_Nm, dtype=float)
        q = np.asarray(cmd.q_C, dtype=float)
        cmd_u[k], cmd_T[k], cmd_tq[k], cmd_TL[k], cmd_q[k] = cmd.u, thrust, torque, \
            cmd.coulomb_N, q
        cmd_flags[k] = int(cmd.flags)
        n_cmd = k + 1
        n_done = k
        # the plant checks the command before it publishes the truth of the step
        if not np.all(np.isfinite(thrust)) or np.any(np.abs(thrust) > thr_g):
            status, guard = "guard", {"step": k, "reason": "thrust beyond the guard"}
            break
        if not np.all(np.isfinite(q)) or np.any(np.abs(q) > q_g):
            status, guard = "guard", {"step": k, "reason": "charge beyond the guard"}
            break
        tr_TL[k] = float(model.coulomb_force(p, X[5] * p.l, q[0], q[1]))
        if p.srp_enabled:
            tr_F1[k], tr_F2[k] = model.srp_forces(p, tau_k)
            tr_d[k] = model.srp_generalised(p, tau_k, X)
        n_truth = k + 1
        u = _inputs(c, thrust.tolist(), torque.tolist(), q.tolist())
        try:
            if integrator == "rk4":
                if plant == "fast":
                    Xn = np.array(fast_rk4_period(c, tau_k, h, n_sub, X.tolist(), u))
                else:
                    Xn = X
                    for j in range(n_sub):
                        Xn = model.rk4_step(p, tau_k + float(j) * h, h, Xn, thrust, torque, q)
            else:
                Xn = _dop853_period(p, c, plant, tau_k, period_tau, X, u, thrust, torque, q, rtol)
        except (ZeroDivisionError, ValueError, OverflowError, RuntimeError) as e:
            status, guard = "guard", {"step": k + 1, "reason": f"state left the model's domain "
                                                               f"({type(e).__name__}: {e})"}
            n_done = k + 1
            break
        X = Xn
        n_done = k + 1
        why = _guard_state(p, X)
        if why:
            status, guard = "guard", {"step": k + 1, "reason": why}
            break
    if guard is not None:
        guard["t_days"] = guard["step"] * period_s / 86400.0
    Xs[n_done] = X
    taus[n_done] = float(n_done) * period_s * p.omega
    if progress is not None:
        progress(n_done, K)
    wall = time.monotonic() - t0
    seq = np.arange(n_done + 1, dtype=np.int64)
    period = float(period_s)
    state = {"seq": seq, "tau": taus[:n_done + 1], "t_s": seq * period, "x": Xs[:n_done + 1],
             "resend": np.zeros(n_done + 1, dtype=np.int32),
             "flags": np.r_[np.zeros(n_done, dtype=np.int8), np.int8(1)]}
    nc, nt = n_cmd, n_truth
    command = {"seq": np.arange(nc, dtype=np.int64), "state_seq": np.arange(nc, dtype=np.int64),
               "tau": taus[:nc], "u": cmd_u[:nc], "thrust_N": cmd_T[:nc],
               "torque_Nm": cmd_tq[:nc], "coulomb_N": cmd_TL[:nc], "q_C": cmd_q[:nc],
               "flags": cmd_flags[:nc]}
    truth = {"seq": np.arange(nt, dtype=np.int64), "tau": taus[:nt], "t_s": np.arange(nt) * period,
             "x": Xs[:nt], "srp1_N": tr_F1[:nt], "srp2_N": tr_F2[:nt], "d": tr_d[:nt],
             "coulomb_N": tr_TL[:nt], "q_C": cmd_q[:nt], "thrust_N": cmd_T[:nt],
             "torque_Nm": cmd_tq[:nt]}
    return ClosedLoopResult(state=state, command=command, truth=truth, status=status,
                            guard=guard, steps=n_done, integrator=integrator, plant=plant,
                            wall_s=wall, fast_deriv_check=fcheck,
                            meta={"scenario": s.path, "steps_requested": K,
                                  "period_s": period_s, "substeps": n_sub,
                                  "rtol": rtol if integrator == "dop853" else None})


def _guard_state(p: model.PlantParams, X: np.ndarray) -> str | None:
    if not np.all(np.isfinite(X)):
        return "non-finite state"
    ld = X[5] * p.l
    if ld < GUARD_LD_M[0] or ld > GUARD_LD_M[1]:
        return "separation Ld outside the guard range"
    if abs(X[4]) > GUARD_BETA_RAD:
        return "|beta| beyond the guard"
    dpos = np.array([X[0] - p.x_l2, X[1], X[2]]) * p.l
    if float(np.linalg.norm(dpos)) > GUARD_POS_KM * 1e3:
        return "position error beyond the guard"
    return None


def _dop853_period(p, c, plant, tau_k, period_tau, X, u, thrust, torque, q, rtol):
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    org = np.zeros(NX)
    org[0] = p.x_l2
    atol = np.full(NX, 1e-22)
    atol[[5, 11]] = 1e-28
    if plant == "fast":
        def f(t, Y):
            return fast_deriv(c, t, (org + Y).tolist(), u)
    else:
        def f(t, Y):
            return model.deriv(p, t, org + Y, thrust, torque, q)
    sol = solve_ivp(f, (tau_k, tau_k + period_tau), X - org, method="DOP853", rtol=rtol,
                    atol=atol, t_eval=[tau_k + period_tau])
    if not sol.success:
        raise RuntimeError(f"DOP853 failed: {sol.message}")
    return sol.y[:, -1] + org


# ---------------------------------------------------------------------------------------------
# checks and helpers


def verify_steps(scenario: Scenario | str | os.PathLike, tau: np.ndarray, X: np.ndarray,
                 thrust_N: np.ndarray, torque_Nm: np.ndarray, q_C: np.ndarray,
                 chunk: int = 4096) -> np.ndarray:
    """Re-integrates every period [tau_k, tau_k + dt] from X[k] with the held commands of
    step k using the oracle model.deriv (RK4, the plant's sub-step; vectorised over k) and
    returns the (K, 12) one-step predictions of X[k+1]. X: (K+1, 12) or (K, 12)."""
    s = _scenario(scenario)
    p = model.PlantParams.from_scenario(s)
    n_sub = scenario_substeps(s)
    period_tau = s.control.period_s * p.omega
    K = len(thrust_N)
    out = np.empty((K, NX))
    for a in range(0, K, chunk):
        b = min(K, a + chunk)
        out[a:b] = rk4_period_batch(p, np.asarray(tau[a:b]), X[a:b], thrust_N[a:b],
                                    torque_Nm[a:b], q_C[a:b], period_tau, n_sub)
    return out


def trajectory(log_like: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(seq, tau, X) of the distinct steps of a SIL log (ctfsil.logio.LogData or a dict of
    its 'state' arrays) or of a ClosedLoopResult: the first transmission of each state seq
    (re-sends dropped), sorted by seq; includes the final END_OF_RUN state."""
    st = log_like.state if hasattr(log_like, "state") else log_like
    seq = np.asarray(st["seq"])
    if len(seq) == 0:
        return seq, np.zeros(0), np.zeros((0, NX))
    order = np.lexsort((np.asarray(st.get("resend", np.zeros(len(seq)))), seq))
    seq_o = seq[order]
    first = np.r_[True, seq_o[1:] != seq_o[:-1]]
    idx = order[first]
    return seq[idx], np.asarray(st["tau"])[idx], np.asarray(st["x"])[idx]
