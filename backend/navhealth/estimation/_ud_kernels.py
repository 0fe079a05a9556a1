"""Private numba kernels of the U-D filter (ALGORITHMS.md §1, §2, §5).

All kernels trust their inputs: float64, C-contiguous, consistent shapes, r > 0. They are
``@numba.njit(cache=True)`` and may be called from other numba code (the INS/GNSS loop).
The public, validating wrappers live in :mod:`navhealth.estimation.ud` and
:mod:`navhealth.estimation.robust`.

Conventions: P = U diag(d) U' with U unit upper triangular; the strictly lower part of U is
kept at zero. Innovation nu = z - h @ x (Bierman's sign).
"""

import math

import numba
import numpy as np

#: Relative threshold below which a Gram-Schmidt remainder (or a UD pivot) counts as zero:
#: d_k <= EPS_REL * (weighted squared norm of the original row k) -> d_k = 0, column k of U = e_k.
EPS_REL = 1e-13

#: Robust modes understood by :func:`robust_weight` (and the public ``robust=`` strings).
MODE_NONE = 0
MODE_HUBER = 1
MODE_CHERNODAROV = 2
MODE_REJECT = 3


# --------------------------------------------------------------------------------------------
# U-D algebra helpers
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def ud_factorize(P, U_out, d_out):
    """P = U diag(d) U' (§1.4, Bierman 1977), written into U_out (n, n) and d_out (n,)."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            U_out[i, j] = 0.0
        U_out[i, i] = 1.0
    for j in range(n - 1, -1, -1):
        s = P[j, j]
        for k in range(j + 1, n):
            s -= d_out[k] * U_out[j, k] * U_out[j, k]  # d_j = P_jj - sum_{k>j} d_k U_jk^2
        if s <= EPS_REL * abs(P[j, j]) or s <= 0.0:
            d_out[j] = 0.0  # singular in this direction: U_ij = 0
            continue
        d_out[j] = s
        for i in range(j):
            t = P[i, j]
            for k in range(j + 1, n):
                t -= d_out[k] * U_out[i, k] * U_out[j, k]
            U_out[i, j] = t / s  # U_ij = (P_ij - sum_{k>j} d_k U_ik U_jk) / d_j
    return


@numba.njit(cache=True)
def ud_to_cov(U, d):
    """P = U diag(d) U' as a new (n, n) array."""
    n = U.shape[0]
    P = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(j, n):  # U upper: U_ik = 0 for k < i, U_jk = 0 for k < j
                s += U[i, k] * d[k] * U[j, k]
            P[i, j] = s
            P[j, i] = s
    return P


@numba.njit(cache=True)
def ud_diag(U, d, out):
    """Variances P_kk = sum_{j>=k} U_kj^2 d_j without forming P; O(n^2)."""
    n = U.shape[0]
    for k in range(n):
        s = 0.0
        for j in range(k, n):
            s += U[k, j] * U[k, j] * d[j]
        out[k] = s
    return


@numba.njit(cache=True)
def ud_matvec(U, d, v, out):
    """out = U diag(d) U' v in O(n^2); out must not alias v."""
    n = U.shape[0]
    w = np.empty(n)
    for j in range(n):  # w = d * (U' v)
        s = 0.0
        for i in range(j + 1):
            s += U[i, j] * v[i]
        w[j] = d[j] * s
    for i in range(n):  # out = U w
        s = 0.0
        for j in range(i, n):
            s += U[i, j] * w[j]
        out[i] = s
    return


@numba.njit(cache=True)
def innovation_variance(U, d, h, r):
    """alpha = h U D U' h' + r (predicted innovation variance), O(n^2)."""
    n = U.shape[0]
    f = np.zeros(n)
    _ut_h_into(U, h, f)
    a = r
    for j in range(n):
        a += d[j] * f[j] * f[j]
    return a


@numba.njit(cache=True)
def _ut_h_into(U, h, f):
    """f += U' h for unit upper triangular U (f zeroed by the caller), O(n nnz(h)).

    Each f_j = sum_{i<=j} U_ij h_i is accumulated over i in ascending order, skipping the
    zeros of h (an observation row has a few nonzeros): bit for bit the dense sum.
    """
    n = U.shape[0]
    for i in range(n):
        hi = h[i]
        if hi == 0.0:
            continue
        for j in range(i, n):
            f[j] += U[i, j] * hi


