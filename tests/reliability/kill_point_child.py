"""Child of ``test_kill_points.py``: serve one upload and SIGKILL this process at a named point.

``python -m tests.reliability.kill_point_child URL DATA_DIR KEY POINT FILE``. The kill is a
real ``SIGKILL`` of the process that runs the app (and, through their death signal, of its
pool processes), at:

``after_fsync``
    the upload is in ``tmp/`` and fsynced, before it is validated or stored;
``after_rename``
    it is renamed into ``raw/`` (and the directory fsynced), before its rows are written;
``before_commit``
    its flight and job rows are flushed, the transaction not committed;
``after_commit``
    the transaction committed, before the answer is sent.

The hooks wrap the service's own functions from outside (nothing in the product knows of
them). Exit status -9 tells the parent the point was reached.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from typing import Any


def _die(*_: Any) -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def install(point: str) -> None:
    from sqlalchemy import event

    from navhealth import storage
    from navhealth.flights import service

    if point == "after_fsync":
        finish = storage._TempWriter.finish

        def finish_then_die(self: Any) -> Any:
            finish(self)
            _die()

        storage._TempWriter.finish = finish_then_die  # type: ignore[method-assign]
    elif point == "after_rename":
        commit = storage.RawStore.commit

        def commit_then_die(self: Any, upload: Any) -> Any:
            commit(self, upload)
            _die()

        storage.RawStore.commit = commit_then_die  # type: ignore[method-assign]
    elif point in ("before_commit", "after_commit"):
        register = service.register_upload

        def register_then_arm(session: Any, **kw: Any) -> Any:
            out = register(session, **kw)
            event.listen(session, point, _die, once=True)
            return out

        service.register_upload = register_then_arm
    else:
        raise SystemExit(f"unknown kill point {point!r}")


def main(argv: list[str]) -> int:
    from fastapi.testclient import TestClient
    from tests.api.helpers import service_settings

    from navhealth.main import create_app

    url, data_dir, key, point, path = argv
    install(point)
    settings = service_settings(url, Path(data_dir))
    with TestClient(create_app(settings)) as client:
        r = client.post(
            "/api/v1/flights",
            files={"file": ("k.zip", Path(path).read_bytes(), "application/zip")},
            headers={"Authorization": f"Bearer {key}"},
        )
    print(f"the upload was answered {r.status_code}: the kill point was never reached")
    return 3


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
