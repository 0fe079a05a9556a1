"""A real ``navhealth serve`` process for the soak sections: databases, keys, memory, kills.

The databases come from :func:`tests.api.helpers.new_database` (SQLite in the run's temp
directory, or a throwaway PostgreSQL database created and dropped on the machine's server),
organisations, keys and users from :func:`tests.api.helpers.make_org`, as in the service
tests; the server is the CLI's ``serve`` on a free loopback port, its output kept in a log
file so unhandled exceptions (tracebacks) can be counted afterwards.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
from tests.api.helpers import PG_ENV

DEFAULT_PG = "postgresql+psycopg://postgres@127.0.0.1:5432/test"


def postgres_url() -> str | None:
    """``NAVHEALTH_TEST_DATABASE_URL``, or the machine's 127.0.0.1:5432 when it answers (the
    same default as ``make bench``); also sets the variable for ``new_database``."""
    url = os.environ.get(PG_ENV)
    if not url:
        try:
            socket.create_connection(("127.0.0.1", 5432), timeout=1).close()
        except OSError:
            return None
        url = DEFAULT_PG
    try:
        from sqlalchemy import create_engine, text

        engine = create_engine(url)
        with engine.connect() as c:
            c.execute(text("SELECT 1"))
        engine.dispose()
    except Exception:  # noqa: BLE001 - any failure means: no PostgreSQL for this run
        return None
    os.environ[PG_ENV] = url
    return url


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_kib(pid: int, field: str = "VmRSS") -> int:
    """``VmRSS`` (resident now) or ``VmHWM`` (peak resident) of ``pid`` in KiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def reset_peak(pid: int) -> None:
    """Reset ``VmHWM`` of ``pid`` to its current RSS (Linux ``clear_refs`` value 5)."""
    Path(f"/proc/{pid}/clear_refs").write_text("5")


class Server:
    """``navhealth serve`` on ``url`` and ``data_dir``; :meth:`start` waits for ``/healthz``."""

    def __init__(self, url: str, data_dir: Path, log_path: Path, **env: Any) -> None:
        self.url, self.data_dir, self.log_path = url, data_dir, log_path
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.env = {
            **os.environ,
            "NAVHEALTH_DATABASE_URL": url,
            "NAVHEALTH_DATA_DIR": str(data_dir),
            "NAVHEALTH_QUEUE": "local",
            "NAVHEALTH_POOL_WORKERS": "1",
            "NAVHEALTH_WARMUP": "false",
            "NAVHEALTH_COOKIE_SECURE": "false",
            "NAVHEALTH_SECRET_KEY": "soak-secret",
            "NAVHEALTH_CALIBRATE_ON_DEMAND": "false",
            **{f"NAVHEALTH_{k.upper()}": str(v) for k, v in env.items()},
        }
        self.proc: subprocess.Popen | None = None
        self.start_s = 0.0

    def start(self, timeout: float = 120.0) -> float:
        """Start the server; returns the seconds until ``/healthz`` answered 200."""
        log = open(self.log_path, "ab")  # noqa: SIM115 - the child owns it
        t0 = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "navhealth.cli", "serve", "--port", str(self.port)],
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"navhealth serve exited {self.proc.returncode}: {self.tail()}")
            try:
                if httpx.get(self.base + "/healthz", timeout=5).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() - t0 > timeout:
                self.kill()
                raise RuntimeError(f"navhealth serve did not answer in {timeout} s")
            time.sleep(0.1)
        self.start_s = time.monotonic() - t0
        return self.start_s

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def kill(self) -> None:
        """SIGKILL the server process (its pool processes die with it: PR_SET_PDEATHSIG)."""
        if self.proc is not None and self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait(30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.kill()
        if self.proc is not None:  # anything left in the group (should be nothing)
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def tail(self, n: int = 5) -> str:
        try:
            return " | ".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""

    def tracebacks(self) -> int:
        """Tracebacks in the server's output so far (unhandled exceptions and logged ones)."""
        try:
            return self.log_path.read_text(errors="replace").count("Traceback (most recent")
        except OSError:
            return 0
