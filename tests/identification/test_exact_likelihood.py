"""The likelihood re-filter is the model's own Kalman filter, glitches aside (issue 15 item 6).

The analysis down-weights innovations beyond 2.29 sigma (Huber); a likelihood computed with
that weighting is not the likelihood of any Gauss-Markov model, and it moved the pooled tau of
correctly modelled accelerometers by 4.6-7.1 % (refilter's docstring). The re-filter instead
uses every innovation at full weight and rejects only gross glitches, so:

* on a flight without gross errors its curve equals the unweighted filter's (``robust="none"``)
  to rounding, and differs from the Huber-weighted one;
* a burst of gross GNSS glitches is rejected, not averaged in: the curve of the glitched
  flight stays close to the clean flight's, where the unweighted filter's moves far.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from navhealth.diagnostics.channels import BETA_GROSS
from navhealth.estimation import FilterOptions, run_forward
from navhealth.identification.refilter import flight_tau_likelihoods, likelihood_options
from navhealth.sensor_model import preset
from navhealth.simulation import simulate_flight

SENSORS = ("accel_x", "gyro_z")
FACTORS = (0.5, 1.0, 2.0)


@pytest.fixture(scope="module")
def model():
    return preset("mid-grade")


@pytest.fixture(scope="module")
def clean(model):
    return simulate_flight(duration_s=600.0, seed=4101, true_model=model, with_truth=False)


def _curves(log, model):
    c = flight_tau_likelihoods(log, model, SENSORS, factors=FACTORS)
    return {s: c[s].loglik for s in SENSORS}


def _by_hand(log, model, options):
    """The same curves from plain forward runs under ``options`` (the reference)."""

    def ll(m):
        rec = run_forward(log, m, options)
        ok = rec.used[:, :6] == 1
        a, nu = rec.alpha[:, :6][ok], rec.nu[:, :6][ok]
        return -0.5 * float(np.sum(np.log(a) + nu**2 / a))

    base = ll(model)
    return {
        s: np.array([ll(model.with_taus({s: f * model.axis(s).tau_s})) - base for f in FACTORS])
        for s in SENSORS
    }


def test_options_are_the_exact_filter_with_gross_rejection():
    o = likelihood_options(FilterOptions())
    assert o.robust == "reject" and o.huber_c == pytest.approx(math.sqrt(BETA_GROSS))
    assert o.adaptive is False and o.keep_covariance is False


def test_clean_flight_curve_is_the_unweighted_filters(clean, model):
    opts = likelihood_options(FilterOptions())
    rec = run_forward(clean, model, opts)
    u = rec.nu[:, :6] / np.sqrt(rec.alpha[:, :6])
    assert np.nanmax(np.abs(u[rec.used[:, :6] == 1])) < math.sqrt(BETA_GROSS)  # nothing gross
    exact = _curves(clean, model)
    plain = _by_hand(clean, model, replace(opts, robust="none"))
    huber = _by_hand(clean, model, replace(opts, robust="huber", huber_c=FilterOptions().huber_c))
    for s in SENSORS:
        np.testing.assert_allclose(exact[s], plain[s], rtol=1e-9, atol=1e-9)
        assert np.max(np.abs(huber[s] - plain[s])) > 1e-3  # the weighting is not negligible


def test_gross_glitches_are_rejected_not_averaged_in(clean, model):
    glitched = simulate_flight(duration_s=600.0, seed=4101, true_model=model, with_truth=False,
                               faults=["gnss_pos:spikes:300:40:30"])  # fmt: skip
    rec = run_forward(glitched, model, likelihood_options())
    in_burst = (rec.t >= 300.0) & (rec.t < 330.0)
    assert np.all(rec.weight[in_burst][:, :3][rec.used[in_burst][:, :3] == 1] == 0)
    base = _curves(clean, model)
    exact = _curves(glitched, model)
    plain = _by_hand(glitched, model, replace(likelihood_options(), robust="none"))
    # accel_x: the glitches' pull on its curve (gyro_z's is negligible either way)
    moved_exact = np.max(np.abs(exact["accel_x"] - base["accel_x"]))
    moved_plain = np.max(np.abs(plain["accel_x"] - base["accel_x"]))
    print(
        f"accel_x curve moved by the glitches: {moved_exact:.3g} (re-filter), "
        f"{moved_plain:.3g} (unweighted)"
    )
    assert moved_plain > 0.5  # the burst does pull an unprotected likelihood
    assert moved_exact < 0.1 * moved_plain
