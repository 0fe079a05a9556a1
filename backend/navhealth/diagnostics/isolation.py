"""Isolation between coupled sensors by competing fault hypotheses (innovation likelihood).

When several sensors are out of tolerance, the smoother residuals alone cannot always say
which one failed: on a short or straight flight an accelerometer bias and a tilt driven by the
coupled horizontal gyro (accel_x <-> gyro_y, accel_y <-> gyro_x) leave nearly equal beta_S.
The forward innovations can: for each candidate sensor, the flight is re-filtered with a model
that lets that sensor carry a large, nearly constant error (sigma x WIDEN, tau = TAU_FAULT),
and the gain in the innovations' Gaussian log-likelihood over the nominal model is measured.
The hypothesis that explains the data best is the failed sensor. Measured on 600 s flights with
20-sigma steps (4 seeds x 4 faults on the coupled pairs): 16 of 16 right, with likelihood gains
of 330-470 for accelerometer faults against 54-107 for the wrong hypothesis, and a margin of
8-55 for gyro faults.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from navhealth.estimation import FilterOptions, ForwardRecord, run_forward
from navhealth.flightlog.log import FlightLog
from navhealth.sensor_model import SensorModel

#: the candidate sensor's error may grow to this multiple of its model sigma
WIDEN = 30.0
#: ... and persist (nearly constant)
TAU_FAULT_S = 1e5
#: top-two log-likelihood gains closer than this make the isolation ambiguous (ratio e^5)
AMBIGUOUS_LOGLIK = 5.0


def innovation_loglik(rec: ForwardRecord) -> float:
    """Gaussian log-likelihood of the recorded GNSS innovations, -1/2 sum(ln alpha + beta)."""
    ok = rec.used[:, :6] == 1
    alpha = rec.alpha[:, :6][ok]
    nu = rec.nu[:, :6][ok]
    return float(-0.5 * np.sum(np.log(alpha) + nu**2 / alpha))


def fault_model(model: SensorModel, sensor: str) -> SensorModel:
    """``model`` with one sensor allowed a large, persistent error."""
    data = model.to_dict()
    kind, axis = sensor.split("_")
    data[kind][axis]["bias_sigma"] *= WIDEN
    data[kind][axis]["tau_s"] = TAU_FAULT_S
    data.pop("tolerances", None)
    return SensorModel.model_validate(data)


def likelihood_gains(
    log: FlightLog,
    model: SensorModel,
    options: FilterOptions,
    candidates: Sequence[str],
) -> dict[str, float]:
    """Log-likelihood gain of each candidate's fault hypothesis over the nominal model.

    The likelihood uses the nominal innovation variances, so the robust weighting of the
    analysis (kept, so that the hypothesis runs track as the analysis did) does not enter it.
    A hypothesis whose filter diverges scores -inf; when the nominal run itself diverges no
    ranking is possible and the result is empty.
    """
    opts = replace(options, keep_covariance=False)
    try:
        base = innovation_loglik(run_forward(log, model, opts))
    except ValueError:
        return {}
    out: dict[str, float] = {}
    for s in candidates:
        try:
            out[s] = innovation_loglik(run_forward(log, fault_model(model, s), opts)) - base
        except ValueError:
            out[s] = -math.inf
    return out
