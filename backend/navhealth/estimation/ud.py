"""U-D covariance factorisation and the Bierman / Thornton updates (ALGORITHMS.md §1, §2).

Notes
-----
P = U diag(d) U' with U unit upper triangular (n, n) and d (n,) >= 0. Innovation
nu = z - h @ x (Bierman's sign). These wrappers validate and copy; the numba kernels in
:mod:`navhealth.estimation._ud_kernels` (same names) work in place and may be called from
other numba code.
"""

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _ud_kernels as _k

Array = NDArray[np.float64]

#: Largest asymmetry accepted in ud_factorize, relative to max |P| (rounding of a product such
#: as Q diag(l) Q' reaches a few 1e-16 of its largest entry; 1e-10 leaves room, still refuses
#: a matrix that is not meant to be symmetric).
SYM_RTOL = 1e-10


class UD(NamedTuple):
    """U-D factors of a covariance P = U diag(d) U'."""

    U: Array  #: (n, n) unit upper triangular
    d: Array  #: (n,) non-negative diagonal


class ScalarUpdate(NamedTuple):
    """Result of one scalar Bierman measurement update."""

    x: Array  #: (n,) posterior estimate
    U: Array  #: (n, n) posterior unit upper factor
    d: Array  #: (n,) posterior diagonal factor
    nu: float  #: innovation z - h x_prior
    alpha: float  #: innovation variance h P h' + r
    K: Array  #: (n,) gain P h' / alpha


def _square(name: str, A: ArrayLike) -> Array:
    A = np.ascontiguousarray(A, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} must be square 2-D; got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} must be finite")
    return A


def _check_ud(U: ArrayLike, d: ArrayLike) -> tuple[Array, Array]:
    U = _square("U", U)
    d = np.ascontiguousarray(d, dtype=np.float64)
    n = U.shape[0]
    if d.shape != (n,):
        raise ValueError(f"d must have shape ({n},); got {d.shape}")
    if not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError("d must be finite and non-negative")
    if not np.allclose(np.diag(U), 1.0, rtol=0, atol=1e-12) or np.any(np.tril(U, -1) != 0):
        raise ValueError("U must be unit upper triangular")
    return U, d


def ud_factorize(P: ArrayLike) -> UD:
    """U-D factorisation P = U diag(d) U' (ALGORITHMS §1.4).

    Parameters
    ----------
    P : array_like, shape (n, n)
        Symmetric positive semi-definite covariance.

    Returns
    -------
    UD
        Factors; a pivot below ``EPS_REL * P_jj`` is set to d_j = 0 with column j of U = e_j
        (P singular in that direction).
    """
    P = _square("P", P)
    asym = float(np.max(np.abs(P - P.T), initial=0.0))
    scale = float(np.max(np.abs(P), initial=0.0))
    # Relative to the largest entry, not entry by entry: a product such as Q diag(l) Q' is
    # symmetric only to rounding of its largest terms, and that rounding differs between
    # BLAS kernels (an entry-wise rtol refused such a matrix on one CPU and not on another).
    if not asym <= SYM_RTOL * scale:
        raise ValueError(
            f"P must be symmetric: max |P - P'| = {asym:.3g} exceeds {SYM_RTOL:g} x max |P|"
            f" = {SYM_RTOL * scale:.3g}"
        )
    # The kernel reads one triangle; averaging makes the factors independent of which one.
    P = 0.5 * (P + P.T)
    if np.any(np.diag(P) < 0):
        raise ValueError("P must have a non-negative diagonal")
    n = P.shape[0]
    U = np.empty((n, n))
    d = np.empty(n)
    _k.ud_factorize(P, U, d)
    return UD(U, d)


def ud_to_cov(U: ArrayLike, d: ArrayLike) -> Array:
    """P = U diag(d) U' from U-D factors."""
    U, d = _check_ud(U, d)
    return _k.ud_to_cov(U, d)


