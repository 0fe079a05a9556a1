"""Identification of first-order Gauss-Markov sensor errors and model tuning (ALGORITHMS 6).

Public API
----------
sample_acf, AcfEstimate, observable_mask : per-record unbiased ACF (storable for pooling).
fit_gauss_markov, identify, Identification : LS fit of sigma^2 exp(-alpha t), 95 % interval.
pool : the same over several flights of one sensor.
accept, tune_model, iterate_tuning : acceptance rule and the tuned sensor model.
simulate_gauss_markov, validate_identification : exact AR(1) records; Monte-Carlo figures.
"""

from navhealth.identification.acf import AcfEstimate, observable_mask, sample_acf
from navhealth.identification.gauss_markov import (
    Identification,
    decimation_factor,
    fit_gauss_markov,
    identify,
    simulate_gauss_markov,
    validate_identification,
)
from navhealth.identification.pooling import pool
from navhealth.identification.tuning import accept, iterate_tuning, tune_model

__all__ = [
    "AcfEstimate",
    "Identification",
    "accept",
    "decimation_factor",
    "fit_gauss_markov",
    "identify",
    "iterate_tuning",
    "observable_mask",
    "pool",
    "sample_acf",
    "simulate_gauss_markov",
    "tune_model",
    "validate_identification",
]
