"""Python reference implementation of the flight controller (the test oracle).

Implements docs/control.md independently of the C flight software in fsw/:

- the state-dependent-coefficient (SDC) matrix F(X) of docs/control.md §3, exactly as printed
  there, and an independent drift f(X) written from the equations of motion of docs/model.md
  §3 (without U and d), so that the identity F(X) X = f(X) is a real check;
- F_e(X) about the target (docs/control.md §8, control.sdc "target") by the flight
  software's rule (`sdc_target_matrix`) or, as the independent oracle of that rule, by the
  integrated Jacobian of ctfsil.sdc_oracle (`ReferenceController(..., fe=fe_integrated)`);
- B(X), B^+(X), Bm(X) (docs/control.md §1) and the weights of §2;
- the theta-D law of §4 (T0 from the algebraic Riccati equation at X0, online T1 and T2
  from two Lyapunov equations, zeta_i(tau) = 1 - k_i exp(-c_i tau)), its LQR part (design
  "lqr") and an SDRE baseline (design "sdre": Riccati with F(X), Bm(X) at every step);
- the optional equilibrium feed-forward U_ff = -B^+(Xr) f(Xr) (§7);
- the conversion to physical commands, limits, the charge command law (§6, docs/model.md
  §4) and the command flags, mirroring the C program `ctf-fsw eval --table TABLE`;
- diagnostics of the design (closed-loop poles, size of the theta-D series terms).

Conventions: matrices are numpy arrays, row-major, A[i, j] = row i, column j. States are
the non-dimensional 12-vectors of docs/model.md §1, Eq. 33, X = [x, y, z, alpha, beta, eps, x', y',
z', alpha', beta', eps'] (0-based), with l in metres. Functions of X accept a single state
(shape (12,)) or a stack (shape (..., 12)) where noted.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import scipy.linalg as sla

from .codes import (
    FLAG_INPUT_ERROR,
    FLAG_LIMIT_CHARGE,
    FLAG_LIMIT_THRUST,
    FLAG_LIMIT_TORQUE,
    FLAG_SAFE,
)
from .model import x_l2
from .scenario import NX  # noqa: E402 - the state size, defined once in scenario.py

NU = 6  # real controls
NV = 12  # auxiliary controls of the indirect robust design
NM = NU + NV  # M = [U; v]
NOUT = 15  # command columns of one `ctf-fsw eval` output line (then its mode and reason)

# input validation thresholds (docs/control.md §6 and the `ctf-fsw eval` contract)
COS_BETA_MIN = 1e-6  # |cos beta| below this: the alpha row of B(X) is singular
X_ABS_MIN = 1e-9  # |x| below this: F(X) divides by x (C at the Moon's centre plane)

__all__ = [
    "DesignConstants",
    "sdc_matrix",
    "sdc_target_matrix",
    "fe_steps",
    "F",
    "drift",
    "f",
    "B",
    "B_pinv",
    "Bm",
    "x_l2",
    "ReferenceController",
    "ThetaDController",
    "PhysicalCommand",
    "diagnostics",
    "design_model_transient",
    "series_ratios",
    "lyapunov",
    "care_residual",
    "lyapunov_residual",
]


# ---------------------------------------------------------------------------------------------
# constants


@dataclass(frozen=True)
class DesignConstants:
    """Plant constants the controller's design model needs.

    nu: mass ratio M2/(M1+M2); b: mass factor m1 m2 / m^2; l: Earth-Moon distance [m].
    """

    nu: float
    b: float
    l: float


def _const(p: Any) -> DesignConstants:
    if isinstance(p, DesignConstants):
        return p
    if isinstance(p, Mapping):
        return DesignConstants(float(p["nu"]), float(p["b"]), float(p["l"]))
    return DesignConstants(float(p.nu), float(p.b), float(p.l))


def _unpack(X: np.ndarray) -> list[np.ndarray]:
    X = np.asarray(X, dtype=float)
    if X.shape[-1] != NX:
        raise ValueError(f"state must have {NX} components, got shape {X.shape}")
    return [X[..., i] for i in range(NX)]


# ---------------------------------------------------------------------------------------------
# design model


def sdc_matrix(X: np.ndarray, p: Any) -> np.ndarray:
    """The SDC matrix F(X) (12x12) of docs/control.md §3 (Eq. 33, Appendix A), exactly as printed
    there.

    X: (..., 12); returns (..., 12, 12). Requires x != 0, eps != 0, cos beta != 0.
    """
    c = _const(p)
    nu, b = c.nu, c.b
    x, y, z, al, be, ep, _xd, _yd, _zd, ald, bed, epd = _unpack(X)
    sa, ca = np.sin(al), np.cos(al)
    sb, cb = np.sin(be), np.cos(be)
    tb = sb / cb
    X1 = 1.0 + x
    r1 = np.sqrt(X1 * X1 + y * y + z * z)
    r2 = np.sqrt(x * x + y * y + z * z)
    ux, uy, uz = cb * ca, cb * sa, sb
    c1 = (X1 * ux + y * uy + z * uz) / r1
    c2 = (x * ux + y * uy + z * uz) / r2
    S2c1 = 1.5 * (5.0 * c1 * c1 - 1.0)
    S2c2 = 1.5 * (5.0 * c2 * c2 - 1.0)
    P2c1 = 0.5 * (3.0 * c1 * c1 - 1.0)
    P2c2 = 0.5 * (3.0 * c2 * c2 - 1.0)
    k1 = (1.0 - nu) / r1**5
    k2 = nu / r2**5
    w1 = X1 * ca + y * sa
    w2 = x * ca + y * sa
    g = b * ep * ep
    r1c = r1**3
    r2c = r2**3

    A = np.zeros(np.shape(x) + (NX, NX))
    for i in range(6):
        A[..., i, i + 6] = 1.0
    # row 6 (x'')
    A[..., 6, 0] = ((1.0 - nu) / x + 1.0 - (1.0 - nu) * X1 / (x * r1c) - nu / r2c
                    + g * (k1 * X1 * (3.0 * ux * ux - S2c1) / x + k2 * (3.0 * ux * ux - S2c2)))
    A[..., 6, 1] = 3.0 * g * ux * uy * (k1 + k2)
    A[..., 6, 2] = 3.0 * g * ux * uz * (k1 + k2)
    A[..., 6, 7] = 2.0
    # row 7 (y'')
    A[..., 7, 0] = 3.0 * g * ux * uy * (k1 * X1 / x + k2)
    A[..., 7, 1] = (1.0 - (1.0 - nu) / r1c - nu / r2c
                    + g * (k1 * (3.0 * uy * uy - S2c1) + k2 * (3.0 * uy * uy - S2c2)))
    A[..., 7, 2] = 3.0 * g * uy * uz * (k1 + k2)
    A[..., 7, 6] = -2.0
    # row 8 (z'')
    A[..., 8, 0] = 3.0 * g * ux * uz * (k1 * X1 / x + k2)
    A[..., 8, 1] = 3.0 * g * uy * uz * (k1 + k2)
    A[..., 8, 2] = (-(1.0 - nu) / r1c - nu / r2c
                    + g * (k1 * (3.0 * uz * uz - S2c1) + k2 * (3.0 * uz * uz - S2c2)))
    # row 9 (alpha'')
    A[..., 9, 0] = -3.0 * sa * ca * (k1 * X1 * X1 / x + k2 * x)
    A[..., 9, 1] = (3.0 * k1 * (X1 * (ca * ca - sa * sa) + y * sa * ca)
                    + 3.0 * k2 * (x * (ca * ca - sa * sa) + y * sa * ca))
    A[..., 9, 2] = 3.0 * tb * (k1 * (-X1 * sa + y * ca) + k2 * (-x * sa + y * ca))
    A[..., 9, 9] = 2.0 * bed * tb - 2.0 * epd / ep
    A[..., 9, 10] = 2.0 * tb
    A[..., 9, 11] = -2.0 / ep
    # row 10 (beta'')
    A[..., 10, 0] = -3.0 * sb * cb * ca * ca * (k1 * X1 * X1 / x + k2 * x)
    A[..., 10, 1] = -3.0 * sb * cb * (k1 * (2.0 * X1 * sa * ca + y * sa * sa)
                                      + k2 * (2.0 * x * sa * ca + y * sa * sa))
    A[..., 10, 2] = 3.0 * (k1 * (w1 * (cb * cb - sb * sb) + z * sb * cb)
                           + k2 * (w2 * (cb * cb - sb * sb) + z * sb * cb))
    # -sb cb / beta without 0/0: sin(beta)/beta = sinc(beta/pi)
    A[..., 10, 4] = -cb * np.sinc(be / np.pi)
    A[..., 10, 9] = -(2.0 + ald) * sb * cb
    A[..., 10, 10] = -2.0 * epd / ep
    # row 11 (eps'')
    A[..., 11, 5] = cb * cb + 2.0 * (1.0 - nu) * P2c1 / r1c + 2.0 * nu * P2c2 / r2c
    A[..., 11, 9] = (2.0 + ald) * ep * cb * cb
    A[..., 11, 10] = ep * bed
    return A


F = sdc_matrix

# F_e's divided-difference steps (docs/control.md §8, sdc "target"; same rule as the flight
# core's ctf_sdc_Fe): h_j = FE_HREL * s_j, s_j = FE_SPOS for x, y, z and their rates, FE_SANG
# for the angles and their rates, Xr's eps for eps and eps'.
FE_HREL = 1e-2
FE_SPOS = 1e-4
FE_SANG = 1e-2


def fe_steps(Xr: np.ndarray) -> np.ndarray:
    """The 12 steps h_j of `sdc_target_matrix`."""
    s = np.array([FE_SPOS] * 3 + [FE_SANG] * 2 + [float(Xr[5])]) * FE_HREL
    return np.concatenate([s, s])


def sdc_target_matrix(X: np.ndarray, Xr: np.ndarray, p: Any) -> np.ndarray:
    """F_e(X) of the error dynamics about the target, f(X) - f(Xr) = F_e(X) (X - Xr).

    Rows 0..5: F_e[i, i+6] = 1. Rows 6..11, column j: the divided difference of the drift
    (`drift`, written from the equations of motion, not from F) along the path from Xr to X
    that sets one component at a time, in the order 0..11; a column whose offset is at most
    h_j (`fe_steps`) is the central difference of step h_j at the midpoint instead. At X = Xr
    this is the Jacobian of f there. X, Xr: (12,).
    """
    X = np.asarray(X, dtype=float).reshape(NX)
    Xr = np.asarray(Xr, dtype=float).reshape(NX)
    h = fe_steps(Xr)
    A = np.zeros((NX, NX))
    A[np.arange(6), np.arange(6) + 6] = 1.0
    # the path Z_0 = Xr, ..., Z_12 = X, and the midpoint pairs, in one vectorised call
    Z = np.tile(Xr, (NX + 1, 1))
    for j in range(NX):
        Z[j + 1:, j] = X[j]
    mids = np.empty((2 * NX, NX))
    for j in range(NX):
        m = Z[j].copy()
        m[j] = Xr[j] + 0.5 * (X[j] - Xr[j])
        mids[2 * j] = m
        mids[2 * j + 1] = m
        mids[2 * j, j] += 0.5 * h[j]
        mids[2 * j + 1, j] -= 0.5 * h[j]
    a, ga = drift_parts(Z, p)
    am, gm = drift_parts(mids, p)
    a, am = a[:, 6:], am[:, 6:]
    for j in range(NX):
        dj = X[j] - Xr[j]
        if abs(dj) > h[j]:
            d = a[j + 1] - a[j]
            d[:3] += ga[j + 1] - ga[j]
            A[6:, j] = d / dj
        else:
            d = am[2 * j] - am[2 * j + 1]
            d[:3] += gm[2 * j] - gm[2 * j + 1]
            A[6:, j] = d / h[j]
    return A


def drift(X: np.ndarray, p: Any) -> np.ndarray:
    """f(X): the right-hand side of docs/model.md §3 (Eqs. 18-23) without U and d, written
    independently of F(X) (vector form: r1, r2, u1, u2, u3 and their dot products). X: (..., 12)."""
    out, gg = drift_parts(X, p)
    out[..., 6:9] += gg
    return out


def drift_parts(X: np.ndarray, p: Any) -> tuple[np.ndarray, np.ndarray]:
    """f(X) with the gravity-gradient force on C (b eps^2 G, ~1e-15 of the rest) of the
    x, y, z rows apart: (f without it (..., 12), it (..., 3)). The divided differences of
    `sdc_target_matrix` take the parts apart so that a difference along alpha, beta or eps
    (on which the rest of those rows does not depend) is not rounding noise of the rest.

    Complex-safe: a complex X is evaluated in complex arithmetic (no abs, no cast to float),
    so that `ctfsil.sdc_oracle` can take its Jacobian by complex step; a real X gives the
    same floating-point operations as ever."""
    c = _const(p)
    nu, b = c.nu, c.b
    X = np.asarray(X)
    X = X if np.iscomplexobj(X) else X.astype(float, copy=False)
    q, qd = X[..., :6], X[..., 6:]
    x, y, z, al, be, ep = (q[..., i] for i in range(6))
    xd, yd, _zd, ald, bed, epd = (qd[..., i] for i in range(6))
    sa, ca, sb, cb = np.sin(al), np.cos(al), np.sin(be), np.cos(be)
    zero = np.zeros_like(al)
    u1 = np.stack([cb * ca, cb * sa, sb], axis=-1)
    u2 = np.stack([-sa, ca, zero], axis=-1)
    u3 = np.stack([-sb * ca, -sb * sa, cb], axis=-1)
    rv2 = q[..., :3]
    rv1 = rv2 + np.array([1.0, 0.0, 0.0])

    def dot(a: np.ndarray, bb: np.ndarray) -> np.ndarray:
        return np.sum(a * bb, axis=-1)

    # |r| as sqrt(r . r): np.linalg.norm's own sum for real r, and analytic for complex r
    r1 = np.sqrt(dot(rv1, rv1))
    r2 = np.sqrt(dot(rv2, rv2))

    d11, d21 = dot(rv1, u1), dot(rv2, u1)
    cc1, cc2 = d11 / r1, d21 / r2
    P2 = lambda cc: (3.0 * cc**2 - 1.0) / 2.0  # noqa: E731 - a one-line local formula
    S2 = lambda cc: 1.5 * (5.0 * cc**2 - 1.0)  # noqa: E731 - a one-line local formula
    mu1, mu2 = 1.0 - nu, nu
    # gravity-gradient force on C, all three components at once
    G = (mu1 / r1[..., None] ** 5 * (3.0 * d11[..., None] * u1 - rv1 * S2(cc1)[..., None])
         + mu2 / r2[..., None] ** 5 * (3.0 * d21[..., None] * u1 - rv2 * S2(cc2)[..., None]))
    grav = -(mu1 * rv1 / r1[..., None] ** 3 + mu2 * rv2 / r2[..., None] ** 3)
    acc = grav
    gg = b * ep[..., None] ** 2 * G
    acc[..., 0] += 2.0 * yd + (1.0 - nu + x)
    acc[..., 1] += -2.0 * xd + y
    w = 1.0 + ald
    al_dd = (2.0 * w * bed * np.tan(be) - (2.0 * epd / ep) * w
             + (3.0 / cb) * (mu1 * d11 * dot(rv1, u2) / r1**5 + mu2 * d21 * dot(rv2, u2) / r2**5))
    be_dd = (-(2.0 * epd / ep) * bed - w * w * sb * cb
             + 3.0 * (mu1 * d11 * dot(rv1, u3) / r1**5 + mu2 * d21 * dot(rv2, u3) / r2**5))
    ep_dd = (ep * (bed**2 + w * w * cb**2)
             + 2.0 * ep * (mu1 * P2(cc1) / r1**3 + mu2 * P2(cc2) / r2**3))
    out = np.empty_like(X)
    out[..., :6] = qd
    out[..., 6:9] = acc
    out[..., 9] = al_dd
    out[..., 10] = be_dd
    out[..., 11] = ep_dd
    return out, gg


f = drift


def B(X: np.ndarray, p: Any) -> np.ndarray:
    """B(X) (12x6) of docs/control.md §1 (Eq. 33). X: (..., 12) -> (..., 12, 6)."""
    c = _const(p)
    X = np.asarray(X, dtype=float)
    ep, be = X[..., 5], X[..., 4]
    L2 = (ep * c.l) ** 2  # eps^2 l^2 = Ld^2 [m^2]
    out = np.zeros(X.shape[:-1] + (NX, NU))
    out[..., 6, 0] = 1.0
    out[..., 7, 1] = 1.0
    out[..., 8, 2] = 1.0
    out[..., 9, 3] = 1.0 / (L2 * np.cos(be) ** 2)
    out[..., 10, 4] = 1.0 / L2
    out[..., 11, 5] = 1.0
    return out


def B_pinv(X: np.ndarray, p: Any) -> np.ndarray:
    """B^+(X) = (B^T B)^-1 B^T (6x12). B has one non-zero per column (rows 6..11), so B^+ is
    the transpose with each entry inverted. X: (..., 12) -> (..., 6, 12)."""
    Bx = B(X, p)
    out = np.zeros(Bx.shape[:-2] + (NU, NX))
    for j in range(NU):
        out[..., j, 6 + j] = 1.0 / Bx[..., 6 + j, j]
    return out


def Bm(X: np.ndarray, p: Any) -> np.ndarray:
    """Bm(X) = [B(X), I12 - B(X) B^+(X)] (12x18, Eq. 53); I - B B^+ = diag(I6, 0).
    X: (..., 12) -> (..., 12, 18)."""
    Bx = B(X, p)
    out = np.zeros(Bx.shape[:-2] + (NX, NM))
    out[..., :, :NU] = Bx
    # I12 - B B^+ = diag(I6, 0) exactly (B B^+ = diag(0, I6)); taken exact rather than
    # formed in floating point, where B_ii * (1/B_ii) leaves 1e-16 crumbs in rows 9, 10
    for i in range(6):
        out[..., i, NU + i] = 1.0
    return out


# ---------------------------------------------------------------------------------------------
# linear-algebra helpers


def lyapunov(Acl: np.ndarray, C: np.ndarray) -> np.ndarray:
    """T solving Acl^T T + T Acl = C. (scipy solves a X + X a^H = q, so a = Acl^T.)"""
    return sla.solve_continuous_lyapunov(Acl.T, C)


def lyapunov_residual(Acl: np.ndarray, T: np.ndarray, C: np.ndarray) -> float:
    """Normwise backward error of T for Acl^T T + T Acl = C:
    ||Acl^T T + T Acl - C||_F / (2 ||Acl||_F ||T||_F + ||C||_F)."""
    r = Acl.T @ T + T @ Acl - C
    den = 2.0 * np.linalg.norm(Acl) * np.linalg.norm(T) + np.linalg.norm(C)
    return float(np.linalg.norm(r) / max(den, np.finfo(float).tiny))


def care_residual(A: np.ndarray, G: np.ndarray, Q: np.ndarray, P: np.ndarray) -> float:
    """||P A + A^T P - P G P + Q||_F / ||Q||_F."""
    r = P @ A + A.T @ P - P @ G @ P + Q
    return float(np.linalg.norm(r) / np.linalg.norm(Q))


def _care_scaled(A: np.ndarray, Bmat: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """scipy's CARE on the problem rescaled to unit weights where Q and R are diagonal with
    positive entries: x = D xt with D = diag(Q)^-1/2, u = S ut with S = diag(R)^-1/2, so that
    Qt = I and Rt = I, then P = D^-1 Pt D^-1. Weights that span 20 or more decades (Bryson's
    rule on the physical scales, docs/control.md §8) make the unscaled Hamiltonian look
    singular to scipy; the scaled one is well conditioned. Other weights: unscaled."""
    q, r = np.diag(Q), np.diag(R)
    diagonal = (np.count_nonzero(Q - np.diag(q)) == 0 and np.count_nonzero(R - np.diag(r)) == 0)
    if not diagonal or np.any(q <= 0.0) or np.any(r <= 0.0):
        return sla.solve_continuous_are(A, Bmat, Q, R)
    d = 1.0 / np.sqrt(q)
    s = 1.0 / np.sqrt(r)
    At = A * d[None, :] / d[:, None]
    Bt = Bmat * s[None, :] / d[:, None]
    Pt = sla.solve_continuous_are(At, Bt, np.eye(len(q)), np.eye(len(r)))
    return Pt / d[:, None] / d[None, :]


def _solve_care(A: np.ndarray, Bmat: np.ndarray, Q: np.ndarray, R: np.ndarray,
                newton_steps: int = 2) -> np.ndarray:
    """Stabilizing solution of P A + A^T P - P B R^-1 B^T P + Q = 0.

    scipy's solve_continuous_are (Schur method on the balanced Hamiltonian pencil) on the
    problem scaled to unit diagonal weights (`_care_scaled`), then
    `newton_steps` Newton-Kleinman refinements (each a Lyapunov solve with the current closed
    loop): they do not change a well-conditioned solution beyond rounding but remove the
    residual left by the eigenvector method when the weights span many decades.
    """
    P = _care_scaled(A, Bmat, Q, R)
    G = Bmat @ np.linalg.solve(R, Bmat.T)
    for _ in range(newton_steps):
        Acl = A - G @ P
        Pn = lyapunov(Acl, -(Q + P @ G @ P))
        Pn = 0.5 * (Pn + Pn.T)
        if care_residual(A, G, Q, Pn) >= care_residual(A, G, Q, P):
            break
        P = Pn
    return 0.5 * (P + P.T)


# ---------------------------------------------------------------------------------------------
# scenario access (works with the ctfsil.scenario dataclass, a dict, or a path)


def _get(obj: Any, path: str, default: Any = None) -> Any:
    cur = obj
    for key in path.split("."):
        if cur is None:
            return default
        if isinstance(cur, Mapping):
            cur = cur.get(key, None)
        else:
            cur = getattr(cur, key, None)
    return default if cur is None else cur


def _load_scenario(scenario: Any) -> Any:
    """A validated scenario: a path is read with ctfsil.scenario's loader, a decoded JSON
    dict is validated by it; anything else (its dataclass) is used as is."""
    try:
        from ctfsil import scenario as scn_mod
    except ImportError:  # pragma: no cover - the loader is part of the package
        scn_mod = None
    if isinstance(scenario, (str, os.PathLike)):
        if scn_mod is not None:
            loader = getattr(scn_mod, "load", None) or scn_mod.load_scenario
            return loader(scenario)
        with open(scenario, encoding="utf-8") as fh:  # pragma: no cover
            return json.load(fh)
    if isinstance(scenario, Mapping) and scn_mod is not None \
            and hasattr(scn_mod, "validate_scenario"):
        return scn_mod.validate_scenario(dict(scenario), "(memory)")
    return scenario


def _enum_name(v: Any, default: str) -> str:
    """Design / sdc options as lower-case strings whether the loader gives str or Enum."""
    if v is None:
        return default
    name = getattr(v, "value", v)
    if isinstance(name, str):
        return name.lower()
    name = getattr(v, "name", str(v))
    return str(name).lower()


@dataclass
class PhysicalCommand:
    """One command (docs/control.md §6): U before limits, physical values after limits."""

    u: np.ndarray  # (6,) non-dimensional, before limits (feed-forward included)
    thrust_N: np.ndarray  # (3,) after limits
    torque_Nm: np.ndarray  # (2,) after limits
    coulomb_N: float  # Coulomb force of the limited charges (assumed Debye length)
    q_C: np.ndarray  # (2,) charges after limits
    flags: int

    def row(self) -> np.ndarray:
        """The 15 numbers of one `ctf-fsw eval` output line."""
        return np.concatenate([self.u, self.thrust_N, self.torque_Nm, [self.coulomb_N],
                               self.q_C, [float(self.flags)]])


# ---------------------------------------------------------------------------------------------
# the controller


@dataclass
class _Design:
    X0: np.ndarray
    Xr: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    Rinv: np.ndarray  # (18,) diagonal of R^-1
    A0: np.ndarray
    Bm0: np.ndarray
    G0: np.ndarray
    T0: np.ndarray
    Acl: np.ndarray
    care_residual: float
    care_residual_scipy: float


class ReferenceController:
    """The reference controller of a scenario (docs/control.md §4, §6, §7).

    design: "theta_d" (paper: P = T0 + T1 + T2), "lqr" (P = T0) or "sdre" (P from the Riccati
    equation of F(X), Bm(X) at every step); default from the scenario's control.design.
    fe: the construction of F_e when control.sdc is "target" (docs/control.md §8): "path"
    (default; the flight software's divided differences, `sdc_target_matrix`) or a function
    fe(X, Xr, p) -> F_e(X) (12x12) of another construction, e.g. the oracle
    `ctfsil.sdc_oracle.fe_integrated` (int_0^1 J(Xr + s (X - Xr)) ds; docs/control.md §10).
    Both factor the same error dynamics, so the two controllers differ only by the choice of
    factorization. The oracle is passed in rather than imported: it is built on this module.
    """

    def __init__(self, scenario: Any, design: str | None = None,
                 feedforward: bool | None = None, newton_steps: int = 2,
                 fe: str | Callable[[np.ndarray, np.ndarray, Any], np.ndarray] = "path"
                 ) -> None:
        s = _load_scenario(scenario)
        self.scenario = s
        self.nu = float(_get(s, "nu"))
        self.l = float(_get(s, "l_m"))
        self.omega = float(_get(s, "omega"))
        self.m1 = float(_get(s, "m1"))
        self.m2 = float(_get(s, "m2"))
        self.m = self.m1 + self.m2
        self.b = self.m1 * self.m2 / self.m**2
        self.kc = float(_get(s, "kc"))
        self.debye = float(_get(s, "control.debye_m"))  # the controller's ASSUMED Debye length
        self.k = np.asarray(_get(s, "control.k"), dtype=float).reshape(2)
        self.c = np.asarray(_get(s, "control.c"), dtype=float).reshape(2)
        self.design = (design or _enum_name(_get(s, "control.design"), "theta_d")).lower()
        if self.design not in ("theta_d", "lqr", "sdre"):
            raise ValueError(f"unknown design {self.design!r}")
        self.sdc = _enum_name(_get(s, "control.sdc"), "moon")
        if self.sdc not in ("moon", "target"):
            raise ValueError(f"unknown control.sdc {self.sdc!r}: expected 'moon' or 'target'")
        if fe != "path" and not callable(fe):
            raise ValueError(f"unknown fe {fe!r}: expected 'path' or a function (X, Xr, p)")
        if callable(fe) and self.sdc != "target":
            # F(X) from the Moon integrated along the segment from 0 would cross x = 0
            raise ValueError("an fe function is a construction of F_e: it needs "
                             "control.sdc = 'target'")
        self.fe = fe
        ff = _get(s, "control.feedforward", False) if feedforward is None else feedforward
        self.feedforward = bool(ff)
        self.thrust_max = float(_get(s, "limits.thrust_N"))
        self.torque_max = float(_get(s, "limits.torque_Nm"))
        self.charge_max = float(_get(s, "limits.charge_C"))
        self.p = DesignConstants(self.nu, self.b, self.l)
        # physical scale factors of U (docs/control.md §6)
        mw2 = self.m * self.omega**2
        self.scale_thrust = mw2 * self.l  # N per unit U1..3
        self.scale_torque = self.b * mw2  # N m per unit U4, U5
        self.scale_coulomb = self.b * mw2 * self.l  # N per unit U6
        self.d = self._make_design(newton_steps)
        self.U_ff = self._feedforward() if self.feedforward else np.zeros(NU)

    # --- design -------------------------------------------------------------------------------

    def _states(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.scenario
        xl2 = x_l2(self.nu)
        self.x_L2 = xl2
        dpos = np.asarray(_get(s, "initial.dpos_km"), dtype=float).reshape(3) * 1e3 / self.l
        rates = np.asarray(_get(s, "initial.rates"), dtype=float).reshape(6).copy()
        vel = np.asarray(_get(s, "initial.vel_mps", (0.0, 0.0, 0.0)), dtype=float).reshape(3)
        rates[:3] += vel / (self.l * self.omega)  # m/s -> d/dtau
        X0 = np.zeros(NX)
        X0[0:3] = dpos + np.array([xl2, 0.0, 0.0])
        X0[3] = float(_get(s, "initial.alpha"))
        X0[4] = float(_get(s, "initial.beta"))
        X0[5] = float(_get(s, "initial.Ld_m")) / self.l
        X0[6:] = rates
        Xr = np.zeros(NX)
        Xr[0] = xl2
        Xr[5] = float(_get(s, "target.Ld_m")) / self.l
        return X0, Xr

    def _make_design(self, newton_steps: int) -> _Design:
        s = self.scenario
        X0, Xr = self._states()
        q = np.asarray(_get(s, "control.Q"), dtype=float).reshape(NX)
        r_u = np.asarray(_get(s, "control.R_u"), dtype=float).reshape(NU)
        rho = float(_get(s, "control.rho"))
        rdiag = np.concatenate([r_u, np.full(NV, rho**2)])
        Q = np.diag(q)
        R = np.diag(rdiag)
        Rinv = 1.0 / rdiag
        self._Xr_design = Xr
        A0 = self.design_matrix(X0)
        Bm0 = Bm(X0, self.p)
        G0 = (Bm0 * Rinv) @ Bm0.T
        T0_scipy = _care_scaled(A0, Bm0, Q, R)
        res_scipy = care_residual(A0, G0, Q, T0_scipy)
        T0 = _solve_care(A0, Bm0, Q, R, newton_steps=newton_steps)
        res = care_residual(A0, G0, Q, T0)
        Acl = A0 - G0 @ T0
        return _Design(X0=X0, Xr=Xr, Q=Q, R=R, Rinv=Rinv, A0=A0, Bm0=Bm0, G0=G0, T0=T0,
                       Acl=Acl, care_residual=res, care_residual_scipy=res_scipy)

    def design_matrix(self, X: np.ndarray) -> np.ndarray:
        """The SDC matrix of the scenario's control.sdc: F(X) ("moon", f(X) = F(X) X) or F_e(X)
        about the target ("target", f(X) - f(Xr) = F_e(X)(X - Xr)), built as `fe` says."""
        if self.sdc == "target":
            if callable(self.fe):
                return self.fe(X, self._Xr_design, self.p)
            return sdc_target_matrix(X, self._Xr_design, self.p)
        return F(X, self.p)

    def _feedforward(self) -> np.ndarray:
        Xr = self.d.Xr
        return -(B_pinv(Xr, self.p) @ drift(Xr, self.p))

    # --- online law ---------------------------------------------------------------------------

    @property
    def X0(self) -> np.ndarray:
        return self.d.X0

    @property
    def Xr(self) -> np.ndarray:
        return self.d.Xr

    def zeta(self, tau: float) -> np.ndarray:
        """zeta_i(tau) = 1 - k_i exp(-c_i tau), i = 1, 2."""
        return 1.0 - self.k * np.exp(-self.c * tau)

    def series(self, tau: float, X: np.ndarray, zeta: Sequence[float] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """T1, T2 of the theta-D series at (tau, X) (docs/control.md §4, Eqs. B.9-B.12)."""
        d = self.d
        z1, z2 = self.zeta(tau) if zeta is None else zeta
        Ad = self.design_matrix(X) - d.A0
        Bd = Bm(X, self.p) - d.Bm0
        BdRi = Bd * d.Rinv
        G1 = (d.Bm0 * d.Rinv) @ Bd.T + BdRi @ d.Bm0.T
        G2 = BdRi @ Bd.T
        T0 = d.T0
        C1 = z1 * (-T0 @ Ad - Ad.T @ T0 + T0 @ G1 @ T0)
        T1 = self._lyap(C1)
        C2 = z2 * (-T1 @ Ad - Ad.T @ T1 + T1 @ d.G0 @ T1 + T1 @ G1 @ T0 + T0 @ G1 @ T1
                   + T0 @ G2 @ T0)
        T2 = self._lyap(C2)
        return T1, T2

    def _lyap(self, C: np.ndarray) -> np.ndarray:
        """T of Acl^T T + T Acl = C, solved in the state scaled by D = diag(Q)^-1/2 (the
        scaling of the Riccati solve, `_care_scaled`): At = D^-1 Acl D, Ct = D C D,
        T = D^-1 Tt D^-1. The same equation; with weights over many decades the entries of
        T that the small controls (the torques) see are then accurate to their own size,
        not to the largest entry's."""
        q = np.diag(self.d.Q)
        if np.any(q <= 0.0):
            return lyapunov(self.d.Acl, C)
        dd = 1.0 / np.sqrt(q)
        At = self.d.Acl * dd[None, :] / dd[:, None]
        Tt = lyapunov(At, C * dd[:, None] * dd[None, :])
        return Tt / dd[:, None] / dd[None, :]

    def sdre_P(self, X: np.ndarray) -> np.ndarray:
        """P(X) from the Riccati equation of (F(X), Bm(X)) (SDRE)."""
        return _solve_care(self.design_matrix(X), Bm(X, self.p), self.d.Q, self.d.R,
                           newton_steps=1)

    def gain_matrix(self, tau: float, X: np.ndarray) -> np.ndarray:
        """P(tau, X) of the chosen design."""
        if self.design == "lqr":
            return self.d.T0
        if self.design == "sdre":
            return self.sdre_P(X)
        T1, T2 = self.series(tau, X)
        return self.d.T0 + T1 + T2

    def M(self, tau: float, X: np.ndarray) -> np.ndarray:
        """M = -R^-1 Bm(X)^T P e (18, Eq. 63), feedback only."""
        X = np.asarray(X, dtype=float)
        e = X - self.d.Xr
        P = self.gain_matrix(tau, X)
        return -self.d.Rinv * (Bm(X, self.p).T @ (P @ e))

    def control(self, tau: float, X: np.ndarray) -> np.ndarray:
        """U (6) before limits: M[0..5] plus the feed-forward when enabled."""
        return self.M(tau, X)[:NU] + self.U_ff

    # --- validation, physical commands, limits ------------------------------------------------

    @staticmethod
    def valid_state(tau: float, X: np.ndarray) -> bool:
        X = np.asarray(X, dtype=float)
        if X.shape != (NX,) or not np.all(np.isfinite(X)) or not math.isfinite(tau):
            return False
        if not X[5] > 0.0:
            return False
        if abs(math.cos(X[4])) < COS_BETA_MIN:
            return False
        if abs(X[0]) < X_ABS_MIN:
            return False
        return True

    def physical(self, U: np.ndarray, X: np.ndarray) -> PhysicalCommand:
        """Physical commands, limits and the charge law (Eqs. 26-28) from U (docs/control.md §6)."""
        U = np.asarray(U, dtype=float)
        flags = 0
        T = self.scale_thrust * U[0:3]
        if np.any(np.abs(T) > self.thrust_max):
            flags |= FLAG_LIMIT_THRUST
        T = np.clip(T, -self.thrust_max, self.thrust_max)
        tq = np.array([self.scale_torque * U[3], self.scale_torque * U[4]])
        if np.any(np.abs(tq) > self.torque_max):
            flags |= FLAG_LIMIT_TORQUE
        tq = np.clip(tq, -self.torque_max, self.torque_max)
        TL = self.scale_coulomb * U[5]
        Ld = float(X[5]) * self.l
        lam = self.debye
        q12 = abs(TL) * Ld * Ld * math.exp(Ld / lam) / (self.kc * (1.0 + Ld / lam))
        q1 = math.sqrt(q12)
        if q1 > self.charge_max:
            flags |= FLAG_LIMIT_CHARGE
            q1 = self.charge_max
        q2 = q1 if TL >= 0.0 else -q1
        TL_out = self.kc * q1 * q2 * math.exp(-Ld / lam) / (Ld * Ld) * (1.0 + Ld / lam)
        return PhysicalCommand(u=U.copy(), thrust_N=T, torque_Nm=tq, coulomb_N=TL_out,
                               q_C=np.array([q1, q2]), flags=flags)

    def safe_command(self) -> PhysicalCommand:
        return PhysicalCommand(u=np.zeros(NU), thrust_N=np.zeros(3), torque_Nm=np.zeros(2),
                               coulomb_N=0.0, q_C=np.zeros(2), flags=FLAG_SAFE | FLAG_INPUT_ERROR)

    def step(self, tau: float, X: np.ndarray) -> PhysicalCommand:
        """One control step: validation, law, physical conversion, limits."""
        X = np.asarray(X, dtype=float)
        if not self.valid_state(tau, X):
            return self.safe_command()
        return self.physical(self.control(tau, X), X)

    def command(self, tau: float, X: np.ndarray) -> tuple:
        """(u[6] before limits, TX, TY, TZ, Talpha, Tbeta, TL, q1, q2, flags), the fields of
        one `ctf-fsw eval` output line."""
        c = self.step(tau, X)
        return (c.u, float(c.thrust_N[0]), float(c.thrust_N[1]), float(c.thrust_N[2]),
                float(c.torque_Nm[0]), float(c.torque_Nm[1]), float(c.coulomb_N),
                float(c.q_C[0]), float(c.q_C[1]), int(c.flags))

    def eval_rows(self, taus: np.ndarray, Xs: np.ndarray) -> np.ndarray:
        """The `ctf-fsw eval` table for many inputs: (N,) taus, (N, 12) states -> (N, 15)."""
        taus = np.asarray(taus, dtype=float).reshape(-1)
        Xs = np.asarray(Xs, dtype=float).reshape(-1, NX)
        return np.array([self.step(float(t), Xk).row() for t, Xk in zip(taus, Xs)])


ThetaDController = ReferenceController


# ---------------------------------------------------------------------------------------------
# diagnostics (for the report; not a pass/fail of the paper's claims)


def series_ratios(ctrl: ReferenceController, X: np.ndarray, tau: float = math.inf
                  ) -> dict[str, float]:
    """||T1||/||T0|| and ||T2||/||T0|| (spectral and Frobenius norms) at X; by default with
    zeta = 1 (tau -> infinity), the size of the corrections once fully blended in."""
    T1, T2 = ctrl.series(tau, X)
    T0 = ctrl.d.T0
    n2 = lambda A: float(np.linalg.norm(A, 2))  # noqa: E731 - a one-line local formula
    nf = lambda A: float(np.linalg.norm(A))  # noqa: E731 - a one-line local formula
    return {"T1/T0": n2(T1) / n2(T0), "T2/T0": n2(T2) / n2(T0),
            "T1/T0_fro": nf(T1) / nf(T0), "T2/T0_fro": nf(T2) / nf(T0),
            "eps_rate_ratio": float(X[11] / X[5])}


def design_model_transient(ctrl: ReferenceController, t_end_s: float = 300.0,
                           max_steps: int = 2000) -> dict[str, Any]:
    """The length transient of the design model in closed loop.

    Integrates X' = f(X) + B(X) U(tau, X) (the controller's own model: no SRP, no disturbance,
    no limits, continuous control; RK45, rtol 1e-10) from X0 for t_end_s seconds (or
    max_steps steps, or until the state leaves the valid region) and returns the step state
    where eps'/eps is largest, with its tau. A diagnostic of the design, not of the plant
    (the plant and its SRP are ctfsil.model's).
    """
    from scipy.integrate import RK45

    def rhs(tau: float, X: np.ndarray) -> np.ndarray:
        return drift(X, ctrl.p) + B(X, ctrl.p) @ ctrl.control(tau, X)

    solver = RK45(rhs, 0.0, ctrl.d.X0.copy(), t_end_s * ctrl.omega, rtol=1e-10, atol=1e-16)
    best_tau, best_X, best_r = 0.0, ctrl.d.X0.copy(), -math.inf
    steps, status = 0, "finished"
    while solver.status == "running":
        if steps >= max_steps:
            status = "step budget"
            break
        solver.step()
        steps += 1
        X = solver.y
        if solver.status == "failed":
            status = "solver failed"
            break
        if not ReferenceController.valid_state(solver.t, X):
            status = "left the valid region"
            break
        r = X[11] / X[5]
        if r > best_r:
            best_tau, best_X, best_r = float(solver.t), X.copy(), float(r)
    return {"tau": best_tau, "t_s": best_tau / ctrl.omega, "X": best_X,
            "eps_rate_ratio": best_r, "Ld_m": float(best_X[5] * ctrl.l),
            "steps": steps, "status": status, "success": status == "finished"}


def diagnostics(ctrl: ReferenceController, eps_rate_ratios: Sequence[float] = (1.0, 10.0, 100.0),
                states: Mapping[str, np.ndarray] | None = None,
                transient: bool = True) -> dict[str, Any]:
    """Design diagnostics (for the report; not a pass/fail of the paper's claims).

    - T0's Riccati residual (relative to ||Q||) of scipy's solution and after refinement;
    - the closed-loop eigenvalues of Acl = A0 - G0 T0 at X0: fastest and slowest real parts
      (non-dimensional, per unit tau) and their time constants in seconds (1/(|Re| omega));
    - ||T1||/||T0||, ||T2||/||T0|| with zeta = 1 at X0 (zero by construction: Ad = Bd = 0
      there), at X0 with eps' = r eps for each r in eps_rate_ratios, at any extra named
      states, and (transient=True) at the largest eps'/eps of the design model's closed-loop
      length transient (design_model_transient), both with zeta = 1 and with zeta(tau) there.
    """
    d = ctrl.d
    ev = np.linalg.eigvals(d.Acl)
    re = ev.real
    i_fast, i_slow = int(np.argmin(re)), int(np.argmax(re))
    out: dict[str, Any] = {
        "care_residual": d.care_residual,
        "care_residual_scipy": d.care_residual_scipy,
        "eig_Acl": ev,
        "hurwitz": bool(np.all(re < 0.0)),
        "eig_fastest": complex(ev[i_fast]),
        "eig_slowest": complex(ev[i_slow]),
        "tconst_fastest_s": float(1.0 / (abs(re[i_fast]) * ctrl.omega)),
        "tconst_slowest_s": float(1.0 / (abs(re[i_slow]) * ctrl.omega)),
        "eig_A0": np.linalg.eigvals(d.A0),
        "norm_T0": float(np.linalg.norm(d.T0, 2)),
    }
    ratios: dict[str, dict[str, float]] = {"X0": series_ratios(ctrl, d.X0)}
    for r in eps_rate_ratios:
        X = d.X0.copy()
        X[11] = r * X[5]
        ratios[f"X0 with eps'/eps={r:g}"] = series_ratios(ctrl, X)
    for name, X in (states or {}).items():
        ratios[name] = series_ratios(ctrl, np.asarray(X, dtype=float))
    if transient:
        tr = design_model_transient(ctrl)
        out["transient"] = tr
        ratios["transient peak eps'/eps, zeta=1"] = series_ratios(ctrl, tr["X"])
        ratios["transient peak eps'/eps, zeta(tau)"] = series_ratios(ctrl, tr["X"], tr["tau"])
    out["ratios"] = ratios
    return out
