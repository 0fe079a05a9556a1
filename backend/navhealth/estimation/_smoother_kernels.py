"""Private numba kernels of the smoothers (ALGORITHMS.md §3.1 mBF, §3.2 UD-RTS).

They take plain arrays, so a closed-loop (feedback/reset) INS filter can feed them the same
recorded quantities as :func:`navhealth.estimation.linear.run_linear_filter`. Stored inputs
may be float32 or float64: every product is accumulated in float64 (per-epoch factors are
copied into float64 work arrays). Outputs are float64 and must be preallocated.

Index convention: epoch i = 0..E-1; Phi[i] maps epoch i to epoch i+1 (Phi[E-1] is unused);
channel j = 0..m-1 in processing order.
"""

import numba
import numpy as np

from ._ud_kernels import mwgs


@numba.njit(cache=True)
def _ud_to_cov_into(U, d, P):
    n = U.shape[0]
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(j, n):
                s += U[i, k] * d[k] * U[j, k]
            P[i, j] = s
            P[j, i] = s
    return


@numba.njit(cache=True)
def mbf_backward(
    x_post, U_post, d_post, Phi, H, nu, alpha, K, used, eps_t,
    x_smooth, dx, dP_diag, P_smooth_diag, testable, beta_s, lam_out, dP_full, Lam_full,
):  # fmt: skip
    """Scalar-sequential modified Bryson-Frazier backward pass (§3.1), O(n^2) per channel.

    Inputs: x_post (E, n) posterior estimates (for a closed-loop filter the pre-reset
    estimate), U_post (E, n, n), d_post (E, n) posterior factors, Phi (>=E-1, n, n),
    H (E, m, n) channel rows, nu (E, m) innovations, alpha (E, m) the applied
    (effective) innovation variances, K (E, m, n) applied gains, used (E, m) bool
    (False: missing or weight 0 -> skipped), eps_t testability ratio.
    Outputs: x_smooth = x_post - dx, dx = P lam, dP_diag = diag(P Lam P),
    P_smooth_diag = diag(P) - dP_diag, testable = dP_kk > 0 and dP_kk >= eps_t P_kk,
    beta_s = dx^2 / dP_kk where testable else NaN, lam_out (E, n) lambda at the posterior
    level, and, when their first dimension is E (else pass (0, n, n)), dP_full = P Lam P and
    Lam_full = Lambda.
    """
    E = x_post.shape[0]
    n = x_post.shape[1]
    m = H.shape[1]
    full = dP_full.shape[0] == E
    keep_lam = Lam_full.shape[0] == E
    lam = np.zeros(n)
    Lam = np.zeros((n, n))
    Uw = np.empty((n, n))
    dw = np.empty(n)
    P = np.empty((n, n))
    T = np.empty((n, n))
    v = np.empty(n)
    h = np.empty(n)
    kv = np.empty(n)
    F = np.empty((n, n))
    for i in range(E - 1, -1, -1):
        Uw[:, :] = U_post[i]
        dw[:] = d_post[i]
        _ud_to_cov_into(Uw, dw, P)  # P = P_{i|i}
        for a in range(n):
            s = 0.0
            for b in range(n):
                s += P[a, b] * lam[b]
            dx[i, a] = s  # d_i = P lam
            x_smooth[i, a] = x_post[i, a] - s  # x_{i|E} = x_{i|i} - P lam
        for a in range(n):  # T = Lam P
            for b in range(n):
                s = 0.0
                for c in range(n):
                    s += Lam[a, c] * P[c, b]
                T[a, b] = s
        for a in range(n):  # dP = P T = P Lam P (only the diagonal unless full)
            b0 = 0 if full else a
            b1 = n if full else a + 1
            for b in range(b0, b1):
                s = 0.0
                for c in range(n):
                    s += P[a, c] * T[c, b]
                if full:
                    dP_full[i, a, b] = s
                if a == b:
                    dP_diag[i, a] = s
        for a in range(n):
            dpk = dP_diag[i, a]
            P_smooth_diag[i, a] = P[a, a] - dpk
            ok = dpk > 0.0 and dpk >= eps_t * P[a, a]  # testability guard (§3.4)
            testable[i, a] = ok
            beta_s[i, a] = dx[i, a] ** 2 / dpk if ok else np.nan
            lam_out[i, a] = lam[a]
        if keep_lam:
            Lam_full[i] = Lam
        if i == 0:
            break
        for j in range(m - 1, -1, -1):  # reverse processing order
            if not used[i, j]:
                continue
            for a in range(n):
                h[a] = H[i, j, a]
                kv[a] = K[i, j, a]
            mbf_channel_step(lam, Lam, h, kv, np.float64(nu[i, j]), np.float64(alpha[i, j]), v)
        F[:, :] = Phi[i - 1]
        mbf_time_step(lam, Lam, F, T, v)
    return


