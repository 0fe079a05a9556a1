"""U-D factorisation, Bierman and Thornton updates, and the recording linear filter."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from reference import joseph_kf, random_spd, random_system, rel_err

from navhealth.estimation import _ud_kernels as K
from navhealth.estimation.linear import run_linear_filter
from navhealth.estimation.ud import (
    bierman_update,
    mwgs,
    thornton_update,
    ud_factorize,
    ud_to_cov,
)


def _is_unit_upper(U):
    return np.all(np.diag(U) == 1.0) and np.all(np.tril(U, -1) == 0.0)


@pytest.mark.parametrize("n", [1, 2, 5, 13, 22])
def test_ud_factorize_round_trip(n):
    rng = np.random.default_rng(n)
    P = random_spd(rng, n, cond=1e6)
    U, d = ud_factorize(P)
    assert _is_unit_upper(U) and np.all(d > 0)
    assert rel_err(ud_to_cov(U, d), P) < 1e-12
    # independent check: d_n = P_nn, and det P = prod d
    assert d[-1] == pytest.approx(P[-1, -1], rel=1e-14)
    assert np.prod(d) == pytest.approx(np.linalg.det(P), rel=1e-9)


@pytest.mark.parametrize("n", [5, 22, 40])
def test_ud_factorize_accepts_rounding_asymmetry(n):
    """A covariance symmetric only to rounding (as BLAS products leave it) is accepted on any
    CPU: the asymmetry is set here, a few ulps of the largest entry on the smallest entries,
    instead of depending on which kernel the machine's BLAS picks."""
    rng = np.random.default_rng(100 + n)
    # states of very different scales, as navigation covariances have (m^2 beside rad^2/s^2)
    D = np.geomspace(1.0, 1e-6, n)
    P = D[:, None] * random_spd(rng, n, cond=100.0) * D
    P[0, n - 1] += 8 * np.finfo(float).eps * np.abs(P).max()  # a few ulps of the largest entry
    assert not np.allclose(P, P.T, rtol=1e-10, atol=0.0)  # the old entry-wise check refused it
    U, d = ud_factorize(P)
    Ps = 0.5 * (P + P.T)
    assert rel_err(ud_to_cov(U, d), Ps) < 1e-12
    # the same factors whichever triangle the asymmetry sits in
    U2, d2 = ud_factorize(P.T.copy())
    np.testing.assert_allclose(d2, d, rtol=1e-14)
    np.testing.assert_allclose(U2, U, rtol=1e-14, atol=1e-14)


def test_ud_factorize_refuses_asymmetric():
    P = np.array([[4.0, 1.0], [1.0 + 1e-6, 3.0]])
    with pytest.raises(ValueError, match="symmetric"):
        ud_factorize(P)


def test_ud_factorize_singular():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((6, 3))
    P = A @ A.T  # rank 3
    U, d = ud_factorize(P)
    assert _is_unit_upper(U)
    assert np.sum(d > 0) == 3 and np.sum(d == 0) == 3
    assert rel_err(ud_to_cov(U, d), P) < 1e-12
    # a state with exactly zero variance (row/column of zeros)
    P2 = random_spd(rng, 4)
    P2[1, :] = P2[:, 1] = 0.0
    U2, d2 = ud_factorize(P2)
    assert d2[1] == 0.0 and np.all(U2[:, 1] == np.eye(4)[:, 1])
    np.testing.assert_allclose(ud_to_cov(U2, d2), P2, atol=1e-13)


def test_ud_helpers_diag_matvec():
    rng = np.random.default_rng(2)
    U, d = ud_factorize(random_spd(rng, 7))
    P = ud_to_cov(U, d)
    out = np.empty(7)
    K.ud_diag(U, d, out)
    np.testing.assert_allclose(out, np.diag(P), rtol=1e-13)
    v = rng.standard_normal(7)
    K.ud_matvec(U, d, v, out)
    np.testing.assert_allclose(out, P @ v, rtol=1e-12, atol=1e-12)
    h = rng.standard_normal(7)
    assert K.innovation_variance(U, d, h, 0.3) == pytest.approx(h @ P @ h + 0.3, rel=1e-13)


