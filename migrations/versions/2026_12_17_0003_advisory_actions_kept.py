"""Advisory actions outlive re-analysis: flight, sensor and advisory snapshot on the action,
``advisory_id`` nullable with ON DELETE SET NULL (was CASCADE), ``relinked_at`` (issue 16 H3).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-17 15:50:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

FK_ADVISORY = "fk_advisory_actions_advisory_id_advisories"
FK_FLIGHT = "fk_advisory_actions_flight_id_flights"


def upgrade() -> None:
    with op.batch_alter_table("advisory_actions") as b:
        b.add_column(sa.Column("flight_id", sa.String(length=32), nullable=True))
        b.add_column(sa.Column("sensor", sa.String(length=16), nullable=True))
        b.add_column(sa.Column("advisory_data", sa.JSON(), nullable=True))
        b.add_column(sa.Column("relinked_at", sa.DateTime(), nullable=True))
    conn = op.get_bind()
    actions = sa.table(
        "advisory_actions",
        sa.column("id", sa.String),
        sa.column("advisory_id", sa.String),
        sa.column("flight_id", sa.String),
        sa.column("sensor", sa.String),
        sa.column("advisory_data", sa.JSON),
    )
    advisories = sa.table(
        "advisories",
        sa.column("id", sa.String),
        sa.column("flight_id", sa.String),
        sa.column("sensor", sa.String),
        sa.column("severity", sa.String),
        sa.column("text", sa.Text),
        sa.column("data", sa.JSON),
    )
    rows = conn.execute(
        sa.select(
            actions.c.id,
            advisories.c.flight_id,
            advisories.c.sensor,
            advisories.c.severity,
            advisories.c.text,
            advisories.c.data,
        ).join(advisories, advisories.c.id == actions.c.advisory_id)
    ).all()
    for r in rows:
        snap = dict(r.data or {})
        snap.update(sensor=r.sensor, severity=r.severity, text=r.text)
        conn.execute(
            actions.update()
            .where(actions.c.id == r.id)
            .values(flight_id=r.flight_id, sensor=r.sensor, advisory_data=snap)
        )
    with op.batch_alter_table("advisory_actions") as b:
        b.alter_column("flight_id", existing_type=sa.String(length=32), nullable=False)
        b.alter_column("advisory_id", existing_type=sa.String(length=32), nullable=True)
        b.drop_constraint(FK_ADVISORY, type_="foreignkey")
        b.create_foreign_key(
            FK_ADVISORY, "advisories", ["advisory_id"], ["id"], ondelete="SET NULL"
        )
        b.create_foreign_key(FK_FLIGHT, "flights", ["flight_id"], ["id"], ondelete="CASCADE")
        b.create_index("ix_advisory_actions_flight", ["flight_id"])


def downgrade() -> None:
    op.execute("DELETE FROM advisory_actions WHERE advisory_id IS NULL")
    with op.batch_alter_table("advisory_actions") as b:
        b.drop_index("ix_advisory_actions_flight")
        b.drop_constraint(FK_FLIGHT, type_="foreignkey")
        b.drop_constraint(FK_ADVISORY, type_="foreignkey")
        b.create_foreign_key(FK_ADVISORY, "advisories", ["advisory_id"], ["id"], ondelete="CASCADE")
        b.alter_column("advisory_id", existing_type=sa.String(length=32), nullable=False)
        b.drop_column("relinked_at")
        b.drop_column("advisory_data")
        b.drop_column("sensor")
        b.drop_column("flight_id")
