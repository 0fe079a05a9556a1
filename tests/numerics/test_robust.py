"""Influence functions, Form A robust updates and the §5.3 adaptive prior inflation."""

import math

import numpy as np
import pytest
from reference import joseph_kf, random_system, rel_err
from scipy import stats

from navhealth.estimation import _ud_kernels as K
from navhealth.estimation.linear import run_linear_filter
from navhealth.estimation.robust import (
    GAMMA2,
    HUBER_C,
    adaptive_inflation,
    chernodarov_weight,
    huber_weight,
    robust_update,
)
from navhealth.estimation.ud import ud_factorize, ud_to_cov


def test_tolerance_constants():
    assert GAMMA2 == pytest.approx(5.2426, abs=5e-5)
    assert HUBER_C == pytest.approx(2.290, abs=5e-4)
    assert stats.chi2.sf(GAMMA2, 1) == pytest.approx(0.0220, abs=5e-5)


def test_weights_hand_values():
    u = np.array([0.0, 1.0, -2.29, 3.0, -4.58, 6.0, 6.5, -12.0])
    np.testing.assert_allclose(
        huber_weight(u, 2.29), [1, 1, 1, 2.29 / 3, 0.5, 2.29 / 6, 2.29 / 6.5, 2.29 / 12]
    )
    np.testing.assert_allclose(
        chernodarov_weight(u), [1, 1, 1, 1, 1 / 3, 1 / 3, 1 / 6.5, 1 / 12], rtol=1e-15
    )
    for x in u:  # the numba kernels agree with the public vectorised functions
        assert K.huber_weight(x, 2.29) == huber_weight(x, 2.29)
        assert K.chernodarov_weight(x) == chernodarov_weight(x)
    # psi(u) = w u: Huber clips at c, Chernodarov zone 3 is sgn(u)
    assert huber_weight(10.0, 2.29) * 10.0 == pytest.approx(2.29)
    assert chernodarov_weight(-9.0) * -9.0 == pytest.approx(-1.0)


def _huber(u):
    return min(1.0, HUBER_C / abs(u))


def _chernodarov(u):
    a = abs(u)
    return 1.0 if a <= 3 else (1.0 / 3 if a <= 6 else 1.0 / a)


def _outliers(s, rng, frac=0.1, size=15.0):
    z = s.z.copy()
    hit = (rng.random(z.shape) < frac) & ~np.isnan(z)
    z[hit] += size * np.sqrt(s.r[hit]) * rng.choice([-1, 1], hit.sum())
    s.z = z
    return hit


@pytest.mark.parametrize("mode,fn", [("huber", _huber), ("chernodarov", _chernodarov)])
def test_form_a_equals_kalman_with_r_over_w(mode, fn):
    rng = np.random.default_rng(21)
    s = random_system(rng, 6, 3, E=50)
    _outliers(s, rng)
    rec = run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, s.z, s.r, robust=mode)
    ref = joseph_kf(s, sequential=True, weight_fn=fn)
    ok = rec.used
    assert np.sum(rec.weight[ok] < 1) > 10  # the outliers were down-weighted
    assert rel_err(rec.x_post, ref.x_post) < 1e-9
    assert rel_err(rec.P_post, ref.P_post) < 1e-9
    np.testing.assert_allclose(rec.weight[ok], ref.weight[ok], rtol=1e-9)
    np.testing.assert_allclose(rec.r_eff[ok], s.r[ok] / rec.weight[ok], rtol=1e-15)
    assert rel_err(rec.alpha_eff[ok], ref.alpha_eff[ok]) < 1e-9
    # diagnostics use the nominal r (§1.3): beta = nu^2 / alpha_nom, not alpha_eff
    assert rel_err(rec.alpha_nom[ok], ref.alpha_nom[ok]) < 1e-9
    np.testing.assert_allclose(rec.beta[ok], rec.nu[ok] ** 2 / rec.alpha_nom[ok], rtol=1e-14)
    assert np.all(rec.alpha_eff[ok] >= rec.alpha_nom[ok] * (1 - 1e-12))