def test_invalid_inputs_raise():
    with pytest.raises(ValueError):
        ud_factorize(np.array([[1.0, 2.0], [0.0, 1.0]]))  # not symmetric
    U, d = ud_factorize(np.eye(3))
    with pytest.raises(ValueError):
        bierman_update(np.zeros(3), U, d, np.ones(3), 0.0, 1.0)  # r = 0
    with pytest.raises(ValueError):
        ud_to_cov(U, -d)
    with pytest.raises(ValueError):
        thornton_update(U, d, np.eye(3), np.eye(3), -np.ones(3))


def test_bierman_hand_case():
    # 1 state: P = 4, r = 1, z = 3, x = 1: alpha = 5, K = 0.8, x+ = 2.6, P+ = 0.8
    res = bierman_update([1.0], [[1.0]], [4.0], [1.0], 1.0, 3.0)
    assert res.alpha == 5.0 and res.nu == 2.0
    np.testing.assert_allclose([res.x[0], res.K[0], res.d[0]], [2.6, 0.8, 0.8], rtol=1e-15)


@pytest.mark.parametrize("n", [3, 8, 22])
def test_bierman_equals_joseph(n):
    rng = np.random.default_rng(10 + n)
    P = random_spd(rng, n, cond=1e4)
    x = rng.standard_normal(n)
    h = rng.standard_normal(n)
    r, z = 0.7, 1.3
    U, d = ud_factorize(P)
    res = bierman_update(x, U, d, h, r, z)
    alpha = h @ P @ h + r
    Kg = P @ h / alpha
    B = np.eye(n) - np.outer(Kg, h)
    P_ref = B @ P @ B.T + r * np.outer(Kg, Kg)
    assert res.alpha == pytest.approx(alpha, rel=1e-13)
    assert rel_err(res.K, Kg) < 1e-12
    assert rel_err(res.x, x + Kg * (z - h @ x)) < 1e-13
    assert rel_err(ud_to_cov(res.U, res.d), P_ref) < 1e-12
    assert _is_unit_upper(res.U)


@pytest.mark.parametrize("n,p", [(4, 2), (9, 9), (22, 11)])
def test_thornton_reproduces_propagation(n, p):
    rng = np.random.default_rng(100 + n)
    P = random_spd(rng, n, cond=1e4)
    Phi = rng.standard_normal((n, n))
    G = rng.standard_normal((n, p))
    q = rng.uniform(0.0, 1.0, p)
    q[0] = 0.0  # a zero-variance input is allowed
    U, d = ud_factorize(P)
    U2, d2 = thornton_update(U, d, Phi, G, q)
    assert _is_unit_upper(U2)
    assert rel_err(ud_to_cov(U2, d2), Phi @ P @ Phi.T + G @ np.diag(q) @ G.T) < 1e-12


def test_thornton_singular_and_mwgs_general():
    rng = np.random.default_rng(3)
    n = 5
    U, d = ud_factorize(random_spd(rng, n))
    Phi = rng.standard_normal((n, n))
    Phi[:, 2] = Phi[:, 0]  # rank-deficient transition, no noise: propagated P singular
    U2, d2 = thornton_update(U, d, Phi, np.zeros((n, 1)), np.zeros(1))
    P_ref = Phi @ ud_to_cov(U, d) @ Phi.T
    assert np.sum(d2 == 0.0) == 1
    np.testing.assert_allclose(ud_to_cov(U2, d2), P_ref, atol=1e-11 * np.abs(P_ref).max())
    # general sum of three weighted terms
    Ws = [rng.standard_normal((n, k)) for k in (2, 5, 3)]
    Ds = [rng.uniform(0.1, 2, k) for k in (2, 5, 3)]
    U3, d3 = mwgs(np.hstack(Ws), np.concatenate(Ds))
    target = sum(W @ np.diag(D) @ W.T for W, D in zip(Ws, Ds, strict=True))
    assert rel_err(ud_to_cov(U3, d3), target) < 1e-12


