"""Step 7 with the smoothing error's lag covariance: a scalar Gauss-Markov case in closed form.

x is a Gauss-Markov process observed in white noise; its RTS-smoothed estimate misses the
smoothing error e, whose lag covariance is, in steady state, R_e(m) = C^m P_s with the
constant smoother gain C = P phi / P- (textbook RTS). The estimate is orthogonal to e, so the
ACF of the estimate plus R_e is the ACF of x: the fit must find tau, and without R_e it must
not.
"""

import json

import numpy as np

from navhealth.estimation.linear import run_linear_filter
from navhealth.estimation.smoother import smooth_ud_rts
from navhealth.identification import AcfEstimate, identify

TAU, SIGMA, DT, E = 200.0, 1.0, 1.0, 60_000


def _smoothed_gm(seed: int):
    rng = np.random.default_rng(seed)
    phi = np.exp(-DT / TAU)
    q = SIGMA**2 * (1 - phi**2)
    x = np.empty(E)
    x[0] = SIGMA * rng.standard_normal()
    w = np.sqrt(q) * rng.standard_normal(E)
    for i in range(1, E):
        x[i] = phi * x[i - 1] + w[i]
    r = 150.0 * SIGMA**2  # weak observation: P_s is a large part of sigma^2
    z = (x + np.sqrt(r) * rng.standard_normal(E))[:, None]
    rec = run_linear_filter(
        [0.0], [[SIGMA**2]], [[phi]], [[1.0]], [q], [[1.0]], z, np.full((E, 1), r)
    )
    sm = smooth_ud_rts(rec)
    xs = sm.x_smooth[:, 0]
    Ps = sm.d_smooth[:, 0]
    mid = E // 2
    P, Pm = rec.P_post[mid, 0, 0], rec.P_prior[mid + 1, 0, 0]
    C = P * phi / Pm  # steady-state RTS gain
    m = np.arange(int(20 * TAU / DT))
    return xs, Ps, Ps[mid] * C**m, x


def test_error_acf_restores_tau_and_plain_fit_does_not():
    xs, Ps, r_e, x = _smoothed_gm(5)
    assert 0.3 < Ps[E // 2] / SIGMA**2 < 0.7  # weakly observable: the correction matters
    e = x - xs
    # the closed form against the actual error of this record (lags 0, 20, 60 samples)
    for m in (0, 20, 60):
        emp = np.mean(e[m:] * e[: E - m])
        assert abs(emp - r_e[m]) < 0.05 * r_e[0]
    with_re, _ = identify(xs, DT, tau_prior_s=TAU, smoothing_var=Ps, smoothing_acf=r_e,
                          bootstrap=0)  # fmt: skip
    plain, _ = identify(xs, DT, tau_prior_s=TAU, smoothing_var=Ps, bootstrap=0)
    bound = 3 * np.sqrt(2 * TAU / (E * DT))  # 3 sd of alpha_hat from the record length
    assert abs(TAU / with_re.tau_s - 1) < bound, with_re.tau_s
    assert plain.tau_s < (1 - bound) * TAU, plain.tau_s  # lag-0-only correction: too fast
    # the earlier model R_e = P_s exp(-t/tau), even with the true tau, over-corrects the
    # long lags (the smoothing error decorrelates faster than the process): too slow
    expo, _ = identify(xs, DT, tau_prior_s=TAU, smoothing_var=Ps, smoothing_error_tau_s=TAU,
                       bootstrap=0)  # fmt: skip
    assert expo.tau_s > (1 + bound) * TAU, expo.tau_s


def test_acf_estimate_carries_the_error_acf_through_json():
    xs, Ps, r_e, _ = _smoothed_gm(6)
    ident, acf = identify(xs[:20_000], DT, tau_prior_s=TAU, smoothing_var=Ps[:20_000],
                          smoothing_acf=r_e, bootstrap=0)  # fmt: skip
    assert acf.smoothing_acf is not None and acf.smoothing_acf.shape == (acf.lags + 1,)
    assert np.isclose(acf.smoothing_acf[0], acf.smoothing_var)
    back = AcfEstimate.from_json(json.loads(json.dumps(acf.to_json())))
    np.testing.assert_array_equal(back.smoothing_acf, acf.smoothing_acf)
    bad = acf.to_json() | {"smoothing_acf": [1.0, 2.0]}
    try:
        AcfEstimate.from_json(bad)
    except ValueError as exc:
        assert "smoothing_acf" in str(exc)
    else:
        raise AssertionError("a short smoothing_acf was accepted")
