"""Identification through the whole cycle, the paper's case in small (issue 4, make test).

Gyro x drifts with a true tau of 1000 s against a prior of 300 s (sigma 0.5 deg/h in truth
and prior); four 1 h flights are analysed and their ACF records pooled, as the fleet service
does per IMU serial. The 30-flight version is in make validate (docs/validation.md).

Bounds are sized to the record: sqrt(2 tau / T) = 0.37 for tau = 1000 s over T = 4 h, and
this estimator's spread measured 1.4x that (reported rel. sd(alpha) 0.19 over 30 h, against
sqrt(2 tau/T) = 0.136), so 2.58 of its sd (99 %) is |alpha_hat / alpha - 1| <= 1.34.

The same flights pooled by the innovation likelihood over gyro x's tau (``navhealth identify``'s
default) must find tau within 2.58 of its reported sd (99 %; the reported sd is checked against
Monte Carlo in tests/identification/test_likelihood.py) and adopt it: the prior is
ln(1000/300) = 1.2 in ln tau away, about 9 sd at 0.5 deg/h over 4 h (30-h pool: 0.05 sd).
"""

from __future__ import annotations

import math

import pytest

from navhealth.cycle import analyze_flight
from navhealth.identification import (
    AcfEstimate,
    accept,
    identify_from_likelihood,
    pool,
    pool_likelihoods,
)
from navhealth.identification.refilter import flight_tau_likelihoods
from navhealth.sensor_model import SENSORS, preset
from navhealth.simulation import simulate_flight

TAU_TRUE, TAU_PRIOR, SIGMA = 1000.0, 300.0, 2.42e-6
N_FLIGHTS, T_S = 4, 3600.0
SPREAD = 1.4  # measured sd of this estimator over sqrt(2 tau / T) (make validate)


@pytest.fixture(scope="module")
def flights():
    true, prior = preset("mid-grade"), preset("mid-grade")
    true.gyro.x.tau_s = TAU_TRUE
    true.gyro.x.bias_sigma = prior.gyro.x.bias_sigma = SIGMA
    logs = [simulate_flight(duration_s=T_S, seed=31_000 + i, true_model=true)
            for i in range(N_FLIGHTS)]  # fmt: skip
    return logs, prior


@pytest.fixture(scope="module")
def pooled(flights):
    logs, prior = flights
    acfs: dict[str, list[AcfEstimate]] = {s: [] for s in SENSORS}
    for log in logs:
        doc = analyze_flight(log, prior).to_json()
        for s in SENSORS:
            if doc["sensors"][s].get("acf"):
                acfs[s].append(AcfEstimate.from_json(doc["sensors"][s]["acf"]))
    return {s: pool(a, tau_prior_s=TAU_PRIOR, seed=1) for s, a in acfs.items() if a}


def test_pooled_likelihood_finds_gyro_x_tau_and_adopts_it(flights):
    logs, prior = flights
    curves = [flight_tau_likelihoods(log, prior, ["gyro_x"])["gyro_x"] for log in logs]
    g = identify_from_likelihood(pool_likelihoods(curves), sigma=SIGMA)
    assert g.identified and g.n_records == N_FLIGHTS, g.reason
    sd_u = g.alpha_sd * g.tau_s
    assert abs(math.log(g.tau_s / TAU_TRUE)) <= 2.58 * sd_u, (g.tau_s, sd_u)
    assert sd_u < 0.3, sd_u  # the 4-h pool is informative at 0.5 deg/h
    adopted, why = accept(g, tau_prior_s=TAU_PRIOR)
    assert adopted, why


def test_pooled_gyro_x_tau_within_the_record_bound(pooled):
    g = pooled["gyro_x"]
    assert g.tau_s is not None, g.reason
    bound = 2.58 * SPREAD * math.sqrt(2.0 * TAU_TRUE / (N_FLIGHTS * T_S))
    assert abs(TAU_TRUE / g.tau_s - 1.0) <= bound, g.tau_s  # alpha_hat / alpha - 1
    lo, hi = g.tau_ci_s
    assert lo <= TAU_TRUE and (hi is None or TAU_TRUE <= hi), g.tau_ci_s


def test_correctly_modelled_axes_are_kept(pooled):
    for s in SENSORS:
        if s == "gyro_x" or s not in pooled:
            continue
        idn = pooled[s]
        adopted, why = accept(idn, tau_prior_s=TAU_PRIOR)
        covers = (
            idn.tau_ci_s is not None
            and idn.tau_ci_s[0] <= TAU_PRIOR
            and (idn.tau_ci_s[1] is None or TAU_PRIOR <= idn.tau_ci_s[1])
        )
        assert not adopted or covers, (s, idn.tau_s, idn.tau_ci_s, why)