def _filterpy_run(s):
    E, m, n = s.H.shape
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.x, kf.P = s.x0.copy(), s.P0.copy()
    xs, Ps = np.empty((E, n)), np.empty((E, n, n))
    for i in range(E):
        if i > 0:
            kf.predict(F=s.Phi[i - 1], Q=s.Q[i - 1])
        ok = ~np.isnan(s.z[i])
        if ok.any():
            kf.dim_z = int(ok.sum())  # filterpy checks z against dim_z; drop missing rows
            kf.update(s.z[i][ok], R=np.diag(s.r[i][ok]), H=s.H[i][ok])
        xs[i], Ps[i] = kf.x, kf.P
    return xs, Ps


@pytest.mark.parametrize("n,m", [(5, 3), (9, 4), (14, 6), (22, 8)])
def test_linear_filter_equals_joseph_and_filterpy(n, m):
    rng = np.random.default_rng(1000 + n)
    s = random_system(rng, n, m, E=40)
    rec = run_linear_filter(s.x0, s.P0, s.Phi[:-1], s.G[:-1], s.q[:-1], s.H, s.z, s.r)
    batch = joseph_kf(s)
    seq = joseph_kf(s, sequential=True)
    fx, fP = _filterpy_run(s)
    for ref_x, ref_P in ((batch.x_post, batch.P_post), (seq.x_post, seq.P_post), (fx, fP)):
        assert rel_err(rec.x_post, ref_x) < 1e-9
        assert rel_err(rec.P_post, ref_P) < 1e-9
    assert rel_err(rec.x_prior, batch.x_prior) < 1e-9
    assert rel_err(rec.P_prior, batch.P_prior) < 1e-9
    ok = rec.used
    np.testing.assert_array_equal(ok, ~np.isnan(s.z))
    assert rel_err(rec.nu[ok], seq.nu[ok]) < 1e-9
    assert rel_err(rec.alpha_nom[ok], seq.alpha_nom[ok]) < 1e-9
    assert rel_err(rec.K[ok], seq.K[ok]) < 1e-9
    np.testing.assert_array_equal(rec.alpha_eff[ok], rec.alpha_nom[ok])  # robust off
    np.testing.assert_allclose(rec.beta[ok], rec.nu[ok] ** 2 / rec.alpha_nom[ok], rtol=1e-15)
    assert np.all(np.isnan(rec.nu[~ok])) and np.all(rec.K[~ok] == 0.0)
    # the within-epoch sum of beta equals the batch chi-square nu' S^-1 nu (order-free, §1.3)
    i = int(np.flatnonzero(ok.sum(axis=1) == m)[1])
    Hs, S = s.H[i], s.H[i] @ batch.P_prior[i] @ s.H[i].T + np.diag(s.r[i])
    v = s.z[i] - Hs @ batch.x_prior[i]
    assert rec.beta[i].sum() == pytest.approx(v @ np.linalg.solve(S, v), rel=1e-9)


def test_linear_filter_input_forms():
    rng = np.random.default_rng(5)
    s = random_system(rng, 3, 2, E=10, fixed_H=True, missing=0.0)
    a = run_linear_filter(s.x0, s.P0, s.Phi[0], s.G[0], s.q[0], s.H[0], s.z, 0.5)
    b = run_linear_filter(
        s.x0, s.P0, np.broadcast_to(s.Phi[0], (10, 3, 3)), s.G[0], s.q[0], s.H, s.z,
        np.full((10, 2), 0.5),
    )  # fmt: skip
    np.testing.assert_array_equal(a.x_post, b.x_post)
    np.testing.assert_array_equal(a.Phi[-1], np.eye(3))
    with pytest.raises(ValueError):
        run_linear_filter(s.x0, s.P0, s.Phi[:-2], s.G[0], s.q[0], s.H, s.z, 0.5)
    with pytest.raises(ValueError):
        run_linear_filter(s.x0, s.P0, s.Phi[0], s.G[0], s.q[0], s.H, s.z, 0.5, robust="bogus")


