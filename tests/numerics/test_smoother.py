"""mBF and UD-RTS smoothers against textbook RTS, filterpy, pykalman and Monte Carlo."""

import numpy as np
import pytest
from filterpy.kalman import rts_smoother
from pykalman import KalmanFilter as PyKalman
from reference import joseph_kf, random_system, rel_err, rts_reference

from navhealth.estimation import _ud_kernels as K
from navhealth.estimation.linear import run_linear_filter
from navhealth.estimation.smoother import (
    smooth_mbf,
    smooth_mbf_arrays,
    smooth_ud_rts,
)
from navhealth.estimation.ud import ud_factorize


def _run(s, **kw):
    return run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, s.z, s.r, **kw)


def _udcov(U, d):
    return np.einsum("eij,ej,ekj->eik", U, d, U)


@pytest.mark.parametrize("n,m", [(5, 3), (12, 5)])
def test_mbf_equals_rts_filterpy_pykalman(n, m):
    rng = np.random.default_rng(200 + n)
    s = random_system(rng, n, m, E=40, missing=0.0)
    s.z[7] = np.nan  # one epoch without data (pykalman skips masked epochs)
    rec = _run(s)
    sm = smooth_mbf(rec, keep_lambda=True)
    ref = joseph_kf(s)
    xs, Ps = rts_reference(ref.x_post, ref.P_post, ref.x_prior, ref.P_prior, s.Phi)
    fx, fP, _, _ = rts_smoother(ref.x_post, ref.P_post, s.Phi, s.Q)
    pk = PyKalman(
        transition_matrices=s.Phi, observation_matrices=s.H, transition_covariance=s.Q,
        observation_covariance=np.einsum("em,mk->emk", s.r, np.eye(m)),
        transition_offsets=np.zeros(n), observation_offsets=np.zeros(m),
        initial_state_mean=s.x0, initial_state_covariance=s.P0,
    )  # fmt: skip
    px, pP = pk.smooth(np.ma.masked_invalid(s.z))
    for x_ref, P_ref in ((xs, Ps), (fx, fP), (px, pP)):
        assert rel_err(sm.x_smooth, x_ref) < 1e-8
        assert rel_err(sm.P_smooth, P_ref) < 1e-8
    # dP = P Lam P equals P_{i|i} - P_{i|E} from the independent textbook RTS
    assert rel_err(sm.dP, ref.P_post - Ps) < 1e-8
    np.testing.assert_allclose(sm.dP_diag, np.einsum("eii->ei", sm.dP), rtol=1e-15)
    np.testing.assert_allclose(sm.d, rec.x_post - sm.x_smooth, rtol=0, atol=1e-13)
    P = rec.P_post
    np.testing.assert_allclose(sm.dP, P @ sm.Lambda @ P, rtol=1e-12, atol=1e-14)
    assert np.all(np.linalg.eigvalsh(sm.dP[:-1]) > -1e-12)  # PSD by construction


def test_mbf_equals_ud_rts_with_missing_and_robust():
    rng = np.random.default_rng(300)
    s = random_system(rng, 8, 4, E=60, missing=0.2)
    hit = rng.random(s.z.shape) < 0.05
    s.z[hit] += 20.0
    rec = _run(s, robust="huber")
    sm = smooth_mbf(rec)
    u = smooth_ud_rts(rec)
    Ps = _udcov(u.U_smooth, u.d_smooth)
    assert rel_err(sm.x_smooth, u.x_smooth) < 1e-10
    assert rel_err(sm.P_smooth, Ps) < 1e-10
    assert np.all(np.diag(u.U_smooth[3]) == 1) and np.all(u.d_smooth >= 0)
    # P_{i|i} - P_{i|E} from the UD-RTS factors equals P Lam P
    assert rel_err(rec.P_post - Ps, sm.dP) < 1e-8


def test_rejected_channels_equal_missing():
    rng = np.random.default_rng(400)
    s = random_system(rng, 5, 3, E=50, missing=0.0)
    hit = rng.random(s.z.shape) < 0.08
    s.z[hit] += 50.0 * np.sqrt(s.r[hit])
    rec = _run(s, robust="reject", gate_c=4.0)
    assert np.array_equal(~rec.used, rec.weight == 0) and (~rec.used).sum() >= 5
    z_missing = np.where(rec.used, s.z, np.nan)
    s.z = z_missing
    rec2 = _run(s)
    a, b = smooth_mbf(rec), smooth_mbf(rec2)
    assert rel_err(a.x_smooth, b.x_smooth) < 1e-12
    assert rel_err(a.dP, b.dP) < 1e-12


def test_testability_guard_at_last_epoch():
    rng = np.random.default_rng(500)
    s = random_system(rng, 4, 2, E=30, missing=0.0)
    sm = smooth_mbf(_run(s))
    assert np.all(sm.dP[-1] == 0.0) and np.all(sm.d[-1] == 0.0)
    assert not sm.testable[-1].any() and np.all(np.isnan(sm.beta_s[-1]))
    assert sm.testable[:-1].all()  # generic system: smoothing adds information elsewhere
    P_diag = sm.P_smooth_diag + sm.dP_diag
    np.testing.assert_array_equal(sm.testable, (sm.dP_diag > 0) & (sm.dP_diag >= 0.01 * P_diag))
    sm_hi = smooth_mbf(_run(s), eps_t=0.999, full=False)
    assert sm_hi.dP is None and not sm_hi.testable.any()
    b = sm.beta_s[sm.testable]
    np.testing.assert_allclose(b, sm.d[sm.testable] ** 2 / sm.dP_diag[sm.testable])


