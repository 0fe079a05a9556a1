"""One unit's tuned model from its healthy flights' likelihood curves (``navhealth identify``).

The one code path of the likelihood route shared by the CLI and the service: the caller
hands over each healthy flight's first-pass curves (the coarse tau grid under the prior) and
a ``refilter`` callable that re-filters those same flights under other taus or at refinement
taus. Where the flights' logs live (files for the CLI, the raw-log store for the service) and
how the re-filtering is spread over processes is the caller's business; the pooling, the
refinement, the one-at-a-time adoption (:func:`tune_by_likelihood`) and the tuned model
(:func:`tune_model`, sigma held) are here, so both give the same model from the same flights.

``refilter`` may raise: the service's raises when the curves it needs are not stored yet,
queues the flights' tasks and calls this again once they are; every step is deterministic in
the curves, so the replay reaches the same point and goes on.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from navhealth.identification.gauss_markov import Identification
from navhealth.identification.likelihood import (
    MODEL_SD_LN_TAU,
    TauLikelihood,
    not_identified,
    tune_by_likelihood,
)
from navhealth.identification.tuning import tune_model
from navhealth.sensor_model import SENSORS, SensorModel

#: ``refilter(taus, extra)``: the healthy flights' curves (in the order of the first pass)
#: with the model's tau set to ``taus``; ``extra`` None for the coarse grid, else
#: sensor -> tau values of a refinement
Refilter = Callable[
    [Mapping[str, float], Mapping[str, list[float]] | None], list[dict[str, TauLikelihood]]
]


@dataclass(frozen=True)
class UnitIdentification:
    """What :func:`identify_unit_model` found.

    Attributes
    ----------
    model : SensorModel
        The tuned model (a copy of the prior where nothing was adopted), with its
        ``identified`` block and ``provenance`` (``method = "likelihood"``).
    identified : dict
        Sensor -> the last round's :class:`Identification`.
    adopted : list of str
        Sensors adopted, in the order they were adopted.
    taus : dict
        Sensor -> tau of the final model [s].
    """

    model: SensorModel
    identified: dict[str, Identification]
    adopted: list[str]
    taus: dict[str, float]


def identify_unit_model(
    prior: SensorModel,
    first_pass: Sequence[Mapping[str, TauLikelihood]],
    refilter: Refilter,
    *,
    flights: Sequence[str],
    excluded: Sequence[str] = (),
    versions: Mapping[str, str] | None = None,
    k_sd: float = 2.0,
    model_sd: float = MODEL_SD_LN_TAU,
) -> UnitIdentification:
    """Pool, refine and adopt one tau at a time; the tuned model of one unit.

    Parameters
    ----------
    prior : SensorModel
        The model every curve of ``first_pass`` was computed under.
    first_pass : sequence of dict
        Per healthy flight, sensor -> its coarse-grid :class:`TauLikelihood` under ``prior``.
    refilter : callable
        See :data:`Refilter`; never called for the coarse grid under the prior (that is
        ``first_pass``).
    flights : sequence of str
        Ids of the flights of ``first_pass`` (same order), recorded in the model.
    excluded : sequence of str
        Flights left out (a unit failed on them), recorded in the provenance.
    versions : mapping, optional
        Code versions for the provenance.
    k_sd, model_sd
        The adoption rule's threshold and the sd floor of ln tau
        (:func:`~navhealth.identification.likelihood.tune_by_likelihood`).

    Returns
    -------
    UnitIdentification

    Raises
    ------
    ValueError
        When ``flights`` and ``first_pass`` differ in length or a curve is malformed.
    """
    if len(flights) != len(first_pass):
        raise ValueError(
            f"identify_unit_model: {len(flights)} flight ids for {len(first_pass)} curve sets"
        )
    prior_taus = {s: float(prior.axis(s).tau_s) for s in SENSORS}
    first = [dict(f) for f in first_pass]

    def evaluate(taus: Mapping[str, float], extra: Mapping[str, np.ndarray] | None):  # noqa: ANN202
        if extra is None and dict(taus) == prior_taus:
            return first
        ex = None if extra is None else {s: [float(v) for v in t] for s, t in extra.items()}
        return refilter(dict(taus), ex)

    order: list[str] = []
    if first:
        sigmas = {s: prior.axis(s).bias_sigma for s in SENSORS}
        ids, taus, order, _ = tune_by_likelihood(
            evaluate, prior_taus, sigmas, k_sd=k_sd, model_sd=model_sd
        )
    else:  # still a complete model, with the reason in its identified block
        why = "every flight has a failed unit: no healthy flight to identify on"
        ids, taus = dict.fromkeys(SENSORS, not_identified(why)), dict(prior_taus)
    # sigma is held in the likelihood: only tau is adopted
    tuned, _ = tune_model(
        prior, ids, flights=list(flights), versions=versions, k_sd=k_sd, adopt_sigma=False
    )
    prov: dict[str, Any] = dict(tuned.provenance or {})
    prov.update(method="likelihood", excluded=list(excluded), adoption_order=list(order))
    data = tuned.to_dict()
    data["provenance"] = prov
    return UnitIdentification(SensorModel.model_validate(data), ids, order, taus)
