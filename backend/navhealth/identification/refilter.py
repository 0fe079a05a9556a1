"""A flight's innovation log-likelihood over each sensor's tau, by re-filtering it.

The evaluation behind :mod:`navhealth.identification.likelihood`: the flight is filtered once
with the model and once more per sensor and grid value with that sensor's tau changed, the
rest of the model held. Prior inflation is off, so every run is the same model-based filter
and the curves compare like with like.

The runs are the model's own Kalman filter, not the analysis' robust one: every innovation is
used at full weight except gross glitches (beyond the ``BETA_GROSS`` limit, about 5.3 sigma:
rejected, and left out of the sum), so the curve is the model's exact Gaussian likelihood.
The analysis' Huber weighting (limit 2.29 sigma, about 2 % of healthy innovations
down-weighted) is not a likelihood of any Gauss-Markov model: on 16 one-hour mid-grade
flights with correctly modelled accelerometers (true tau 300 s = prior; seeds 71001-71016) it
shortened the pooled tau of each accelerometer axis against the unweighted filter on the same
flights: x 294 s vs 316 s, y 277 vs 297, z 311 vs 326 (ln ratio -0.071, -0.068, -0.046), the
sign of the -2 ... -14 % the identification study saw (issue 15 item 6).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from navhealth.diagnostics.channels import BETA_GROSS
from navhealth.diagnostics.isolation import innovation_loglik
from navhealth.estimation import FilterOptions, run_forward
from navhealth.flightlog.log import FlightLog
from navhealth.identification.likelihood import (
    GRID_FACTORS,
    TauLikelihood,
    flight_curve,
    tau_grid,
)
from navhealth.sensor_model import SENSORS, SensorModel


def likelihood_options(options: FilterOptions | None = None) -> FilterOptions:
    """The analysis' filter settings made the model's exact filter for a likelihood run.

    Prior inflation and covariance keeping off; the robust weighting replaced by rejection of
    gross glitches only (``BETA_GROSS``), every other innovation at full weight
    (:data:`~navhealth.identification.likelihood.LIKELIHOOD_METHOD` names this definition).
    """
    return replace(
        options or FilterOptions(),
        adaptive=False,
        keep_covariance=False,
        robust="reject",
        huber_c=math.sqrt(BETA_GROSS),
    )


def flight_tau_likelihoods(
    log: FlightLog,
    model: SensorModel,
    sensors: Sequence[str] = SENSORS,
    *,
    options: FilterOptions | None = None,
    factors: Sequence[float] = GRID_FACTORS,
    taus: Mapping[str, Sequence[float]] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, TauLikelihood]:
    """Log-likelihood curve over tau of each sensor in ``sensors`` for one flight.

    Parameters
    ----------
    log : FlightLog
        The flight (healthy: a failed unit makes the model wrong for every run).
    model : SensorModel
        The prior; each grid is ``factors`` times its tau.
    sensors : sequence of str
        Names ``accel_x`` ... ``gyro_z``.
    options : FilterOptions, optional
        The analysis' filter settings, made exact by :func:`likelihood_options`.
    factors : sequence of float
        Grid in factors of the prior tau (must include 1).
    taus : mapping, optional
        Instead of the grid: sensor -> tau values (a refinement); the prior is added to each
        and ``sensors`` is ignored.
    progress : callable, optional
        ``progress(done, total)`` after each filter run.

    Returns
    -------
    dict
        Sensor name -> :class:`TauLikelihood` (relative to the prior's log-likelihood).

    Raises
    ------
    ValueError
        When a run diverges; the message names the sensor and tau.
    """
    opts = likelihood_options(options)
    if taus is not None:
        sensors = list(taus)
    unknown = [s for s in sensors if s not in SENSORS]
    if unknown:
        raise ValueError(f"unknown sensor names {unknown}; expected {SENSORS}")
    if taus is None:
        grids = {s: tau_grid(model.axis(s).tau_s, factors) for s in sensors}
    else:
        grids = {s: np.unique(np.append(np.asarray(v, float), model.axis(s).tau_s))
                 for s, v in taus.items()}  # fmt: skip
    total = 1 + sum(int(sum(not math.isclose(t, model.axis(s).tau_s) for t in g))
                    for s, g in grids.items())  # fmt: skip
    done = 0

    def run(m: SensorModel, what: str) -> float:
        nonlocal done
        try:
            ll = innovation_loglik(run_forward(log, m, opts))
        except ValueError as exc:
            fid = log.manifest.flight_id
            raise ValueError(f"{fid}: the filter with {what} failed: {exc}") from None
        done += 1
        if progress is not None:
            progress(done, total)
        return ll

    base = run(model, "the prior model")
    out: dict[str, TauLikelihood] = {}
    for s, grid in grids.items():
        prior = model.axis(s).tau_s
        lls = []
        for tau in grid:
            if math.isclose(tau, prior):
                lls.append(base)
                continue
            lls.append(run(model.with_taus({s: tau}), f"{s} tau = {tau:.4g} s"))
        out[s] = flight_curve(grid, lls, tau_prior_s=prior, T_s=log.duration_s)
    return out