def bierman_update(
    x: ArrayLike, U: ArrayLike, d: ArrayLike, h: ArrayLike, r: float, z: float
) -> ScalarUpdate:
    """One scalar measurement update z = h x + v, v ~ N(0, r), in U-D form (§1.2).

    Parameters
    ----------
    x : array_like, shape (n,)
        Prior estimate.
    U, d : array_like
        Prior factors, P = U diag(d) U'.
    h : array_like, shape (n,)
        Measurement row.
    r : float
        Measurement noise variance, > 0.
    z : float
        Measurement.

    Returns
    -------
    ScalarUpdate
        Posterior (x, U, d), innovation nu = z - h x, alpha = h P h' + r and gain K.
    """
    U, d = _check_ud(U, d)
    n = U.shape[0]
    x = np.array(x, dtype=np.float64).reshape(-1)
    h = np.ascontiguousarray(h, dtype=np.float64).reshape(-1)
    if x.shape != (n,) or h.shape != (n,):
        raise ValueError(f"x and h must have shape ({n},); got {x.shape}, {h.shape}")
    if not (np.isfinite(r) and r > 0):
        raise ValueError(f"r must be finite and > 0; got {r}")
    if not np.isfinite(z):
        raise ValueError("z must be finite")
    U, d = U.copy(), d.copy()
    nu = float(z - h @ x)  # nu = z - h x
    K = np.empty(n)
    alpha = _k.bierman_update(x, U, d, h, float(r), nu, K)
    return ScalarUpdate(x, U, d, nu, float(alpha), K)


def mwgs(W: ArrayLike, Dw: ArrayLike) -> UD:
    """Factor W diag(Dw) W' = U diag(d) U' by modified weighted Gram-Schmidt (§2).

    Parameters
    ----------
    W : array_like, shape (n, N)
    Dw : array_like, shape (N,), non-negative weights.
    """
    W = np.array(W, dtype=np.float64, order="C", ndmin=2)
    Dw = np.ascontiguousarray(Dw, dtype=np.float64)
    if W.ndim != 2 or Dw.shape != (W.shape[1],):
        raise ValueError(f"need W (n, N) and Dw (N,); got {W.shape}, {Dw.shape}")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(Dw))) or np.any(Dw < 0):
        raise ValueError("W, Dw must be finite and Dw >= 0")
    n = W.shape[0]
    U = np.empty((n, n))
    d = np.empty(n)
    _k.mwgs(W, Dw, U, d)
    return UD(U, d)


def thornton_update(U: ArrayLike, d: ArrayLike, Phi: ArrayLike, G: ArrayLike, q: ArrayLike) -> UD:
    """Time update of U-D factors: Phi U D U' Phi' + G diag(q) G' (Thornton MWGS, §2).

    Parameters
    ----------
    U, d : array_like
        Posterior factors at epoch i.
    Phi : array_like, shape (n, n)
        Transition i -> i+1.
    G : array_like, shape (n, p)
        Noise input matrix.
    q : array_like, shape (p,)
        Diagonal noise variances, >= 0. For a full Q factor it first (Q = U_Q D_Q U_Q',
        G <- G U_Q, q <- D_Q).
    """
    U, d = _check_ud(U, d)
    n = U.shape[0]
    Phi = _square("Phi", Phi)
    G = np.ascontiguousarray(G, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1)
    if Phi.shape != (n, n) or G.ndim != 2 or G.shape[0] != n or q.shape != (G.shape[1],):
        raise ValueError(f"shape mismatch: Phi {Phi.shape}, G {G.shape}, q {q.shape}, n={n}")
    if np.any(q < 0) or not np.all(np.isfinite(G)):
        raise ValueError("q must be >= 0 and G finite")
    U_out = np.empty((n, n))
    d_out = np.empty(n)
    _k.thornton_update(U, d, Phi, G, q, U_out, d_out)
    return UD(U_out, d_out)
