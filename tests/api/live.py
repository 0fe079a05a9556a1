"""A real uvicorn server on a free loopback port, in a thread, for tests that need real HTTP."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import uvicorn


class NullRunner:
    """A job runner that runs nothing (the jobs stay queued): no analysis load in the test."""

    name = "test"

    def submit(self, job_id: str) -> None:
        pass

    def submit_identification(self, job_id: str) -> None:
        pass

    def pending(self, job_id: str) -> bool:
        return False

    def healthy(self) -> tuple[bool, str]:
        return True, "test"

    def close(self) -> None:
        pass


@contextmanager
def serve(app: Any, *, http: str = "auto") -> Iterator[str]:
    """Run ``app`` with uvicorn (``http``: ``auto``, ``httptools`` or ``h11``); yields the
    base URL and stops the server on exit."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, http=http, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    t0 = time.monotonic()
    try:
        while not server.started:
            if not thread.is_alive() or time.monotonic() - t0 > 30:
                raise RuntimeError("the test server did not start")
            time.sleep(0.02)
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()
