"""Migrations: upgrade from empty, models == migrations, downgrade one step and back; the app
refuses an unmigrated database; SQLite runs with WAL, foreign keys and synchronous=FULL."""

from __future__ import annotations

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory
from fastapi.testclient import TestClient
from sqlalchemy import inspect, text

from navhealth.all_models import import_models
from navhealth.db import (
    NotMigratedError,
    alembic_config,
    current_revision,
    head_revision,
    make_engine,
)
from navhealth.main import create_app

from .helpers import backends, new_database, service_settings


@pytest.fixture(params=backends())
def empty_db(request, tmp_path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'm.db'}"
        return
    url, drop = new_database("postgresql", tmp_path)
    command.downgrade(alembic_config(url), "base")
    yield url
    drop()


def test_upgrade_from_empty_check_and_step_down_and_back(empty_db):
    cfg = alembic_config(empty_db)
    engine = make_engine(empty_db)
    try:
        assert current_revision(engine) is None
        command.upgrade(cfg, "head")
        assert current_revision(engine) == head_revision()
        with engine.connect() as conn:  # the models and the migrations agree
            diff = compare_metadata(MigrationContext.configure(conn), import_models().metadata)
        assert diff == []
        tables = set(inspect(engine).get_table_names())
        assert {
            "orgs",
            "users",
            "api_keys",
            "aircraft",
            "sensor_units",
            "flights",
            "jobs",
            "flight_reports",
            "metric_values",
            "sensor_model_versions",
            "pooled_identifications",
            "advisories",
            "advisory_actions",
            "idempotency_keys",
            "flight_series",
            "identified_parameters",
            "tau_curve_sets",
            "identification_jobs",
            "calibration_jobs",
        } <= tables
        script = ScriptDirectory.from_config(cfg)
        prev = script.get_revision(head_revision()).down_revision
        command.downgrade(cfg, "-1")
        assert current_revision(engine) == prev
        with engine.connect() as conn:  # the step down undid something the models have
            assert compare_metadata(MigrationContext.configure(conn), import_models().metadata)
        command.upgrade(cfg, "head")
        assert current_revision(engine) == head_revision()
        with engine.connect() as conn:
            assert (
                compare_metadata(MigrationContext.configure(conn), import_models().metadata) == []
            )
        command.downgrade(cfg, "base")
        assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    finally:
        engine.dispose()


def test_app_refuses_an_unmigrated_database(tmp_path):
    settings = service_settings(f"sqlite:///{tmp_path / 'empty.db'}", tmp_path / "data")
    with pytest.raises(NotMigratedError, match="navhealth migrate"):
        with TestClient(create_app(settings)):
            pass


def test_sqlite_pragmas(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path / 'p.db'}")
    try:
        with engine.connect() as c:
            assert c.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert c.execute(text("PRAGMA foreign_keys")).scalar() == 1
            assert c.execute(text("PRAGMA synchronous")).scalar() == 2  # FULL
    finally:
        engine.dispose()
