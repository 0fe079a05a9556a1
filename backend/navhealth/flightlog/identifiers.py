"""Rules for the identifier strings of a flight log: tail, flight id, serials, aircraft type.

They become database keys and URL path segments, so every reader (and every override given
with an upload) is held to the same limits: at most the stored column's length, no control or
format characters (NUL, newlines, bidi overrides) and, for the tail, no ``/`` (a tail is one
path segment of ``/api/v1/aircraft/{tail}``).
"""

from __future__ import annotations

import unicodedata

from .errors import Problem
from .log import Manifest

#: longest allowed value per field [characters] (the database columns' sizes)
MAX_LENGTH = {
    "tail": 64,
    "flight_id": 128,
    "imu.serial": 100,
    "gnss.serial": 100,
    "aircraft_type": 100,
}
#: Unicode categories refused: control, format, surrogate, private use
_REFUSED = ("Cc", "Cf", "Cs", "Co")


def identifier_problem(field: str, value: str) -> str | None:
    """Why ``value`` is not allowed as ``field`` (one of :data:`MAX_LENGTH`), or None."""
    limit = MAX_LENGTH[field]
    if len(value) > limit:
        return f"{field} is {len(value)} characters long; at most {limit} are allowed"
    for i, ch in enumerate(value):
        if unicodedata.category(ch) in _REFUSED:
            return (
                f"{field} contains the control or format character U+{ord(ch):04X} at "
                f"position {i + 1}; only printable characters are allowed"
            )
    if field == "tail" and "/" in value:
        return f"tail {value!r} contains '/'; a tail must be usable as one URL path segment"
    return None


def manifest_problems(m: Manifest, member: str | None = None) -> list[Problem]:
    """Every identifier of ``m`` that breaks the rules, as problems naming the field."""
    values = {
        "tail": m.tail,
        "flight_id": m.flight_id,
        "imu.serial": m.imu_serial,
        "gnss.serial": m.gnss_serial,
        "aircraft_type": m.aircraft_type,
    }
    out = []
    for field, value in values.items():
        if isinstance(value, str):
            why = identifier_problem(field, value)
            if why is not None:
                out.append(Problem(member, None, field, why))
    return out