# --------------------------------------------------------------------------------------------
# §1.2 Bierman scalar measurement update
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def bierman_update(x, U, d, h, r, nu, K_out):
    """One scalar Bierman update, in place on x, U, d (§1.2).

    nu = z - h @ x is supplied by the caller (an error-state filter after reset has nu = z).
    K_out (n,) receives the applied gain P h' / alpha. Returns alpha = h P h' + r.
    """
    n = x.shape[0]
    f = np.zeros(n)
    g = np.empty(n)
    b = K_out  # b accumulates the unnormalised gain P h'
    _ut_h_into(U, h, f)  # f = U' h'
    for j in range(n):
        g[j] = d[j] * f[j]  # g = d o f
    a_prev = r
    for k in range(n):
        a_k = a_prev + f[k] * g[k]  # a_k = a_{k-1} + f_k g_k
        d[k] = d[k] * a_prev / a_k  # d_k <- d_k a_{k-1} / a_k
        b[k] = g[k]
        lam = -f[k] / a_prev
        for i in range(k):
            u_old = U[i, k]
            U[i, k] = u_old + lam * b[i]  # U_ik <- U_ik + lam b_i
            b[i] = b[i] + u_old * g[k]  # b_i <- b_i + U_ik(old) g_k
        a_prev = a_k
    alpha = a_prev  # alpha = h P h' + r
    for i in range(n):
        b[i] = b[i] / alpha  # K = b / alpha
        x[i] += b[i] * nu  # x <- x + K nu
    return alpha


# --------------------------------------------------------------------------------------------
# §2 MWGS / Thornton time update
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def mwgs(W, Dw, U_out, d_out):
    """U diag(d) U' = W diag(Dw) W' by modified weighted Gram-Schmidt (§2).

    W (n, N) is overwritten (its rows are orthogonalised); Dw (N,) >= 0. Results go to
    U_out (n, n), unit upper triangular, and d_out (n,).
    """
    n = W.shape[0]
    N = W.shape[1]
    c = np.empty(N)
    scale = np.empty(n)
    for k in range(n):  # weighted squared norms of the original rows, for the zero test
        s = 0.0
        for l in range(N):
            s += Dw[l] * W[k, l] * W[k, l]
        scale[k] = s
    for i in range(n):
        for j in range(n):
            U_out[i, j] = 0.0
        U_out[i, i] = 1.0
    for k in range(n - 1, -1, -1):
        s = 0.0
        for l in range(N):
            c[l] = Dw[l] * W[k, l]  # c = Dw o W[k, :]
            s += W[k, l] * c[l]  # d_k = W[k, :] . c
        if s <= EPS_REL * scale[k] or s <= 0.0:
            d_out[k] = 0.0  # U[:k, k] = 0 already
            continue
        d_out[k] = s
        for l in range(N):
            c[l] = c[l] / s
        for j in range(k):
            u = 0.0
            for l in range(N):
                u += W[j, l] * c[l]
            U_out[j, k] = u  # U_jk = W[j, :] . c
            for l in range(N):
                W[j, l] -= u * W[k, l]  # W[j, :] <- W[j, :] - U_jk W[k, :]
    return


@numba.njit(cache=True)
def thornton_update(U, d, Phi, G, q, U_out, d_out):
    """Factors of Phi U D U' Phi' + G diag(q) G' into U_out, d_out (§2); inputs untouched.

    U_out/d_out may alias U/d (W is built first). Allocates the n x (n + p) workspace.
    """
    n = U.shape[0]
    p = G.shape[1]
    W = np.empty((n, n + p))
    Dw = np.empty(n + p)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(j + 1):  # (Phi U)_ij = sum_{k<=j} Phi_ik U_kj
                s += Phi[i, k] * U[k, j]
            W[i, j] = s
        for j in range(p):
            W[i, n + j] = G[i, j]
    for j in range(n):
        Dw[j] = d[j]
    for j in range(p):
        Dw[n + j] = q[j]
    mwgs(W, Dw, U_out, d_out)
    return


@numba.njit(cache=True)
def matvec_into(A, v, out):
    """out = A v (out must not alias v)."""
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * v[j]
        out[i] = s
    return


# --------------------------------------------------------------------------------------------
# §5 robust weights and adaptive inflation
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def huber_weight(u, c):
    """Huber weight w = psi(u)/u = min(1, c/|u|) (§5.1)."""
    a = abs(u)
    if a <= c:
        return 1.0
    return c / a


@numba.njit(cache=True)
def chernodarov_weight(u):
    """Chernodarov three-zone weight psi(u)/u: 1 (|u|<=3), 1/3 (3<|u|<=6), 1/|u| (|u|>6)."""
    a = abs(u)
    if a <= 3.0:
        return 1.0
    if a <= 6.0:
        return 1.0 / 3.0
    return 1.0 / a


@numba.njit(cache=True)
def robust_weight(u, mode, c):
    """Weight of the normalised innovation u for a MODE_* code; c is the Huber/reject limit."""
    if mode == MODE_HUBER:
        return huber_weight(u, c)
    if mode == MODE_CHERNODAROV:
        return chernodarov_weight(u)
    if mode == MODE_REJECT:
        return 1.0 if abs(u) <= c else 0.0
    return 1.0


