"""Database plumbing: declarative base, engines, units of work, after-commit hooks.

SQLite (the default) runs in WAL mode with ``foreign_keys=ON`` and ``synchronous=FULL``;
PostgreSQL is chosen by the URL. One session is one unit of work: service functions flush,
the request dependency or the task commits. Work that must only happen once the rows are
durable (sending a job to a queue) is registered with :func:`after_commit` and dropped on
rollback; files written for a transaction that rolls back are removed by :func:`on_rollback`.
"""

from __future__ import annotations

import logging
import secrets
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import MetaData, create_engine, event, text
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.orm import DeclarativeBase, Session, sessionmaker

log = logging.getLogger(__name__)

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    """Declarative base of every table; stable constraint names (STYLE section 13)."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)


def new_id(prefix: str) -> str:
    """An opaque, unguessable id such as ``fl_3kq...`` (type prefix + 128 random bits)."""
    return f"{prefix}_{secrets.token_hex(12)}"


def utcnow() -> datetime:
    """Now in UTC as a naive datetime: every timestamp column holds naive UTC on every backend."""
    return datetime.now(UTC).replace(tzinfo=None)


def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
    dbapi_conn.isolation_level = None  # SQLAlchemy emits BEGIN itself (below)
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA synchronous=FULL")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.close()


READ_ONLY = "navhealth_read_only"


def _sqlite_begin(conn: Any) -> None:
    read = conn.get_execution_options().get(READ_ONLY, False)
    conn.exec_driver_sql("BEGIN" if read else "BEGIN IMMEDIATE")


def read_only(engine: Engine) -> Engine:
    """``engine`` for units of work that mostly read: on SQLite they begin DEFERRED.

    Such a unit may still write (its first write then takes the lock, waiting up to
    busy_timeout); a write after a read that another writer overtook fails with ``database is
    locked``, which the API answers with 503 + Retry-After. PostgreSQL is unaffected.
    """
    return engine.execution_options(**{READ_ONLY: True})


def make_engine(url: str) -> Engine:
    """Engine for ``url``: SQLite gets its pragmas and its directory; PostgreSQL pre-pings."""
    u = make_url(url)
    if u.get_backend_name() == "sqlite":
        if u.database and u.database != ":memory:":
            Path(u.database).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(url, connect_args={"timeout": 30, "check_same_thread": False})
        event.listen(engine, "connect", _sqlite_pragmas)
        # BEGIN IMMEDIATE: a transaction takes the write lock when it starts, waiting up to
        # busy_timeout, so a read-then-write transaction can never fail on a stale snapshot
        # (SQLITE_BUSY_SNAPSHOT). Units of work are kept short for this reason. Read-only
        # units of work (``read_only(engine)``: GET requests) begin DEFERRED and, in WAL mode,
        # never wait for or block a writer (issue 16 H2).
        event.listen(engine, "begin", _sqlite_begin)
        return engine
    return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=10)


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)


# --- after-commit / on-rollback hooks ---------------------------------------------------------

_AFTER = "navhealth_after_commit"
_ROLLBACK = "navhealth_on_rollback"


def after_commit(session: Session, fn: Callable[..., Any], *args: Any) -> None:
    """Call ``fn(*args)`` once the session's transaction has committed (dropped on rollback)."""
    session.info.setdefault(_AFTER, []).append((fn, args))


def on_rollback(session: Session, fn: Callable[..., Any], *args: Any) -> None:
    """Call ``fn(*args)`` if the session's transaction rolls back (dropped on commit)."""
    session.info.setdefault(_ROLLBACK, []).append((fn, args))


@event.listens_for(Session, "after_commit")
def _run_after_commit(session: Session) -> None:
    todo = session.info.pop(_AFTER, [])
    session.info.pop(_ROLLBACK, None)
    for fn, args in todo:
        try:
            fn(*args)
        except Exception:  # the rows are committed; the sweeper re-sends what failed here
            log.exception("after-commit action %s failed", getattr(fn, "__name__", fn))


