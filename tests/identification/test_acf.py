"""Sample ACF: hand-computed cases, a slow double-loop oracle with gaps, JSON round trip."""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.identification import AcfEstimate, observable_mask, sample_acf


def _slow_acf(y, w, L):
    r, c = np.zeros(L + 1), np.zeros(L + 1, int)
    for m in range(L + 1):
        for i in range(len(y) - m):
            if w[i] and w[i + m]:
                r[m] += y[i] * y[i + m]
                c[m] += 1
    return np.where(c > 0, r / np.maximum(c, 1), 0.0), c


def test_hand_computed_unbiased_no_mean_removal():
    est = sample_acf([1.0, 2.0, 3.0, 4.0], 0.5, max_lag=2)
    np.testing.assert_allclose(est.r, [30 / 4, 20 / 3, 11 / 2], rtol=1e-12)
    np.testing.assert_array_equal(est.counts, [4, 3, 2])
    assert est.T_s == 2.0 and est.dt_s == 0.5 and est.mask_runs is None


def test_hand_computed_with_gap():
    est = sample_acf([1.0, 2.0, 99.0, 4.0, 5.0], 1.0, mask=[1, 1, 0, 1, 1], max_lag=2)
    np.testing.assert_allclose(est.r, [46 / 4, 22 / 2, 8 / 1], rtol=1e-12)
    np.testing.assert_array_equal(est.counts, [4, 2, 1])
    assert est.mask_runs == (2, 1, 2)
    np.testing.assert_array_equal(est.mask(), [1, 1, 0, 1, 1])


def test_constant_record_is_not_demeaned():
    est = sample_acf(np.full(50, 3.0), 1.0, max_lag=5)
    np.testing.assert_allclose(est.r, 9.0, rtol=1e-12)


def test_matches_slow_oracle_random_gaps():
    rng = np.random.default_rng(3)
    y = rng.standard_normal(300)
    w = rng.random(300) > 0.3
    w[:7] = False  # leading gap is trimmed
    y[~w] = np.nan  # values at unusable samples are never read
    est = sample_acf(y, 2.0, mask=w, max_lag=25)
    r, c = _slow_acf(np.nan_to_num(y), w, 25)
    np.testing.assert_allclose(est.r, r, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(est.counts, c)
    assert est.T_s == pytest.approx(2.0 * w.sum())
    idx = np.flatnonzero(w)
    np.testing.assert_array_equal(est.mask(), w[idx[0] : idx[-1] + 1])


def test_default_max_lag_and_smoothing_var_array():
    y = np.arange(200.0)
    P = np.linspace(1.0, 3.0, 200)
    w = np.arange(200) < 100
    est = sample_acf(y, 1.0, mask=w, smoothing_var=P)
    assert est.lags == 10  # M_valid // 10
    assert est.smoothing_var == pytest.approx(P[:100].mean())


def test_all_masked():
    est = sample_acf(np.ones(10), 1.0, mask=np.zeros(10, bool))
    assert est.n_samples == 0 and est.T_s == 0.0


def test_json_round_trip():
    rng = np.random.default_rng(0)
    w = np.ones(400, bool)
    w[100:130] = False
    est = sample_acf(rng.standard_normal(400), 0.1, mask=w, smoothing_var=0.25)
    d = est.to_json()
    import json

    back = AcfEstimate.from_json(json.loads(json.dumps(d)))
    np.testing.assert_array_equal(back.r, est.r)
    np.testing.assert_array_equal(back.counts, est.counts)
    assert (back.dt_s, back.lags, back.T_s, back.smoothing_var, back.mask_runs) == (
        est.dt_s,
        est.lags,
        est.T_s,
        est.smoothing_var,
        est.mask_runs,
    )
    with pytest.raises(ValueError):
        AcfEstimate.from_json({**d, "r": d["r"][:-1]})
    with pytest.raises(ValueError):
        AcfEstimate.from_json({k: v for k, v in d.items() if k != "dt_s"})


def test_input_validation():
    with pytest.raises(ValueError):
        sample_acf([1.0, np.nan, 2.0], 1.0)
    with pytest.raises(ValueError):
        sample_acf([1.0, 2.0], 0.0)
    with pytest.raises(ValueError):
        sample_acf([1.0, 2.0], 1.0, mask=[True])


def test_observable_mask():
    P = np.array([0.1, 0.3, 0.2, np.nan])
    np.testing.assert_array_equal(observable_mask(P, 1.0), [1, 0, 1, 0])
    np.testing.assert_array_equal(observable_mask(P, 1.0, failed=[0, 0, 1, 0]), [1, 0, 0, 0])
