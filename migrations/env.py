"""Alembic environment: the URL comes from the caller (navhealth.db.alembic_config) or from
NAVHEALTH_DATABASE_URL; the engine is built by navhealth.db.make_engine (SQLite pragmas)."""

from __future__ import annotations

from alembic import context

from navhealth.all_models import import_models
from navhealth.db import make_engine

config = context.config
target_metadata = import_models().metadata


def _url() -> str:
    url = config.attributes.get("navhealth_url") or config.get_main_option("sqlalchemy.url")
    if not url:
        from navhealth.config import get_settings

        url = get_settings().database_url
    return url


def run_migrations_offline() -> None:
    context.configure(
        url=_url(), target_metadata=target_metadata, literal_binds=True, render_as_batch=True
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        context.configure(
            connection=connection, target_metadata=target_metadata, render_as_batch=True
        )
        with context.begin_transaction():
            context.run_migrations()
        return
    engine = make_engine(_url())
    try:
        with engine.connect() as conn:
            context.configure(
                connection=conn, target_metadata=target_metadata, render_as_batch=True
            )
            with context.begin_transaction():
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