@numba.njit(cache=True)
def mbf_channel_step(lam, Lam, h, K, nu, alpha, v):
    """Back through one scalar update (§3.1), O(n^2) by its rank-1 structure, in place.

    lam <- (I - K h)' lam - h' nu / alpha and
    Lam <- (I - K h)' Lam (I - K h) + h' h / alpha = Lam - h v' - v h' + (K' Lam K + 1/alpha) h h'
    with v = Lam K (workspace).
    """
    n = lam.shape[0]
    s = 0.0
    for a in range(n):
        s += K[a] * lam[a]
    s += nu / alpha
    for a in range(n):
        lam[a] -= h[a] * s
    sk = 0.0
    for a in range(n):
        t = 0.0
        for b in range(n):
            t += Lam[a, b] * K[b]
        v[a] = t  # v = Lam K
        sk += K[a] * t  # sk = K' Lam K
    sk += 1.0 / alpha
    # the rank-2 update only touches the rows and columns where h is nonzero (an observation
    # row has a few): elsewhere every term is an exact 0 * finite, so those entries are skipped
    for a in range(n):
        ha = h[a]
        if ha != 0.0:
            for b in range(n):
                Lam[a, b] += -ha * v[b] - v[a] * h[b] + sk * ha * h[b]
        else:
            va = v[a]
            for b in range(n):
                hb = h[b]
                if hb != 0.0:
                    Lam[a, b] += -ha * v[b] - va * hb + sk * ha * hb


@numba.njit(cache=True)
def mbf_time_step(lam, Lam, Phi, T, v):
    """Back across a time step: lam <- Phi' lam, Lam <- Phi' Lam Phi (symmetrised), in place.

    T (n, n) and v (n,) are workspaces; Phi is only read. The two products are BLAS calls
    (at n = 15 two to three times the speed of the loops; Lam is kept exactly symmetric by
    mirroring the upper triangle).
    """
    n = lam.shape[0]
    for a in range(n):
        s = 0.0
        for b in range(n):
            s += Phi[b, a] * lam[b]
        v[a] = s
    lam[:] = v
    np.dot(Lam, Phi, T)  # T = Lam Phi
    np.dot(Phi.T, T, Lam)  # Lam = Phi' T, then symmetrised from its upper triangle
    for a in range(n):
        for b in range(a + 1, n):
            Lam[b, a] = Lam[a, b]


