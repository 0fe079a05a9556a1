"""The upload history: accepted uploads are the flights themselves; rejected ones are kept in a
JSON-lines file per organisation under the data dir."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.db import utcnow
from navhealth.flights.models import Flight

from .query_common import iso


def _history_file(data_dir: Path | str, org_id: str) -> Path:
    return Path(data_dir) / "uploads" / f"rejected-{org_id}.jsonl"


def record_rejection(
    data_dir: Path | str,
    *,
    org_id: str,
    username: str,
    filename: str,
    size: int | None,
    status: int,
    detail: str,
    problems: Iterable[Any] = (),
) -> None:
    """Append a rejected upload to the organisation's history (one JSON line, O_APPEND)."""
    path = _history_file(data_dir, org_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps(
        {
            "at": iso(utcnow()),
            "user": username,
            "file": filename[:200],
            "size": size,
            "status": status,
            "detail": detail[:500],
            "problems": list(problems)[:50],
        },
        ensure_ascii=False,
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
    with os.fdopen(fd, "a", encoding="utf-8") as f:
        f.write(line + "\n")


def upload_history(
    session: Session, *, org_id: str, data_dir: Path | str, limit: int = 100
) -> list[dict[str, Any]]:
    """Accepted uploads (flights) and rejected ones (with reasons), newest first."""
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
                "file": f"{f.tail} {f.flight_id}",
                "outcome": "accepted",
                "flight": f.id,
                "status": f.status,
                "detail": f.format,
                "problems": [],
            }
        )
    path = _history_file(data_dir, org_id)
    if path.is_file():
        lines = path.read_text(encoding="utf-8").splitlines()[-limit:]
        for ln in lines:
            try:
                r = json.loads(ln)
            except json.JSONDecodeError:
                continue
            out.append({**r, "outcome": "rejected", "flight": None})
    out.sort(key=lambda r: r.get("at") or "", reverse=True)
    return out[:limit]