@numba.njit(cache=True)
def _closed_loop_numba(x0, U0, d0, Phi, G, q, H, z, r):
    """Error-state filter with feedback: the kernels called from numba code."""
    E, m = z.shape
    n = x0.shape[0]
    c = x0.copy()  # accumulated correction (the "navigation solution")
    U, d = U0.copy(), d0.copy()
    dx = np.zeros(n)
    Kj = np.empty(n)
    x_post = np.empty((E, n))
    c_prior = np.empty((E, n))
    for i in range(E):
        if i > 0:
            K.thornton_update(U, d, Phi[i - 1], G[i - 1], q[i - 1], U, d)
            c = Phi[i - 1] @ c  # the solution propagates; the error state is 0 after reset
        c_prior[i] = c
        dx[:] = 0.0
        for j in range(m):
            nu = z[i, j] - H[i, j] @ (c + dx)  # nu = z - h (c + dx)
            K.bierman_update(dx, U, d, H[i, j], r[i, j], nu, Kj)
        x_post[i] = dx  # pre-reset estimate is recorded
        c = c + dx  # feedback, then reset dx = 0
    return c_prior, x_post


def test_kernels_callable_from_numba_closed_loop():
    rng = np.random.default_rng(7)
    s = random_system(rng, 4, 2, E=30, missing=0.0)
    rec = run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, s.z, s.r)
    U0, d0 = ud_factorize(s.P0)
    c_prior, dx = _closed_loop_numba(s.x0, U0, d0, s.Phi, s.G, s.q, s.H, s.z, s.r)
    # closed loop = open loop: c_prior + dx_post equals the open-loop posterior
    assert rel_err(c_prior + dx, rec.x_post) < 1e-10


def test_kernels_without_jit_subprocess():
    """Run every kernel un-jitted on tiny inputs (coverage of kernel lines, STYLE §2)."""
    here = Path(__file__).parent
    code = textwrap.dedent(
        f"""
        import sys, numpy as np
        sys.path.insert(0, {str(here)!r})
        from reference import joseph_kf, random_system, rts_reference, rel_err
        from navhealth.estimation.linear import run_linear_filter
        from navhealth.estimation.smoother import smooth_mbf, smooth_ud_rts
        from navhealth.estimation import robust, ud
        import numba
        assert numba.config.DISABLE_JIT
        s = random_system(np.random.default_rng(0), 3, 2, E=6, missing=0.2)
        rec = run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, s.z, s.r)
        ref = joseph_kf(s)
        assert rel_err(rec.x_post, ref.x_post) < 1e-9 and rel_err(rec.P_post, ref.P_post) < 1e-9
        sm = smooth_mbf(rec, keep_lambda=True)
        xs, Ps = rts_reference(ref.x_post, ref.P_post, ref.x_prior, ref.P_prior, s.Phi)
        assert rel_err(sm.x_smooth, xs) < 1e-8 and rel_err(sm.P_smooth, Ps) < 1e-8
        u = smooth_ud_rts(rec)
        assert rel_err(u.x_smooth, xs) < 1e-8
        for mode in ("huber", "chernodarov", "reject"):
            run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, 5 * s.z, s.r, robust=mode,
                              gate_c=1.0, adaptive=True)
        U, d = ud.ud_factorize(np.array([[2.0, 1.0], [1.0, 0.5]]))  # singular
        assert d[0] == 0.0
        P = ud.ud_to_cov(*ud.ud_factorize(np.eye(2)))
        assert np.all(P == np.eye(2))
        out = np.empty(2)
        from navhealth.estimation import _ud_kernels as K
        K.ud_diag(U, d, out); K.ud_matvec(U, d, np.ones(2), out)
        for u_ in (1.0, 4.0, 8.0):
            K.huber_weight(u_, 2.0); K.chernodarov_weight(u_)
        r = robust.robust_update([0.0], [[1.0]], [1.0], [1.0], 1.0, 10.0, adaptive=True)
        assert abs(r.nu**2 / r.alpha_eff - robust.GAMMA2) < 1e-12
        print("ok")
        """
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"