@numba.njit(cache=True)
def ud_rts_backward(
    x_post, U_post, d_post, x_prior, U_prior, d_prior, Phi, G, q, x_s, U_s, d_s,
):  # fmt: skip
    """RTS smoother in U-D form (§3.2): x_s (E, n), U_s (E, n, n), d_s (E, n) of P_{i|E}.

    G (>=E-1, n, p), q (>=E-1, p): noise input of the step i -> i+1 (same index as Phi).
    A zero prior pivot d-_{i+1,k} = 0 is treated as a pseudo-inverse (that row of the
    smoother gain contributes nothing).
    """
    E = x_post.shape[0]
    n = x_post.shape[1]
    p = G.shape[2]
    Ni = 2 * n + p
    P = np.empty((n, n))
    Uw = np.empty((n, n))
    dw = np.empty(n)
    Up = np.empty((n, n))
    dp = np.empty(n)
    F = np.empty((n, n))
    Y = np.empty((n, n))
    A = np.empty((n, n))
    B = np.empty((n, n))
    W = np.empty((n, Ni))
    Dw = np.empty(Ni)
    e = np.empty(n)
    for a in range(n):
        x_s[E - 1, a] = x_post[E - 1, a]
        d_s[E - 1, a] = d_post[E - 1, a]
        for b in range(n):
            U_s[E - 1, a, b] = U_post[E - 1, a, b]
    for i in range(E - 2, -1, -1):
        Uw[:, :] = U_post[i]
        dw[:] = d_post[i]
        Up[:, :] = U_prior[i + 1]
        dp[:] = d_prior[i + 1]
        F[:, :] = Phi[i]
        _ud_to_cov_into(Uw, dw, P)
        for a in range(n):  # Y = Phi P = M'  (M = P Phi')
            for b in range(n):
                s = 0.0
                for c in range(n):
                    s += F[a, c] * P[c, b]
                Y[a, b] = s
        ud_solve_into(Up, dp, Y)  # Y <- P-^{-1} Y
        for a in range(n):  # A = Y' = P Phi' P-^{-1}
            for b in range(n):
                A[a, b] = Y[b, a]
        for a in range(n):  # e = x_{i+1|E} - x_{i+1|i}
            e[a] = x_s[i + 1, a] - x_prior[i + 1, a]
        for a in range(n):  # x_{i|E} = x_{i|i} + A e
            s = x_post[i, a]
            for b in range(n):
                s += A[a, b] * e[b]
            x_s[i, a] = s
        for a in range(n):  # B = I - A Phi
            for b in range(n):
                s = 1.0 if a == b else 0.0
                for c in range(n):
                    s -= A[a, c] * F[c, b]
                B[a, b] = s
        for a in range(n):
            for b in range(n):  # W[:, :n] = (I - A Phi) U_{i|i}
                s = 0.0
                for c in range(b + 1):
                    s += B[a, c] * Uw[c, b]
                W[a, b] = s
            for b in range(p):  # W[:, n:n+p] = A G
                s = 0.0
                for c in range(n):
                    s += A[a, c] * G[i, c, b]
                W[a, n + b] = s
            for b in range(n):  # W[:, n+p:] = A U_{i+1|E}
                s = 0.0
                for c in range(b + 1):
                    s += A[a, c] * U_s[i + 1, c, b]
                W[a, n + p + b] = s
        for a in range(n):
            Dw[a] = dw[a]
            Dw[n + p + a] = d_s[i + 1, a]
        for b in range(p):
            Dw[n + b] = q[i, b]
        mwgs(W, Dw, U_s[i], d_s[i])
    return


@numba.njit(cache=True)
def ud_solve_into(U, d, Y):
    """Y <- (U D U')^{-1} Y in place, for unit upper triangular U; Y is (n, c).

    Two triangular substitutions and a diagonal scaling, O(n^2 c); a zero pivot d_k = 0 is
    treated as a pseudo-inverse (that component contributes nothing).
    """
    n = U.shape[0]
    c_n = Y.shape[1]
    for b in range(c_n):  # Y <- U^{-1} Y (back substitution, unit upper)
        for a in range(n - 1, -1, -1):
            s = Y[a, b]
            for c in range(a + 1, n):
                s -= U[a, c] * Y[c, b]
            Y[a, b] = s
    for a in range(n):  # Y <- D^{-1} Y
        inv = 1.0 / d[a] if d[a] > 0.0 else 0.0
        for b in range(c_n):
            Y[a, b] *= inv
    for b in range(c_n):  # Y <- U'^{-1} Y (forward substitution, unit lower)
        for a in range(n):
            s = Y[a, b]
            for c in range(a):
                s -= U[c, a] * Y[c, b]
            Y[a, b] = s