@numba.njit(cache=True)
def adaptive_inflation(U, d, h, r_eff, nu, thr):
    """Prior inflation D <- s_a D (§5.3, Form A); returns s_a (1.0 when not needed).

    With c = h P h' and r_eff = r/w, if nu^2/thr > r_eff + c then
    s_a = (nu^2/thr - r_eff)/c, so that nu^2/(s_a c + r_eff) = thr. This equals the
    YAFL form s_a = (psi' nu^2/thr - r)/(psi' c) with psi' = w. d is scaled in place.
    """
    c = innovation_variance(U, d, h, 0.0)  # c = h P h'
    t = nu * nu / thr
    if c <= 0.0 or t <= r_eff + c:
        return 1.0
    s_a = (t - r_eff) / c
    for k in range(d.shape[0]):
        d[k] *= s_a
    return s_a


@numba.njit(cache=True)
def scalar_update(x, U, d, h, r_nom, nu, mode, c, adaptive, thr, K_out, stats):
    """Full robust/adaptive scalar channel (§5 order), in place on x, U, d.

    stats (8,) receives [alpha_nom, beta, weight, r_eff, s_a, alpha_eff, u, used]; beta uses the
    nominal r (§1.3). A weight of 0 rejects the channel: x, U, d untouched, K_out = 0,
    r_eff = alpha_eff = inf, used = 0. Returns True when the update was applied.
    """
    alpha_nom = innovation_variance(U, d, h, r_nom)  # alpha_nom = h P h' + r_nom
    u = nu / math.sqrt(alpha_nom)
    w = robust_weight(u, mode, c)
    stats[0] = alpha_nom
    stats[1] = nu * nu / alpha_nom  # beta = nu^2 / alpha_nom
    stats[2] = w
    stats[6] = u
    if not (w > 0.0):
        for k in range(K_out.shape[0]):
            K_out[k] = 0.0
        stats[3] = np.inf
        stats[4] = 1.0
        stats[5] = np.inf
        stats[7] = 0.0
        return False
    r_eff = r_nom / w  # Form A: r_eff = r / w
    s_a = 1.0
    if adaptive:
        s_a = adaptive_inflation(U, d, h, r_eff, nu, thr)
    alpha_eff = bierman_update(x, U, d, h, r_eff, nu, K_out)
    stats[3] = r_eff
    stats[4] = s_a
    stats[5] = alpha_eff
    stats[7] = 1.0
    return True


# --------------------------------------------------------------------------------------------
# Generic linear forward filter (recording), used by linear.run_linear_filter
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def linear_forward(
    x0, U0, d0, Phi, G, q, H, z, r, mode, c, adaptive, thr,
    x_prior, U_prior, d_prior, x_post, U_post, d_post,
    nu, alpha_nom, beta, r_eff, alpha_eff, weight, s_a, K, used,
):  # fmt: skip
    """Forward U-D filter over E epochs, recording everything (see linear.LinearRecord).

    Epoch 0: measurement update at the prior (x0, U0, d0). Epoch i >= 1: Thornton with
    Phi[i-1], G[i-1], q[i-1], then the scalar channels j = 0..m-1 in order; z[i, j] NaN means
    the channel is missing (used = False, nu = NaN).
    """
    E = z.shape[0]
    m = z.shape[1]
    n = x0.shape[0]
    x = x0.copy()
    Uw = U0.copy()
    dw = d0.copy()
    xt = np.empty(n)
    stats = np.empty(8)
    Kj = np.empty(n)
    for i in range(E):
        if i > 0:
            thornton_update(Uw, dw, Phi[i - 1], G[i - 1], q[i - 1], Uw, dw)
            matvec_into(Phi[i - 1], x, xt)  # x- = Phi x+
            x[:] = xt
        x_prior[i] = x
        U_prior[i] = Uw
        d_prior[i] = dw
        for j in range(m):
            zj = z[i, j]
            hj = H[i, j]
            if math.isnan(zj):
                nu[i, j] = np.nan
                alpha_nom[i, j] = innovation_variance(Uw, dw, hj, r[i, j])
                beta[i, j] = np.nan
                r_eff[i, j] = np.inf
                alpha_eff[i, j] = np.inf
                weight[i, j] = 0.0
                s_a[i, j] = 1.0
                K[i, j] = 0.0
                used[i, j] = False
                continue
            s = zj
            for k in range(n):
                s -= hj[k] * x[k]  # nu = z - h x
            nu[i, j] = s
            ok = scalar_update(x, Uw, dw, hj, r[i, j], s, mode, c, adaptive, thr, Kj, stats)
            alpha_nom[i, j] = stats[0]
            beta[i, j] = stats[1]
            weight[i, j] = stats[2]
            r_eff[i, j] = stats[3]
            s_a[i, j] = stats[4]
            alpha_eff[i, j] = stats[5]
            K[i, j] = Kj
            used[i, j] = ok
        x_post[i] = x
        U_post[i] = Uw
        d_post[i] = dw
    return
