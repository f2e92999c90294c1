"""Why a run diverged: the diagnostics of docs/control.md §8 at X0 and along the run."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import control, model

# ---------------------------------------------------------------------------------------------
# diagnostics of a diverged run


def divergence_diagnostics(scenario: Any, taus: np.ndarray | None = None,
                           Xs: np.ndarray | None = None, max_points: int = 200
                           ) -> dict[str, Any]:
    """Why a run diverged (docs/control.md §8), from the reference controller's design and the
    logged states: closed-loop eigenvalues at X0, the eps weight, SRP vs gravity-gradient
    torque at X0, and ||T1||/||T0||, ||T2||/||T0|| along the run."""
    out: dict[str, Any] = {}
    try:
        ctrl = control.ReferenceController(scenario)
    except Exception as e:  # noqa: BLE001 - any failure is reported, not raised
        return {"error": f"reference controller unavailable: {type(e).__name__}: {e}"}
    p = model.PlantParams.from_scenario(scenario)
    d = ctrl.d
    try:
        dg = control.diagnostics(ctrl, eps_rate_ratios=())
        ev = np.asarray(dg["eig_Acl"])
        out["eig_Acl"] = [[float(z.real), float(z.imag)] for z in sorted(ev, key=lambda z: z.real)]
        out["hurwitz"] = bool(dg["hurwitz"])
        out["tconst_fastest_s"] = float(dg["tconst_fastest_s"])
        out["tconst_slowest_s"] = float(dg["tconst_slowest_s"])
        out["care_residual"] = float(dg["care_residual"])
    except Exception as e:  # noqa: BLE001 - any failure is reported, not raised
        ev = np.linalg.eigvals(d.Acl)
        out["eig_Acl"] = [[float(z.real), float(z.imag)] for z in sorted(ev, key=lambda z: z.real)]
        out["diagnostics_error"] = str(e)
    # the applied loop (U only, no auxiliary v) at X0
    Bx = control.B(d.X0, ctrl.p)
    K = (d.Rinv[:6, None] * Bx.T) @ d.T0
    ev_u = np.linalg.eigvals(d.A0 - Bx @ K)
    out["eig_applied_U_only"] = [[float(z.real), float(z.imag)]
                                 for z in sorted(ev_u, key=lambda z: z.real)]
    # the eps weight: e^T Q e term by term at X0
    e = d.X0 - d.Xr
    q = np.diag(d.Q)
    terms = q * e * e
    out["weights_at_X0"] = {
        "e": e.tolist(), "Q_diag": q.tolist(), "Q_e2": terms.tolist(),
        "eps_term": float(terms[5]), "others_sum": float(terms.sum() - terms[5]),
        "eps_share": float(terms[5] / terms.sum()) if terms.sum() > 0 else None,
        "eps": float(d.X0[5]),
        "note": "Q66 e6^2 with eps ~ 1e-7: the length error costs next to nothing",
    }
    U0 = ctrl.control(0.0, d.X0)
    M0 = ctrl.M(0.0, d.X0)
    out["weights_at_X0"]["M_R_M"] = float(np.sum(M0 * M0 / d.Rinv))
    out["weights_at_X0"]["U0"] = U0.tolist()
    cmd0 = ctrl.step(0.0, d.X0)
    out["command_at_X0"] = {"thrust_N": cmd0.thrust_N.tolist(),
                            "torque_Nm": cmd0.torque_Nm.tolist(),
                            "coulomb_N": float(cmd0.coulomb_N), "q_C": cmd0.q_C.tolist(),
                            "flags": int(cmd0.flags)}
    # SRP torque vs gravity-gradient torque at X0
    X0 = d.X0
    Ld = X0[5] * p.l
    cb = math.cos(X0[4])
    dsrp = model.srp_generalised(p, 0.0, X0)
    bmw2 = p.b * p.m * p.omega**2
    T_srp = np.array([dsrp[3] * bmw2 * Ld * Ld * cb * cb, dsrp[4] * bmw2 * Ld * Ld])

    def gg(X):
        rows = model.deriv_terms(p, 0.0, X, srp=False)
        a = float(rows[9][2] + rows[9][3]) * bmw2 * (X[5] * p.l) ** 2 * math.cos(X[4]) ** 2
        b = float(rows[10][2] + rows[10][3]) * bmw2 * (X[5] * p.l) ** 2
        return np.array([a, b])

    T_gg = gg(X0)
    hstep = 1e-6
    stiff = []
    for i in (3, 4):
        Xp, Xm = X0.copy(), X0.copy()
        Xp[i] += hstep
        Xm[i] -= hstep
        stiff.append(float((gg(Xp)[i - 3] - gg(Xm)[i - 3]) / (2 * hstep)))
    out["torques_at_X0"] = {
        "srp_Nm": T_srp.tolist(), "gravity_gradient_Nm": T_gg.tolist(),
        "gravity_gradient_per_rad_Nm": stiff,
        "srp_over_gg_per_rad": [float(abs(T_srp[j]) / abs(stiff[j])) if stiff[j] else None
                                for j in range(2)],
    }
    # theta-D series along the run
    if Xs is not None and len(Xs):
        n = len(Xs)
        idx = np.unique(np.r_[np.linspace(0, n - 1, min(n, max_points)).astype(int),
                              np.arange(max(0, n - 10), n)])
        rows = []
        for i in idx:
            X = np.asarray(Xs[i], dtype=float)
            tau = float(taus[i]) if taus is not None else math.inf
            try:
                r = control.series_ratios(ctrl, X, tau)
                rows.append([float(tau / p.omega / 86400.0), r["T1/T0"], r["T2/T0"],
                             float(X[11] / X[5])])
            except Exception:  # noqa: BLE001 - a state outside the design model's domain
                rows.append([float(tau / p.omega / 86400.0), float("nan"), float("nan"),
                             float("nan")])
        arr = np.array(rows)
        out["series"] = {"t_days": arr[:, 0].tolist(), "T1/T0": arr[:, 1].tolist(),
                         "T2/T0": arr[:, 2].tolist(), "eps_rate_ratio": arr[:, 3].tolist(),
                         "max_T1/T0": (float(np.nanmax(arr[:, 1]))
                                       if np.isfinite(arr[:, 1]).any() else None),
                         "max_T2/T0": (float(np.nanmax(arr[:, 2]))
                                       if np.isfinite(arr[:, 2]).any() else None)}
    return out