@numba.njit(cache=True)
def smoother_gain_apply(P, U_prior, d_prior, Phi, W, Y):
    """W <- A_i W with the RTS smoother gain A_i = P_{i|i} Phi_i' P_{i+1|i}^{-1}, in place.

    P = P_{i|i} (n, n), U_prior/d_prior the U-D factors of P_{i+1|i}, Phi = Phi_i (i -> i+1),
    W (n, c) C-contiguous, Y (n, c) workspace. The gain is never formed: U^{-1} (unit upper
    triangular, O(n^3 / 6)) and then four BLAS products on all c columns. Chained backward from
    W = P_{j|E} this gives the smoothing errors' lag covariance
    Cov(e_{i|E}, e_{j|E}) = A_i A_{i+1} ... A_{j-1} P_{j|E} (de Jong & MacKinnon 1988).
    A zero pivot d_k = 0 is treated as a pseudo-inverse.
    """
    n = P.shape[0]
    Ui = np.empty((n, n))
    Z = np.empty_like(Y)
    _unit_upper_inverse_into(U_prior, Ui)
    np.dot(Ui, W, Z)
    for r in range(n):
        inv = 1.0 / d_prior[r] if d_prior[r] > 0.0 else 0.0
        for c in range(Z.shape[1]):
            Z[r, c] *= inv
    np.dot(Ui.T, Z, Y)  # P-^{-1} W
    np.dot(Phi.T, Y, Z)
    np.dot(P, Z, W)


@numba.njit(cache=True)
def _unit_upper_inverse_into(U, Ui):
    """Ui = U^{-1} of a unit upper triangular U, row by row from the last.

    Ui[r, c] = -sum_{k=r+1..c} U[r, k] Ui[k, c], accumulated over k in ascending order (the
    same value as the column-wise sum), the rows' entries side by side.
    """
    n = U.shape[0]
    for r in range(n - 1, -1, -1):
        for c in range(n):
            Ui[r, c] = 0.0
        for k in range(r + 1, n):
            u = U[r, k]
            for c in range(k, n):
                Ui[r, c] -= u * Ui[k, c]
        Ui[r, r] = 1.0


@numba.njit(cache=True)
def lag_chains_step(i, P, LP, U_next, d_next, Phi_next, states, step, stride, chW, ch_q, out, Y):
    """One backward epoch of the smoothing-error lag covariance, sampled (ALGORITHMS 6.2 step 7).

    Keeps chains Cov(e_{i|E}, e_{j_q|E})[:, states] for start epochs j_q = q * stride in the
    column blocks of chW (n, A S): slot a holds columns a S .. a S + S - 1 and start
    q = ch_q[a] (-1 when free). All chains advance together by the RTS gain
    (:func:`smoother_gain_apply` on all columns at once), and
    ``out[q, l, s] = Cov(e_{j_q - l step|E}, e_{j_q|E})`` of state ``states[s]`` is written
    for l = 0..out.shape[1]-1; a slot is freed after its last lag.

    Call at every epoch i = E-1 .. 0 in turn with P = P_{i|i}, LP = Lambda_i P (so
    P_{i|E} = P - P LP), and the prior factors U_next/d_next of P_{i+1|i} and the transition
    Phi_next (i -> i+1); the last three are ignored at i = E-1. Y (n, A S) workspace.
    A must exceed (out.shape[1] - 1) * step / stride + 1.
    """
    n = P.shape[0]
    S = states.shape[0]
    Lg = out.shape[1] - 1
    A = ch_q.shape[0]
    active = False
    for a in range(A):
        if ch_q[a] >= 0:
            active = True
    if active:
        smoother_gain_apply(P, U_next, d_next, Phi_next, chW, Y)  # every chain at once
        for a in range(A):
            q = ch_q[a]
            if q < 0:
                continue
            m = q * stride - i
            if m % step == 0:
                lg = m // step
                for s in range(S):
                    out[q, lg, s] = chW[states[s], a * S + s]
                if lg >= Lg:
                    ch_q[a] = -1
    if i % stride == 0:
        q = i // stride
        free = -1
        for a in range(A):
            if ch_q[a] < 0:
                free = a
                break
        if free < 0:
            raise ValueError("lag_chains_step: no free chain slot (too few slots for stride)")
        for r in range(n):
            for s in range(S):
                k = states[s]
                acc = P[r, k]
                for c in range(n):
                    acc -= P[r, c] * LP[c, k]
                chW[r, free * S + s] = acc  # column k of P_{i|E}
        for s in range(S):
            out[q, 0, s] = chW[states[s], free * S + s]
        ch_q[free] = q if Lg > 0 else -1
        if Lg == 0:
            for r in range(n):
                for s in range(S):
                    chW[r, free * S + s] = 0.0