@event.listens_for(Session, "after_soft_rollback")
def _run_on_rollback(session: Session, previous_transaction: Any) -> None:
    if previous_transaction.parent is not None:  # only the outermost transaction counts
        return
    session.info.pop(_AFTER, None)
    for fn, args in session.info.pop(_ROLLBACK, []):
        try:
            fn(*args)
        except Exception:
            log.exception("on-rollback action %s failed", getattr(fn, "__name__", fn))


def unit_of_work(factory: sessionmaker[Session]) -> Iterator[Session]:
    """Yield a session; commit when the block ends normally, roll back on an exception."""
    session = factory()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


# --- migrations --------------------------------------------------------------------------------

MIGRATIONS_DIR = Path(__file__).resolve().parents[2] / "migrations"


def alembic_config(url: str) -> Any:
    """Alembic configuration for ``url`` with the repository's ``migrations/`` scripts."""
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    cfg.attributes["navhealth_url"] = url
    return cfg


def migrate(url: str, revision: str = "head") -> None:
    """Upgrade the database at ``url`` to ``revision`` (``navhealth migrate``)."""
    from alembic import command

    command.upgrade(alembic_config(url), revision)


def head_revision() -> str | None:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()


def current_revision(engine: Engine) -> str | None:
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


class NotMigratedError(RuntimeError):
    """The database's schema is not at the migrations' head."""


def check_migrated(engine: Engine) -> None:
    """Raise :class:`NotMigratedError` with a clear message unless the schema is at head."""
    head, current = head_revision(), current_revision(engine)
    if current != head:
        where = engine.url.render_as_string(hide_password=True)
        raise NotMigratedError(
            f"database {where} is at migration {current or '(none: empty database)'}, "
            f"the code needs {head}: run `navhealth migrate` first"
        )


class NotDurableError(RuntimeError):
    """PostgreSQL runs with a setting that can lose committed uploads on a crash."""


#: PostgreSQL settings that must be on: off loses (fsync, synchronous_commit) or corrupts
#: (full_page_writes) committed rows on a crash, i.e. confirmed uploads
DURABILITY_SETTINGS = ("fsync", "full_page_writes", "synchronous_commit")


def check_durable(engine: Engine) -> None:
    """Raise :class:`NotDurableError` naming every durability setting that is off (PostgreSQL;
    SQLite's ``synchronous=FULL`` is set by the engine itself)."""
    if engine.dialect.name != "postgresql":
        return
    with engine.connect() as conn:
        off = [
            name
            for name in DURABILITY_SETTINGS
            if str(conn.exec_driver_sql(f"SHOW {name}").scalar()).lower() in ("off", "false")
        ]
    if off:
        where = engine.url.render_as_string(hide_password=True)
        raise NotDurableError(
            f"database {where} runs with {', '.join(f'{n}=off' for n in off)}: a crash could "
            "lose confirmed uploads; turn them on (postgresql.conf or ALTER DATABASE ... SET)"
        )


def connect_problem(url: str, exc: BaseException) -> str:
    """One line saying why the database at ``url`` cannot be used (no traceback, no password)."""
    try:
        where = make_url(url).render_as_string(hide_password=True)
    except Exception:  # an unparseable URL: say so without echoing it (it may hold a password)
        where = "NAVHEALTH_DATABASE_URL"
    orig = getattr(exc, "orig", None) or exc
    first = (str(orig).strip().splitlines() or [type(orig).__name__])[0]
    return f"cannot use the database {where}: {first}"


#: what a wrong or unreachable database URL raises at connect time
def connect_errors() -> tuple[type[BaseException], ...]:
    from sqlalchemy.exc import ArgumentError, DBAPIError, NoSuchModuleError

    return ArgumentError, DBAPIError, NoSuchModuleError


def ping(engine: Engine) -> None:
    with engine.connect() as conn:
        conn.execute(text("SELECT 1"))
