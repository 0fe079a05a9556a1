"""Shared helpers: run the reader on bad input and pick out problems."""

from __future__ import annotations

import pytest

from navhealth.flightlog import FlightLogError, Problem, read_flightlog


def problems_of(source, **kw) -> list[Problem]:
    """The problems ``read_flightlog`` raises for ``source`` (fails if it reads fine)."""
    with pytest.raises(FlightLogError) as info:
        read_flightlog(source, **kw)
    return info.value.problems


def find(problems: list[Problem], text: str, **where) -> Problem:
    """The one problem whose message contains ``text`` at the given member/line/column."""
    hits = [
        p
        for p in problems
        if text in p.message and all(getattr(p, k) == v for k, v in where.items())
    ]
    assert hits, f"no problem with {text!r} at {where}; got:\n" + "\n".join(map(str, problems))
    return hits[0]
