"""How a trend point is drawn: its own statistic against its tolerance, and its relation (pure).

The decision of a flight may relabel a sensor: a sensor whose F_S is far beyond its failed
tolerance becomes ``serviceable`` with ``affected_by: accel_x`` when isolation blames the
smear on another sensor, and a sensor can be ``failed`` in its own right yet ``secondary_to``
a primary fault. A trend point must show what the sensor's *own* statistic said, so:

* :func:`own_level` is the level of the flight's F_S max against that flight's F_S
  tolerances (``degraded`` / ``failed``), which every sensor metric of the flight shares (the
  β_S, τ, σ and bias points have no tolerance of their own; the F_S verdict is the sensor's);
* :func:`drawn_category` is what the point is drawn as: ``affected`` when the decision says
  another sensor explains it (never green, whatever the relabelled state), else the worse of
  the decision's state and the own level (a decision that failed the sensor on causal
  evidence with its F_S below the line is still drawn failed);
* a flight whose report flags the sensor ``insufficient_data`` (no F_S to judge) is drawn
  ``insufficient``, not serviceable;
* :func:`relation_of` reads the relation fields of a report entry.
"""

from __future__ import annotations

import json
import math
from typing import Any, NamedTuple

LEVEL_ORDER = {"serviceable": 0, "degraded": 1, "failed": 2}
#: the relation fields of ``sensors.<unit>`` in a report, in order of precedence
RELATION_FIELDS = ("affected_by", "secondary_to")

__all__ = ["Relation", "drawn_category", "own_level", "relation_of", "worst"]


class Relation(NamedTuple):
    """A report's relation of one sensor to another: ``kind`` is a field of RELATION_FIELDS."""

    kind: str
    other: str


def own_level(value: float | None, degraded: float | None, failed: float | None) -> str | None:
    """The level of a statistic against its tolerances (``None``: no value to judge).

    A value above ``failed`` is ``failed``, above ``degraded`` ``degraded``, else
    ``serviceable``; a missing tolerance is never crossed.
    """
    if value is None or not math.isfinite(value):
        return None
    if failed is not None and value > failed:
        return "failed"
    if degraded is not None and value > degraded:
        return "degraded"
    return "serviceable"


def worst(*states: str | None) -> str | None:
    """The most severe of ``states`` (unknown names and ``None`` ignored; ``None`` if none)."""
    known = [s for s in states if s in LEVEL_ORDER]
    return max(known, key=LEVEL_ORDER.__getitem__) if known else None


def drawn_category(
    state: str | None,
    level: str | None,
    relation: Relation | None,
    insufficient: bool = False,
) -> str | None:
    """What a point is drawn as: ``affected``, ``insufficient``, a state, or None.

    Parameters
    ----------
    state : str or None
        The flight's decision for the sensor (after isolation).
    level : str or None
        :func:`own_level` of the sensor's statistic on that flight.
    relation : Relation or None
        The report's relation; ``affected_by`` draws the point as ``affected`` (its own level
        goes in the hover text), ``secondary_to`` keeps the state's colour.
    insufficient : bool
        The report's ``insufficient_data`` for the sensor on that flight: a point that would
        be drawn serviceable is drawn ``insufficient`` instead (its statistic said nothing).
    """
    if relation is not None and relation.kind == "affected_by":
        return "affected"
    drawn = worst(state, level)
    if insufficient and drawn in (None, "serviceable"):
        return "insufficient"
    return drawn


def relation_of(affected_by: Any, secondary_to: Any) -> Relation | None:
    """The relation from the two report fields, as stored (a sensor name, or JSON of one).

    ``affected_by`` wins when both are set (the decision then did not fail the sensor).
    A value that is a JSON object or list (a future richer form) is read for its ``sensor`` /
    ``primary`` key, or its items joined.
    """
    for kind, raw in zip(RELATION_FIELDS, (affected_by, secondary_to), strict=True):
        other = _name(raw)
        if other:
            return Relation(kind, other)
    return None


def _name(raw: Any) -> str | None:
    if raw is None:
        return None
    if isinstance(raw, str):
        s = raw.strip()
        if s[:1] in ("{", "[", '"'):
            try:
                return _name(json.loads(s))
            except ValueError:
                return s or None
        return s or None
    if isinstance(raw, dict):
        return _name(raw.get("sensor") or raw.get("primary") or raw.get("name"))
    if isinstance(raw, list | tuple):
        names = [n for n in (_name(x) for x in raw) if n]
        return ", ".join(names) or None
    return str(raw)
