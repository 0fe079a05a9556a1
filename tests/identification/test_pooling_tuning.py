"""Pooling over flights, the acceptance rule and the tuned sensor model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from navhealth.identification import (
    AcfEstimate,
    Identification,
    accept,
    identify,
    iterate_tuning,
    pool,
    sample_acf,
    tune_model,
)
from navhealth.sensor_model import SENSORS, default_model, parse_model


def gm(n, dt, tau, sigma=1.0, *, size=1, rng):
    phi = math.exp(-dt / tau)
    e = rng.standard_normal((size, n))
    e[:, 1:] *= math.sqrt(1 - phi**2)
    return sigma * lfilter([1.0], [1.0, -phi], e, axis=1)


def _flights(rng, tau, sigma, n=30):
    ys = gm(3600, 1.0, tau, sigma, size=n, rng=rng)  # 30 one-hour flights at 1 s
    return ys, [identify(y, 1.0, tau_prior_s=300.0, bootstrap=0)[1] for y in ys]


def test_pooled_30_flight_hours_and_concatenation():
    rng = np.random.default_rng(30)
    ys, acfs = _flights(rng, 1000.0, 4.8e-7)
    ident = pool(acfs, tau_prior_s=300.0)
    # sqrt(2 tau / T) = sqrt(2000 / 108000) = 0.136: +-35 % is 2.6 sd
    assert abs(ident.tau_s / 1000.0 - 1) < 0.35
    assert ident.n_records == 30 and ident.T_s == pytest.approx(108_000.0, rel=0.01)
    lo, hi = ident.tau_ci_s
    assert lo < ident.tau_s < hi
    assert 0.6 < (hi - lo) / ident.tau_s / (2 * 1.96 * 0.136) < 1.8
    assert ident.alpha_sd * ident.tau_s == pytest.approx(0.136, rel=0.4)
    # pooled ACF = the count-weighted mean of the flights' ACFs (by hand)
    L = acfs[0].lags  # 60 = M/10, the pooled cap
    num = sum(a.r[: L + 1] * a.counts[: L + 1] for a in acfs)
    den = sum(a.counts[: L + 1] for a in acfs)
    from navhealth.identification._acf_fit import _fit_rows

    a_ref = _fit_rows((num / den)[None], dt=6.0, Lcap=L, alpha_lo=1 / 36000, alpha_hi=1 / 6,
                      sv=0.0, alpha_prior=1 / 300)[0][0]  # fmt: skip
    assert ident.bootstrap["alpha_ls"] == pytest.approx(a_ref, rel=1e-12)
    # the reported point is the median-unbiased alpha: close to the LS value for 30 h, inside
    # the interval by construction
    assert ident.alpha == pytest.approx(a_ref, rel=0.1)
    assert lo <= ident.tau_s <= hi
    # one independent record of the same total length: same precision, so the two estimates
    # differ by sd ~ sqrt(2) x 0.19 in ln tau (the pooled spread measured by bootstrap)
    y = gm(108_000, 1.0, 1000.0, 4.8e-7, rng=rng)[0]
    long, _ = identify(y, 1.0, tau_prior_s=300.0, bootstrap=100)
    assert abs(math.log(ident.tau_s / long.tau_s)) < 0.9  # 3.3 sd
    w_pool = (hi - lo) / ident.tau_s
    w_long = (long.tau_ci_s[1] - long.tau_ci_s[0]) / long.tau_s
    assert 0.5 < w_pool / w_long < 2.5


def test_pool_of_one_is_the_single_fit_and_json_storage():
    rng = np.random.default_rng(1)
    y = gm(6000, 6.0, 300.0, rng=rng)[0]
    a, acf = identify(y, 6.0, tau_prior_s=300.0, seed=2)
    b = pool([AcfEstimate.from_json(acf.to_json())], tau_prior_s=300.0, seed=2)
    assert (a.tau_s, a.tau_ci_s, a.alpha_sd) == (b.tau_s, b.tau_ci_s, b.alpha_sd)


def test_pool_rejects_mixed_grids():
    rng = np.random.default_rng(2)
    a = sample_acf(rng.standard_normal(100), 1.0)
    b = sample_acf(rng.standard_normal(100), 2.0)
    with pytest.raises(ValueError):
        pool([a, b], tau_prior_s=10.0)


def test_gyro_scenario_pooled_adoption():
    # gyro_x: true tau 1000 s, model 300 s; the other five axes true = model = 300 s.
    rng = np.random.default_rng(77)
    model = default_model()
    idents = {}
    for s in SENSORS:
        tau = 1000.0 if s == "gyro_x" else 300.0
        _, acfs = _flights(rng, tau, model.axis(s).bias_sigma)
        idents[s] = pool(acfs, tau_prior_s=300.0, seed=SENSORS.index(s))
    # k_sd = 3.3: family-wise false adoption < 1 % over five correct axes (2 sd gives ~21 %)
    tuned, dec = tune_model(model, idents, flights=[f"F{i}" for i in range(30)], k_sd=3.3)
    assert dec["gyro_x"]["adopted"]
    assert abs(tuned.axis("gyro_x").tau_s / 1000.0 - 1) < 0.35
    for s in (name for name in SENSORS if name != "gyro_x"):
        lo, hi = idents[s].tau_ci_s
        assert not dec[s]["adopted"] or (lo <= 300.0 and (hi is None or 300.0 <= hi))


def _ident(tau, sd_rel, ci=None, **kw):
    a = 1.0 / tau
    return Identification(
        tau_s=tau, sigma=1e-3, alpha=a, tau_ci_s=ci, alpha_sd=sd_rel * a, T_s=1e5,
        n_records=3, lags_used=40, quality="good", reason=None, method="test", **kw,
    )  # fmt: skip


def test_accept_rule_cases():
    ok, why = accept(_ident(1000.0, 0.1, (800.0, 1300.0)), tau_prior_s=300.0)
    assert ok and "adopted" in why
    # |1/300 - 1/1000| = 2.33e-3 vs 2 sd: sd = 1.2e-3 -> 1.94 sd: not adopted
    ok, why = accept(_ident(1000.0, 1.2, (200.0, None)), tau_prior_s=300.0)
    assert not ok and "consistent" in why
    ok, why = accept(_ident(2e5, 0.01, (1.9e5, 2.1e5)), tau_prior_s=300.0)
    assert not ok and "bounds" in why
    ok, why = accept(_ident(1000.0, 0.1, (250.0, 1300.0)), tau_prior_s=300.0)
    assert not ok and "inside" in why
    none = Identification(None, None, None, None, None, 10.0, 1, 0, "none", "too short", "m")
    ok, why = accept(none, tau_prior_s=300.0)
    assert not ok and "too short" in why
    assert not accept(_ident(1000.0, 0.1, (800.0, 1300.0)), tau_prior_s=300.0, k_sd=30)[0]


def test_tune_model_block_provenance_and_untouched_axes():
    model = default_model()
    idents = {
        "gyro_x": _ident(1000.0, 0.1, (800.0, 1300.0)),
        "accel_y": _ident(310.0, 0.1, (250.0, 400.0)),
        "accel_z": Identification(None, None, None, None, None, 10, 1, 0, "none", "short", "m"),
    }
    tuned, dec = tune_model(model, idents, flights=["A", "B"], versions={"navhealth": "0.1"})
    assert tuned.axis("gyro_x").tau_s == 1000.0 and tuned.axis("gyro_x").bias_sigma == 1e-3
    for s in SENSORS[1:3] + SENSORS[:1] + SENSORS[4:]:
        assert tuned.axis(s) == model.axis(s)
    assert model.axis("gyro_x").tau_s == 300.0  # the input is not modified
    block = tuned.identified
    assert block["gyro_x"]["adopted"] and not block["accel_y"]["adopted"]
    assert block["accel_z"]["tau_s"] is None and block["accel_z"]["reason"] == "short"
    assert block["gyro_x"]["tau_ci_s"] == [800.0, 1300.0]
    assert block["gyro_x"]["flights"] == ["A", "B"] and block["gyro_x"]["prior_tau_s"] == 300.0
    assert tuned.provenance["flights"] == ["A", "B"]
    assert tuned.provenance["versions"] == {"navhealth": "0.1"}
    assert tuned.provenance["adopted"] == ["gyro_x"]
    again = parse_model(tuned.to_dict())  # the contract JSON round-trips
    assert again.identified["gyro_x"]["tau_s"] == 1000.0
    assert set(dec) == set(idents)
    with pytest.raises(ValueError):
        tune_model(model, {"gyro_w": idents["gyro_x"]})


def test_iterate_tuning_stops_when_the_adopted_alpha_settles():
    calls = []

    def run(m):
        calls.append(m.axis("gyro_x").tau_s)
        # first pass sees 1000 s; with 1000 s adopted, it identifies 1010 s (within 2 sd)
        tau = 1000.0 if len(calls) == 1 else 1010.0
        return {"gyro_x": _ident(tau, 0.1, (0.8 * tau, 1.3 * tau))}

    final, hist = iterate_tuning(run, default_model(), flights=["A"])
    assert calls == [300.0, 1000.0] and len(hist) == 2
    assert final.axis("gyro_x").tau_s == 1000.0
    assert final.identified["gyro_x"]["adopted"] is True
    assert final.identified["gyro_x"]["adopted_in_iteration"] == 1
    assert final.provenance["iterations"] == 2
