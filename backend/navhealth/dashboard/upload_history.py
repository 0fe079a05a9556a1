"""The upload history: accepted uploads are the flights themselves (with the file's own name
when it was given); rejected ones, from the upload page and the REST endpoint alike, are read
from :mod:`navhealth.flights.rejections`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.flights.models import Flight
from navhealth.flights.rejections import read_rejections

from .query_common import iso


def upload_history(
    session: Session, *, org_id: str, data_dir: Path | str, limit: int = 100
) -> list[dict[str, Any]]:
    """Accepted uploads (flights) and rejected ones (with reasons), newest first.

    Each row: ``at``, ``user`` (user name or API key name), ``file`` (the file's own name, or
    None when the client sent none), ``flight_label`` (tail and flight id of an accepted one),
    ``outcome`` (accepted | rejected), ``flight``, ``status``, ``detail``, ``problems``,
    ``reason`` (``empty_file`` or None) and ``via`` (page | api; None on older lines).
    """
    from navhealth.accounts.models import ApiKey, User

    who = dict(session.execute(select(User.id, User.username).where(User.org_id == org_id)).all())
    who.update(session.execute(select(ApiKey.id, ApiKey.name).where(ApiKey.org_id == org_id)).all())
    out: list[dict[str, Any]] = []
    for f in session.scalars(
        select(Flight)
        .where(Flight.org_id == org_id)
        .order_by(Flight.created_at.desc())
        .limit(limit)
    ):
        out.append(
            {
                "at": iso(f.created_at),
                "user": who.get(f.uploaded_by or "", f.uploaded_by),
                "file": f.file_name,
                "flight_label": f"{f.tail} {f.flight_id}",
                "outcome": "accepted",
                "flight": f.id,
                "status": f.status,
                "detail": f.format,
                "problems": [],
                "reason": None,
                "via": None,
            }
        )
    for r in read_rejections(data_dir, org_id=org_id, limit=limit):
        out.append(
            {"reason": None, "via": None, **r}
            | {"outcome": "rejected", "flight": None, "flight_label": None}
        )
    out.sort(key=lambda r: r.get("at") or "", reverse=True)
    return out[:limit]
