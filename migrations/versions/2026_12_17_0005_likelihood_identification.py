"""Likelihood identification per unit serial: its jobs and the flights' stored tau curves.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-17 15:50:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "identification_jobs",
        sa.Column("id", sa.String(length=32), nullable=False),
        sa.Column("org_id", sa.String(length=32), nullable=False),
        sa.Column("aircraft_id", sa.String(length=32), nullable=False),
        sa.Column("unit_serial", sa.String(length=100), nullable=False),
        sa.Column("trigger", sa.String(length=16), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("stage", sa.String(length=64), nullable=True),
        sa.Column("progress", sa.Float(), nullable=False),
        sa.Column("n_flights", sa.Integer(), nullable=False),
        sa.Column("flight_hours", sa.Float(), nullable=False),
        sa.Column("tasks_total", sa.Integer(), nullable=False),
        sa.Column("tasks_done", sa.Integer(), nullable=False),
        sa.Column("passes", sa.Integer(), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("max_attempts", sa.Integer(), nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("result", sa.JSON(), nullable=True),
        sa.Column("model_version_id", sa.String(length=32), nullable=True),
        sa.Column("created_by", sa.String(length=32), nullable=True),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.Column("dispatched_at", sa.DateTime(), nullable=True),
        sa.Column("started_at", sa.DateTime(), nullable=True),
        sa.Column("heartbeat_at", sa.DateTime(), nullable=True),
        sa.Column("finished_at", sa.DateTime(), nullable=True),
        sa.ForeignKeyConstraint(
            ["aircraft_id"],
            ["aircraft.id"],
            name=op.f("fk_identification_jobs_aircraft_id_aircraft"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["org_id"],
            ["orgs.id"],
            name=op.f("fk_identification_jobs_org_id_orgs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_identification_jobs")),
    )
    with op.batch_alter_table("identification_jobs", schema=None) as batch_op:
        batch_op.create_index(
            "ix_identification_jobs_unit", ["org_id", "unit_serial"], unique=False
        )

    op.create_table(
        "tau_curve_sets",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("org_id", sa.String(length=32), nullable=False),
        sa.Column("flight_id", sa.String(length=32), nullable=False),
        sa.Column("unit_serial", sa.String(length=100), nullable=False),
        sa.Column("model_hash", sa.String(length=64), nullable=False),
        sa.Column("request", sa.String(length=64), nullable=False),
        sa.Column("curves", sa.JSON(), nullable=False),
        sa.Column("seconds", sa.Double(), nullable=True),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(
            ["flight_id"],
            ["flights.id"],
            name=op.f("fk_tau_curve_sets_flight_id_flights"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["org_id"], ["orgs.id"], name=op.f("fk_tau_curve_sets_org_id_orgs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_tau_curve_sets")),
        sa.UniqueConstraint(
            "flight_id",
            "model_hash",
            "request",
            name=op.f("uq_tau_curve_sets_flight_id_model_hash_request"),
        ),
    )
    with op.batch_alter_table("tau_curve_sets", schema=None) as batch_op:
        batch_op.create_index("ix_tau_curve_sets_unit", ["org_id", "unit_serial"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("tau_curve_sets", schema=None) as batch_op:
        batch_op.drop_index("ix_tau_curve_sets_unit")

    op.drop_table("tau_curve_sets")
    with op.batch_alter_table("identification_jobs", schema=None) as batch_op:
        batch_op.drop_index("ix_identification_jobs_unit")

    op.drop_table("identification_jobs")
