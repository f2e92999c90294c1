"""An independent construction of F_e, the SDC matrix about the target (docs/control.md,
"F_e: the integrated-Jacobian oracle"; docs/control.md §8).

The flight software (fsw/core/ctf_sdc.c `ctf_sdc_Fe`) and its Python transliteration
(`ctfsil.control.sdc_target_matrix`) build F_e from divided differences of the drift along a
path that changes one component at a time. This module builds a different matrix with the
same defining property, by the fundamental theorem of calculus along the straight segment
from Xr to X:

    f(X) - f(Xr) = [ int_0^1 J(Xr + s (X - Xr)) ds ] (X - Xr),    F_e(X) := int_0^1 J ds,

with J = df/dX the Jacobian of the controller's drift f (`ctfsil.control.drift`, docs/model.md
§3 without U and d) taken by complex step, and the integral by Gauss-Legendre
quadrature. Nothing here shares the path, the steps h_j or the central-difference switch
of the divided differences: what the two constructions must share is only what any valid
factorization has, f(X) - f(Xr) = F_e(X)(X - Xr) and F_e(Xr) = J(Xr).

Conventions as in ctfsil.control: X = [x, y, z, alpha, beta, eps, x', y', z', alpha',
beta', eps'] (docs/model.md §1, Eq. 33), matrices row-major, A[..., i, j] = row i, column j.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss

from .control import NX, drift

__all__ = [
    "CS_STEP",
    "FE_NODES",
    "drift_jacobian",
    "gauss_legendre_01",
    "fe_integrated",
]

# complex-step size: the derivative is Im f(X + i h e_j) / h with a truncation error of
# O(h^2 f'''), zero in double precision at this h, and no subtraction (no cancellation)
CS_STEP = 1e-30
# Gauss-Legendre nodes of `fe_integrated` (tests/py/test_fe_oracle.py: doubling them
# changes F_e by less than 1e-13 of its norm on states near the design's path)
FE_NODES = 16


def drift_jacobian(X: np.ndarray, p: Any) -> np.ndarray:
    """J(X) = df/dX (12x12) of the drift f (`ctfsil.control.drift`, docs/model.md §3) by
    complex step: J[:, j] = Im f(X + i h e_j) / h, h = CS_STEP, all 12 columns in one
    vectorised call. Exact to rounding (no difference is taken). X: (..., 12) ->
    (..., 12, 12)."""
    X = np.asarray(X, dtype=float)
    if X.shape[-1] != NX:
        raise ValueError(f"state must have {NX} components, got shape {X.shape}")
    # Z[..., j, :] = X + i h e_j
    Z = X[..., None, :] + (1j * CS_STEP) * np.eye(NX)
    fz = drift(Z, p)  # fz[..., j, i] = f_i(X + i h e_j)
    return np.swapaxes(fz.imag, -1, -2) / CS_STEP


@lru_cache(maxsize=16)
def gauss_legendre_01(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes s_k and weights w_k on [0, 1] (sum w_k = 1): int_0^1 g ds =
    sum_k w_k g(s_k), exact for polynomials of degree 2 nodes - 1."""
    if nodes < 1:
        raise ValueError(f"nodes must be >= 1, got {nodes}")
    t, w = leggauss(int(nodes))
    s, w = 0.5 * (t + 1.0), 0.5 * w
    s.setflags(write=False)
    w.setflags(write=False)
    return s, w


def fe_integrated(X: np.ndarray, Xr: np.ndarray, p: Any, nodes: int = FE_NODES) -> np.ndarray:
    """F_e(X) = int_0^1 J(Xr + s (X - Xr)) ds about the target Xr (docs/control.md §8;
    docs/control.md, "F_e: the integrated-Jacobian oracle").

    J is `drift_jacobian` (complex step of the drift), the integral a `nodes`-point
    Gauss-Legendre rule on [0, 1]. Then f(X) - f(Xr) = F_e(X)(X - Xr) up to the quadrature
    error (exponentially small in `nodes` while f is analytic on the segment) and
    F_e(Xr) = J(Xr). Rows 0..5 (q' = q', linear) are the constant [0, I6] of their
    integrand, set exactly. The segment from Xr to X must stay in the model's domain (x != 0,
    cos beta != 0, eps > 0): it does when X and Xr are valid states with x of the same sign.
    X: (..., 12), Xr: (12,) -> (..., 12, 12).
    """
    X = np.asarray(X, dtype=float)
    Xr = np.asarray(Xr, dtype=float).reshape(NX)
    s, w = gauss_legendre_01(nodes)
    pts = Xr + s[:, None] * (X - Xr)[..., None, :]  # (..., nodes, 12)
    A = np.einsum("k,...kij->...ij", w, drift_jacobian(pts, p))
    A[..., :6, :] = 0.0
    A[..., np.arange(6), np.arange(6) + 6] = 1.0
    return A
