"""Fixed-interval smoothing from a recorded U-D forward pass (ALGORITHMS.md §3).

Notes
-----
Primary: the scalar-sequential modified Bryson-Frazier smoother (§3.1). It replays the recorded
applied quantities (h, nu, alpha_eff, K, used) backwards and returns d_i = x_{i|i} - x_{i|E} =
P_{i|i} lam_i and its covariance dP_i = P_{i|i} Lam_i P_{i|i} = P_{i|i} - P_{i|E} directly (never
by subtraction). Secondary: RTS in U-D form (§3.2), giving U-D factors of P_{i|E}.

For a closed-loop (feedback/reset) filter pass the pre-reset estimate as x_post; d is unchanged
by the known corrections, and the smoothed total equals the accumulated correction minus d.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _smoother_kernels as _sk
from .linear import LinearRecord

Array = NDArray[np.float64]

#: Default testability ratio: test state k at epoch i only if dP_kk >= EPS_T * P_kk (§3.4).
EPS_T = 0.01


@dataclass(frozen=True)
class Smoothed:
    """Result of the mBF smoother; arrays stacked on epoch axis 0 (E epochs, n states)."""

    x_smooth: Array  #: (E, n) x_{i|E}
    d: Array  #: (E, n) x_{i|i} - x_{i|E} = P_{i|i} lam_i
    dP_diag: Array  #: (E, n) diag of dP_i
    P_smooth_diag: Array  #: (E, n) diag of P_{i|E} = diag(P_{i|i}) - diag(dP_i)
    testable: NDArray[np.bool_]  #: (E, n) dP_kk > 0 and dP_kk >= eps_t P_kk
    beta_s: Array  #: (E, n) d_k^2 / dP_kk where testable, NaN elsewhere (chi2(1) under H0)
    lam: Array  #: (E, n) lam_i at the posterior level of epoch i
    eps_t: float  #: testability ratio used
    dP: Array | None = None  #: (E, n, n) P Lam P = Cov(d_i), when full=True
    P_smooth: Array | None = None  #: (E, n, n) P_{i|i} - dP_i, when full=True
    Lambda: Array | None = None  #: (E, n, n) Lam_i, when keep_lambda=True


class UDSmoothed(NamedTuple):
    """Result of the UD-RTS smoother: x_{i|E} and U-D factors of P_{i|E}."""

    x_smooth: Array  #: (E, n)
    U_smooth: Array  #: (E, n, n) unit upper triangular
    d_smooth: Array  #: (E, n)


def _arr(name: str, A: ArrayLike, shape: tuple[int, ...], E: int | None = None) -> NDArray:
    """C-contiguous float32/float64 array (others become float64) with a shape check."""
    A = np.asarray(A)
    if A.dtype not in (np.float32, np.float64):
        A = A.astype(np.float64)
    A = np.ascontiguousarray(A)
    ok = A.shape == shape if E is None else (A.shape[1:] == shape[1:] and A.shape[0] >= E)
    if not ok:
        raise ValueError(f"{name} must have shape {shape}; got {A.shape}")
    return A


def smooth_mbf_arrays(
    x_post: ArrayLike,
    U_post: ArrayLike,
    d_post: ArrayLike,
    Phi: ArrayLike,
    H: ArrayLike,
    nu: ArrayLike,
    alpha: ArrayLike,
    K: ArrayLike,
    used: ArrayLike,
    *,
    eps_t: float = EPS_T,
    full: bool = True,
    keep_lambda: bool = False,
) -> Smoothed:
    """Modified Bryson-Frazier smoother (§3.1) from plain recorded arrays.

    Parameters
    ----------
    x_post : array_like, shape (E, n)
        Posterior estimates x_{i|i} (closed loop: the pre-reset estimates).
    U_post, d_post : array_like, shapes (E, n, n), (E, n)
        Factors of P_{i|i}.
    Phi : array_like, shape (E-1 or more, n, n)
        Phi[i] maps epoch i to i+1.
    H : array_like, shape (E, m, n)
        Channel rows in processing order.
    nu, alpha : array_like, shape (E, m)
        Innovations and the *applied* innovation variances (alpha_eff).
    K : array_like, shape (E, m, n)
        Applied gains.
    used : array_like of bool, shape (E, m)
        Whether each update was applied (missing and weight-0 channels are skipped).
    eps_t : float
        Testability ratio (§3.4).
    full : bool
        Also return full dP and P_smooth (E, n, n).
    keep_lambda : bool
        Also return Lambda (E, n, n).

    Returns
    -------
    Smoothed

    Notes
    -----
    float32 storage is accepted (accumulation is float64); each distinct dtype combination
    compiles the kernel once (cached on disk).
    """
    x_post = np.asarray(x_post)
    if x_post.ndim != 2:
        raise ValueError(f"x_post must be (E, n); got {x_post.shape}")
    E, n = x_post.shape
    H = np.asarray(H)
    if H.ndim != 3:
        raise ValueError(f"H must be (E, m, n); got {H.shape}")
    m = H.shape[1]
    x_post = _arr("x_post", x_post, (E, n))
    U_post = _arr("U_post", U_post, (E, n, n))
    d_post = _arr("d_post", d_post, (E, n))
    Phi = _arr("Phi", Phi, (E - 1, n, n), E=max(E - 1, 0))
    H = _arr("H", H, (E, m, n))
    nu = _arr("nu", nu, (E, m))
    alpha = _arr("alpha", alpha, (E, m))
    K = _arr("K", K, (E, m, n))
    used = np.ascontiguousarray(used, dtype=np.bool_)
    if used.shape != (E, m):
        raise ValueError(f"used must be ({E}, {m}); got {used.shape}")
    if not (0.0 <= eps_t < 1.0):
        raise ValueError(f"eps_t must be in [0, 1); got {eps_t}")
    if np.any(~(alpha[used] > 0)) or not np.all(np.isfinite(nu[used])):
        raise ValueError("used channels need alpha > 0 and finite nu")

    x_smooth, dx = np.empty((E, n)), np.empty((E, n))
    dP_diag, P_smooth_diag = np.empty((E, n)), np.empty((E, n))
    testable = np.empty((E, n), dtype=np.bool_)
    beta_s, lam = np.empty((E, n)), np.empty((E, n))
    dP = np.empty((E if full else 0, n, n))
    Lam = np.empty((E if keep_lambda else 0, n, n))
    _sk.mbf_backward(
        x_post, U_post, d_post, Phi, H, nu, alpha, K, used, float(eps_t),
        x_smooth, dx, dP_diag, P_smooth_diag, testable, beta_s, lam, dP, Lam,
    )  # fmt: skip
    P_smooth = None
    if full:
        U64, d64 = U_post.astype(np.float64), d_post.astype(np.float64)
        P_smooth = np.einsum("eij,ej,ekj->eik", U64, d64, U64) - dP  # P_{i|E} = P_{i|i} - dP
    return Smoothed(
        x_smooth=x_smooth, d=dx, dP_diag=dP_diag, P_smooth_diag=P_smooth_diag,
        testable=testable, beta_s=beta_s, lam=lam, eps_t=float(eps_t),
        dP=dP if full else None, P_smooth=P_smooth, Lambda=Lam if keep_lambda else None,
    )  # fmt: skip


def smooth_mbf(
    record: LinearRecord, *, eps_t: float = EPS_T, full: bool = True, keep_lambda: bool = False
) -> Smoothed:
    """Modified Bryson-Frazier smoother (§3.1) of a :class:`LinearRecord`.

    Replays the applied (effective) quantities: alpha_eff, K, and skips unused channels.
    See :func:`smooth_mbf_arrays` for the parameters.
    """
    r = record
    return smooth_mbf_arrays(
        r.x_post, r.U_post, r.d_post, r.Phi, r.H, r.nu, r.alpha_eff, r.K, r.used,
        eps_t=eps_t, full=full, keep_lambda=keep_lambda,
    )  # fmt: skip


def smooth_ud_rts_arrays(
    x_post: ArrayLike,
    U_post: ArrayLike,
    d_post: ArrayLike,
    x_prior: ArrayLike,
    U_prior: ArrayLike,
    d_prior: ArrayLike,
    Phi: ArrayLike,
    G: ArrayLike,
    q: ArrayLike,
) -> UDSmoothed:
    """RTS smoother in U-D form (§3.2) from plain arrays.

    Parameters
    ----------
    x_post, U_post, d_post : array_like, shapes (E, n), (E, n, n), (E, n)
        Posterior estimates and factors.
    x_prior, U_prior, d_prior : array_like, same shapes
        Priors x_{i|i-1} and factors of P_{i|i-1} (index 0 unused).
    Phi, G, q : array_like, shapes (E-1 or more, n, n), (.., n, p), (.., p)
        Step i -> i+1. The model must be the one the filter used: no adaptive prior
        inflation (use :func:`smooth_mbf` for those records), P_{i+1|i} nonsingular.

    Returns
    -------
    UDSmoothed
        In closed-loop mode x_prior is the post-reset zero; take states from §3.1 then.
    """
    x_post = np.asarray(x_post)
    if x_post.ndim != 2:
        raise ValueError(f"x_post must be (E, n); got {x_post.shape}")
    E, n = x_post.shape
    G = np.asarray(G)
    if G.ndim != 3:
        raise ValueError(f"G must be (E-1 or more, n, p); got {G.shape}")
    p = G.shape[2]
    args = [
        _arr("x_post", x_post, (E, n)),
        _arr("U_post", U_post, (E, n, n)),
        _arr("d_post", d_post, (E, n)),
        _arr("x_prior", x_prior, (E, n)),
        _arr("U_prior", U_prior, (E, n, n)),
        _arr("d_prior", d_prior, (E, n)),
        _arr("Phi", Phi, (E - 1, n, n), E=max(E - 1, 0)),
        _arr("G", G, (E - 1, n, p), E=max(E - 1, 0)),
        _arr("q", q, (E - 1, p), E=max(E - 1, 0)),
    ]
    x_s, U_s, d_s = np.empty((E, n)), np.empty((E, n, n)), np.empty((E, n))
    args += [x_s, U_s, d_s]
    _sk.ud_rts_backward(*args)
    return UDSmoothed(x_s, U_s, d_s)


def smooth_ud_rts(record: LinearRecord) -> UDSmoothed:
    """RTS smoother in U-D form (§3.2) of a :class:`LinearRecord` (no adaptive inflation)."""
    r = record
    if r.adaptive and np.any(r.s_a != 1.0):
        raise ValueError("record has adaptive prior inflation; UD-RTS cannot replay it, use mBF")
    return smooth_ud_rts_arrays(
        r.x_post, r.U_post, r.d_post, r.x_prior, r.U_prior, r.d_prior, r.Phi, r.G, r.q
    )
