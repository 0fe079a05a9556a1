"""Smoothing-error lag covariance against the batch posterior of the stacked states.

Independent reference: for a linear-Gaussian system the smoothed errors' cross-covariance
Cov(x_i, x_j | all data) is a block of the posterior covariance of the stacked state
X = (x_0, ..., x_{E-1}), computed here directly from the joint prior and all the
measurements at once (no filter, no smoother recursion).
"""

import numpy as np
from reference import random_system

from navhealth.estimation._smoother_kernels import lag_chains_step, smoother_gain_apply
from navhealth.estimation.linear import run_linear_filter
from navhealth.estimation.smoother import smooth_ud_rts


def _batch_posterior(s) -> np.ndarray:
    """(E n, E n) posterior covariance of the stacked states from the joint Gaussian."""
    E, n = s.x_true.shape
    Sig = np.zeros((E * n, E * n))
    # joint prior: x_{i+1} = Phi_i x_i + G_i w_i
    T = [np.eye(n)]  # transition from 0 to i
    for i in range(1, E):
        T.append(s.Phi[i - 1] @ T[-1])
    Q = [s.G[i] @ np.diag(s.q[i]) @ s.G[i].T for i in range(E - 1)]
    for i in range(E):
        for j in range(i, E):
            # Cov(x_j, x_i) = Phi_{j<-i} Cov(x_i, x_i)
            if j == i:
                C = T[i] @ s.P0 @ T[i].T
                for k in range(i):  # noise injected at step k -> k+1, propagated to i
                    Pk = np.eye(n)
                    for ll in range(k + 1, i):
                        Pk = s.Phi[ll] @ Pk
                    C += Pk @ Q[k] @ Pk.T
                Sig[i * n : (i + 1) * n, i * n : (i + 1) * n] = C
    for i in range(E):
        for j in range(i + 1, E):
            F = np.eye(n)
            for ll in range(i, j):
                F = s.Phi[ll] @ F
            C = F @ Sig[i * n : (i + 1) * n, i * n : (i + 1) * n]
            Sig[j * n : (j + 1) * n, i * n : (i + 1) * n] = C
            Sig[i * n : (i + 1) * n, j * n : (j + 1) * n] = C.T
    rows, noise = [], []
    for i in range(E):
        for k in range(s.H.shape[1]):
            if np.isnan(s.z[i, k]):
                continue
            h = np.zeros(E * n)
            h[i * n : (i + 1) * n] = s.H[i, k]
            rows.append(h)
            noise.append(s.r[i, k])
    Hb, Rb = np.array(rows), np.diag(noise)
    S = Hb @ Sig @ Hb.T + Rb
    return Sig - Sig @ Hb.T @ np.linalg.solve(S, Hb @ Sig)


def _system(seed: int, n: int = 4, m: int = 2, E: int = 30):
    s = random_system(np.random.default_rng(seed), n, m, E, missing=0.1)
    rec = run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, s.z, s.r)
    return s, rec


def test_gain_chain_matches_batch_cross_covariance():
    s, rec = _system(11)
    E, n = s.x_true.shape
    Pb = _batch_posterior(s)
    sm = smooth_ud_rts(rec)
    Ps = np.einsum("eij,ej,ekj->eik", sm.U_smooth, sm.d_smooth, sm.U_smooth)
    j = E - 3
    W = Ps[j].copy()
    Y = np.zeros_like(W)
    worst = 0.0
    for i in range(j - 1, -1, -1):  # W <- C_i W: Cov(e_i, e_j)
        smoother_gain_apply(rec.P_post[i], rec.U_prior[i + 1], rec.d_prior[i + 1], s.Phi[i], W, Y)
        ref = Pb[i * n : (i + 1) * n, j * n : (j + 1) * n]
        worst = max(worst, np.max(np.abs(W - ref)) / np.max(np.abs(Pb)))
    assert worst < 1e-10


def test_lag_chains_sample_every_start_and_lag():
    s, rec = _system(12, n=3, m=2, E=40)
    E, n = s.x_true.shape
    Pb = _batch_posterior(s)
    sm = smooth_ud_rts(rec)
    Ps = np.einsum("eij,ej,ekj->eik", sm.U_smooth, sm.d_smooth, sm.U_smooth)
    states = np.array([0, 2], np.int64)
    step, stride, Lg = 2, 5, 6  # lags 0, 2, .., 12 from starts 0, 5, .., 35
    Q = (E - 1) // stride + 1
    out = np.full((Q, Lg + 1, states.size), np.nan)
    n_slots = Lg * step // stride + 2
    chW = np.zeros((n, n_slots * states.size))
    ch_q = -np.ones(n_slots, np.int64)
    Y = np.zeros_like(chW)
    for i in range(E - 1, -1, -1):
        P = rec.P_post[i]
        LP = np.eye(n) - np.linalg.solve(P, Ps[i])  # so that P - P LP = P_{i|E}
        nxt = min(i + 1, E - 1)
        lag_chains_step(i, P, LP, rec.U_prior[nxt], rec.d_prior[nxt], s.Phi[i], states, step,
                        stride, chW, ch_q, out, Y)  # fmt: skip
    checked = 0
    for q in range(Q):
        j = q * stride
        for lg in range(Lg + 1):
            i = j - lg * step
            for si, k in enumerate(states):
                if i < 0:
                    assert np.isnan(out[q, lg, si])
                    continue
                ref = Pb[i * n + k, j * n + k]
                assert abs(out[q, lg, si] - ref) <= 1e-9 * np.max(np.abs(Pb)), (q, lg, k)
                checked += 1
    assert checked == 90  # every (start, lag) pair that stays inside the flight
