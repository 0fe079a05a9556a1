"""A dependency that accepts connections but never answers (or refuses them) costs the
service a bounded wait, not a hang (issue 16 deliver 5; the whole-service version is
tests/reliability/test_dependency_cuts.py).

Neither PostgreSQL nor Redis is needed: a blackholed :class:`TcpProxy` accepts and holds
every connection, a refusing one is not listening at all.
"""

from __future__ import annotations

import time

import pytest
from sqlalchemy.exc import OperationalError
from tests.api.helpers import service_settings
from tests.reliability.tcp_proxy import TcpProxy

from navhealth import db
from navhealth.db import PG_CONNECT_TIMEOUT_S, make_engine, ping
from navhealth.worker import BROKER_SOCKET_TIMEOUT_S, CeleryRunner


@pytest.fixture
def dead_port():
    """(port, mode) of a proxy that blackholes or refuses every connection."""
    proxies = []

    def make(mode: str) -> int:
        proxy = TcpProxy(("127.0.0.1", 9))  # never reached: cut before any connection
        proxy.cut(mode)  # type: ignore[arg-type]
        proxies.append(proxy)
        return proxy.port

    yield make
    for p in proxies:
        p.close()


def test_postgresql_connect_gives_up_on_a_silent_server(dead_port):
    port = dead_port("blackhole")
    engine = make_engine(f"postgresql+psycopg://postgres@127.0.0.1:{port}/none")
    t0 = time.monotonic()
    with pytest.raises(OperationalError, match="timeout"):
        ping(engine)
    waited = time.monotonic() - t0
    engine.dispose()
    # psycopg's own default is 130 s (libpq's: forever); every request waited with it
    assert PG_CONNECT_TIMEOUT_S - 1 <= waited < PG_CONNECT_TIMEOUT_S + 3, waited


def test_the_urls_connect_timeout_wins(monkeypatch):
    seen = {}

    def create_engine(url, **kw):
        seen[url] = kw.get("connect_args")

    monkeypatch.setattr(db, "create_engine", create_engine)
    make_engine("postgresql+psycopg://u@h/d")
    make_engine("postgresql+psycopg://u@h/d?connect_timeout=20")
    assert seen == {
        "postgresql+psycopg://u@h/d": {"connect_timeout": PG_CONNECT_TIMEOUT_S},
        "postgresql+psycopg://u@h/d?connect_timeout=20": {},
    }


@pytest.mark.parametrize(
    ("mode", "bound_s"),
    # blackholed: one socket timeout; refused: at once (Celery's default publish retried and
    # subscribed to the task's result: 19 s, measured)
    [("blackhole", BROKER_SOCKET_TIMEOUT_S + 3), ("refuse", 2.0)],
)
def test_celery_submit_fails_fast_on_an_unreachable_broker(tmp_path, dead_port, mode, bound_s):
    port = dead_port(mode)
    settings = service_settings(
        "sqlite://",
        tmp_path,
        queue="celery",
        broker_url=f"redis://127.0.0.1:{port}/0",
        celery_queue=f"nowhere-{mode}",
    )
    runner = CeleryRunner(settings)
    t0 = time.monotonic()
    with pytest.raises(Exception):  # noqa: B017 - kombu's OperationalError; the row is the truth
        runner.submit("job_unsent")
    waited = time.monotonic() - t0
    assert waited < bound_s, waited
