"""The uploaded file's own name on each flight (``flights.file_name``; issue 17 item 5).

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-17 18:50:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # nullable: flights uploaded before this revision (or as a raw body without a name) have
    # none. Plain ALTER TABLE, never a batch (copy-and-move) on SQLite: dropping the old
    # flights table would cascade-delete every flight's advisories, actions and metrics.
    op.add_column("flights", sa.Column("file_name", sa.String(length=255), nullable=True))


def downgrade() -> None:
    # SQLite >= 3.35 drops a column in place (no table copy, so no cascade; see upgrade)
    op.execute("ALTER TABLE flights DROP COLUMN file_name")
