"""Rejected uploads, kept so the upload history can show them with their reasons.

Accepted uploads are the flights themselves; a rejected one stores nothing in the database
(the upload API's contract: "422 invalid log, nothing stored"), so it is appended as one JSON
line to a file per organisation under the data dir. Both upload routes write here: the REST
endpoint (``POST /api/v1/flights``, ground stations) and the dashboard's upload page.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from navhealth.db import utcnow

#: answers that are no verdict on the file, so no history line: no organisation is known (401),
#: the caller may not upload at all (403: a viewer, a read-only key, a missing CSRF token), the
#: caller is throttled (429); a 5xx (the service could not take it) is not recorded either
NOT_RECORDED = frozenset({401, 403, 429})


def _history_file(data_dir: Path | str, org_id: str) -> Path:
    return Path(data_dir) / "uploads" / f"rejected-{org_id}.jsonl"


def record_rejection(
    data_dir: Path | str,
    *,
    org_id: str,
    by: str,
    file_name: str | None,
    size: int | None,
    status: int,
    detail: str,
    problems: Iterable[Any] = (),
    reason: str | None = None,
    via: str = "page",
) -> None:
    """Append a rejected upload to the organisation's history (one JSON line, O_APPEND).

    Parameters
    ----------
    by : str
        Who uploaded: the user name, or the API key's name.
    file_name : str or None
        The file's own name as the client sent it (None for a nameless raw body).
    status, detail, problems, reason
        The HTTP status and the error body's ``detail``, ``problems`` and ``reason``.
    via : {"page", "api"}
        The dashboard's upload page or the REST endpoint.
    """
    if status in NOT_RECORDED or status >= 500:
        return
    path = _history_file(data_dir, org_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps(
        {
            "at": utcnow().isoformat(timespec="seconds") + "Z",
            "user": by,
            "file": (file_name or "")[:255] or None,
            "size": size,
            "status": status,
            "detail": detail[:500],
            "problems": list(problems)[:50],
            "reason": reason,
            "via": via,
        },
        ensure_ascii=False,
    )
    # one write of one line on an O_APPEND descriptor: concurrent uploads never interleave
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
    with os.fdopen(fd, "a", encoding="utf-8") as f:
        f.write(line + "\n")


def read_rejections(data_dir: Path | str, *, org_id: str, limit: int = 100) -> list[dict[str, Any]]:
    """The organisation's last ``limit`` rejected uploads, oldest first (bad lines skipped)."""
    path = _history_file(data_dir, org_id)
    if not path.is_file():
        return []
    out = []
    for ln in path.read_text(encoding="utf-8").splitlines()[-limit:]:
        try:
            r = json.loads(ln)
        except json.JSONDecodeError:
            continue
        if isinstance(r, dict):
            out.append(r)
    return out