def test_single_update_huber_matches_closed_form():
    # 1 state, P = 1, r = 1: alpha_nom = 2, nu = 10, u = 7.07 -> w = c/u, r_eff = u/c
    res = robust_update([0.0], [[1.0]], [1.0], [1.0], 1.0, 10.0, robust="huber")
    u = 10.0 / math.sqrt(2.0)
    w = HUBER_C / u
    assert res.weight == pytest.approx(w, rel=1e-15) and res.beta == pytest.approx(50.0)
    r_eff = 1.0 / w
    assert res.x[0] == pytest.approx(10.0 / (1.0 + r_eff), rel=1e-14)  # K = P / (P + r/w)
    assert res.d[0] == pytest.approx(r_eff / (1.0 + r_eff), rel=1e-14)


def test_reject_mode_leaves_state_unchanged():
    res = robust_update([0.5, 0.0], np.eye(2), [1.0, 2.0], [1.0, 1.0], 1.0, 100.0,
                        robust="reject", c=3.0)  # fmt: skip
    assert res.weight == 0.0 and res.r_eff == math.inf and np.all(res.K == 0)
    np.testing.assert_array_equal(res.x, [0.5, 0.0])
    np.testing.assert_array_equal(res.d, [1.0, 2.0])
    assert res.beta == pytest.approx(99.5**2 / 4.0)


def test_adaptive_inflation_hits_threshold():
    rng = np.random.default_rng(31)
    n = 5
    U, d = ud_factorize(np.diag(rng.uniform(0.1, 1.0, n)) + 0.05)
    h = rng.standard_normal(n)
    P = ud_to_cov(U, d)
    r = 0.2
    c = h @ P @ h
    nu = 3.0 * math.sqrt(GAMMA2 * (c + r))  # beta = 9 gamma^2: needs inflation
    s_a, d2 = adaptive_inflation(U, d, h, r, nu)
    assert s_a == pytest.approx((nu**2 / GAMMA2 - r) / c, rel=1e-13) and s_a > 1
    np.testing.assert_allclose(d2, s_a * d, rtol=1e-15)
    assert nu**2 / (s_a * c + r) == pytest.approx(GAMMA2, rel=1e-13)
    # below the threshold nothing changes
    s1, d1 = adaptive_inflation(U, d, h, r, 0.5 * math.sqrt(GAMMA2 * (c + r)))
    assert s1 == 1.0 and np.all(d1 == d)
    # through the full update: the applied alpha makes the corrected beta equal gamma^2
    res = robust_update(np.zeros(n), U, d, h, r, nu, robust="none", adaptive=True)
    assert res.s_a == pytest.approx(s_a, rel=1e-14)
    assert res.nu**2 / res.alpha_eff == pytest.approx(GAMMA2, rel=1e-12)
    assert res.beta == pytest.approx(9.0 * GAMMA2, rel=1e-12)  # nominal beta keeps the alarm
    # the result equals a Kalman update from the inflated prior s_a P
    Ps = s_a * P
    Kg = Ps @ h / (h @ Ps @ h + r)
    np.testing.assert_allclose(res.x, Kg * nu, rtol=1e-12)
    np.testing.assert_allclose(ud_to_cov(res.U, res.d), Ps - np.outer(Kg, h @ Ps), atol=1e-12)


def test_adaptive_robust_filter_equals_reference():
    rng = np.random.default_rng(41)
    s = random_system(rng, 4, 2, E=60, missing=0.0)
    _outliers(s, rng, frac=0.05, size=8.0)
    rec = run_linear_filter(s.x0, s.P0, s.Phi, s.G, s.q, s.H, s.z, s.r,
                            robust="huber", adaptive=True)  # fmt: skip
    ref = joseph_kf(s, sequential=True, weight_fn=_huber, adaptive_thr=GAMMA2)
    assert np.sum(rec.s_a > 1) >= 3
    np.testing.assert_allclose(rec.s_a, ref.s_a, rtol=1e-9)
    assert rel_err(rec.x_post, ref.x_post) < 1e-9
    assert rel_err(rec.P_post, ref.P_post) < 1e-9
    hit = rec.s_a > 1
    np.testing.assert_allclose(rec.nu[hit] ** 2 / rec.alpha_eff[hit], GAMMA2, rtol=1e-10)