def test_arrays_interface_float32_and_closed_loop():
    rng = np.random.default_rng(600)
    s = random_system(rng, 6, 3, E=40, missing=0.1)
    rec = _run(s)
    sm = smooth_mbf(rec)
    f32 = [a.astype(np.float32) for a in (rec.U_post, rec.d_post, rec.Phi, rec.H, rec.nu)]
    U32, d32, Phi32, H32, nu32 = f32
    s32 = smooth_mbf_arrays(
        rec.x_post, U32, d32, Phi32, H32, nu32, rec.alpha_eff.astype(np.float32),
        rec.K.astype(np.float32), rec.used,
    )  # fmt: skip
    assert s32.x_smooth.dtype == np.float64
    assert rel_err(s32.d, sm.d) < 1e-4 and rel_err(s32.dP, sm.dP) < 1e-4

    # closed loop: error-state filter reset to zero after every epoch, x_post = pre-reset value
    E, m, n = s.H.shape
    U, d = ud_factorize(s.P0)
    c = s.x0.copy()
    dx_rec, U_rec, d_rec = np.empty((E, n)), np.empty((E, n, n)), np.empty((E, n))
    nu, al, Kr = np.zeros((E, m)), np.ones((E, m)), np.zeros((E, m, n))
    c_prior = np.empty((E, n))
    for i in range(E):
        if i > 0:
            K.thornton_update(U, d, s.Phi[i - 1], s.G[i - 1], s.q[i - 1], U, d)
            c = s.Phi[i - 1] @ c
        c_prior[i] = c
        dx = np.zeros(n)
        for j in np.flatnonzero(~np.isnan(s.z[i])):
            nu[i, j] = s.z[i, j] - s.H[i, j] @ (c + dx)
            al[i, j] = K.bierman_update(dx, U, d, s.H[i, j], s.r[i, j], nu[i, j], Kr[i, j])
        dx_rec[i], U_rec[i], d_rec[i] = dx, U, d
        c = c + dx  # feedback and reset
    cl = smooth_mbf_arrays(dx_rec, U_rec, d_rec, s.Phi, s.H, nu, al, Kr, ~np.isnan(s.z))
    # the known corrections do not change d; the smoothed total = corrections - d
    assert rel_err(cl.d, sm.d) < 1e-9
    assert rel_err(c_prior + dx_rec - cl.d, sm.x_smooth) < 1e-9
    np.testing.assert_allclose(cl.dP, sm.dP, rtol=1e-9, atol=1e-12)


def _toy():
    """§9 toy: position, velocity, two Gauss-Markov biases (300 s, 100 s), 2 channels, 1 Hz."""
    dt, E = 1.0, 400
    a1, a2 = np.exp(-dt / 300.0), np.exp(-dt / 100.0)
    Phi = np.array([[1, dt, 0, 0], [0, 1, dt, 0], [0, 0, a1, 0], [0, 0, 0, a2]], float)
    sig = np.array([1e-3, 2e-3, 0.05])  # velocity random walk, GM sigmas
    q = np.array([sig[0] ** 2, sig[1] ** 2 * (1 - a1**2), sig[2] ** 2 * (1 - a2**2)])
    G = np.zeros((4, 3))
    G[1, 0] = G[2, 1] = G[3, 2] = 1.0
    H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 1.0]])
    r = np.array([1.0, 0.01])
    P0 = np.diag([4.0, 0.1, sig[1] ** 2, sig[2] ** 2])
    return dt, E, Phi, G, q, H, r, P0


def test_monte_carlo_cov_of_d_and_beta_s():
    _, E, Phi, G, q, H, r, P0 = _toy()
    rng = np.random.default_rng(900)
    runs, check = 200, [50, 150, 250, 350]
    D = np.empty((runs, len(check), 4))
    betas, J = [], np.empty((runs, len(check)))
    Lq, L0 = np.sqrt(q), np.linalg.cholesky(P0)
    for k in range(runs):
        x = L0 @ rng.standard_normal(4)
        z = np.empty((E, 2))
        for i in range(E):
            if i > 0:
                x = Phi @ x + G @ (Lq * rng.standard_normal(3))
            z[i] = H @ x + np.sqrt(r) * rng.standard_normal(2)
        sm = smooth_mbf(run_linear_filter(np.zeros(4), P0, Phi, G, q, H, z, r), full=True)
        D[k] = sm.d[check]
        betas.append(sm.beta_s[sm.testable])
        for c, i in enumerate(check):
            J[k, c] = sm.d[i] @ np.linalg.solve(sm.dP[i], sm.d[i])
    dP = sm.dP[check]  # deterministic: the same for every run of a linear KF
    for c in range(len(check)):
        ratio = np.var(D[:, c], axis=0) / np.diag(dP[c])
        assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
        S = np.cov(D[:, c].T)
        W = np.linalg.cholesky(np.linalg.inv(dP[c]))  # whitened sample cov ~ I
        assert np.max(np.abs(W.T @ S @ W - np.eye(4))) < 0.4
    b = np.concatenate(betas)
    assert abs(b.mean() - 1.0) < 0.1 and 1.4 < b.var() < 2.8  # chi2(1): mean 1, var 2
    assert abs(J.mean() - 4.0) < 0.4  # full-vector J ~ chi2(4)
