"""identify_unit_model: the likelihood route's one code path (CLI and service) on toy curves.

Each flight's curve is the exact log-likelihood of a scale parameter (n exponential samples of
mean tau0) in ln tau, so the pooled maximum of k flights is tau0 exactly and its sd is
1/sqrt(k n): the function must pool, refine, adopt the mis-modelled sensor alone and hold
every sigma.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from navhealth.identification import flight_curve, tau_grid
from navhealth.identification.unit_model import identify_unit_model
from navhealth.sensor_model import SENSORS, default_model

TRUE = {"accel_z": 2400.0}  # x8 the mid-grade prior of 300 s; every other sensor right
N_SAMPLES = 150.0


def _curves(model, extra, n_flights):
    out = []
    for _ in range(n_flights):
        f = {}
        for s in SENSORS if extra is None else list(extra):
            prior = model.axis(s).tau_s
            grid = tau_grid(prior) if extra is None else np.unique(np.append(extra[s], prior))
            d = np.log(grid) - math.log(TRUE.get(s, 300.0))
            f[s] = flight_curve(grid, -N_SAMPLES * (np.exp(d) - 1 - d), tau_prior_s=prior,
                                T_s=3600.0)  # fmt: skip
        out.append(f)
    return out


def test_pools_refines_and_adopts_the_mis_modelled_sensor_only():
    prior, n = default_model(), 4
    calls = []

    def refilter(taus, extra):
        calls.append((dict(taus), extra))
        assert extra is not None or taus != {s: 300.0 for s in SENSORS}, "first pass re-run"
        return _curves(prior.with_taus(taus), extra, n)

    r = identify_unit_model(
        prior, _curves(prior, None, n), refilter, flights=[f"f{i}" for i in range(n)],
        excluded=["bad"], versions={"navhealth": "x"},
    )  # fmt: skip
    assert r.adopted == ["accel_z"]
    assert r.taus["accel_z"] == pytest.approx(2400.0, rel=0.01)
    assert r.model.axis("accel_z").tau_s == pytest.approx(2400.0, rel=0.01)
    for s in SENSORS:
        assert r.model.axis(s).bias_sigma == prior.axis(s).bias_sigma  # sigma held
        if s != "accel_z":
            assert r.model.axis(s).tau_s == 300.0 and not r.model.identified[s]["adopted"]
    assert r.model.identified["accel_z"]["adopted"] is True
    prov = r.model.provenance
    assert prov["method"] == "likelihood" and prov["excluded"] == ["bad"]
    assert prov["flights"] == ["f0", "f1", "f2", "f3"] and prov["adoption_order"] == ["accel_z"]
    # refinements were asked for (4 x 150 samples: sd 0.04 against nodes 0.69 apart) and the
    # coarse grid was re-run under the adopted tau
    assert any(e is not None for _, e in calls)
    assert any(t["accel_z"] > 2000 and e is None for t, e in calls)


def test_no_healthy_flight_gives_a_complete_model_that_says_why():
    prior = default_model()
    r = identify_unit_model(prior, [], lambda t, e: pytest.fail("nothing to re-filter"),
                            flights=[], excluded=["a", "b"])  # fmt: skip
    assert r.adopted == [] and r.model.axis("gyro_x").tau_s == 300.0
    assert "every flight has a failed unit" in r.model.identified["gyro_x"]["reason"]
    with pytest.raises(ValueError, match="2 flight ids for 1 curve sets"):
        identify_unit_model(prior, _curves(prior, None, 1), lambda t, e: [], flights=["a", "b"])
