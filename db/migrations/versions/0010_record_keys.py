"""record keys: audit rows and run events written through the outbox carry its record's key

So that a record applied, then the process killed before its spool was trimmed, adds no second
row when it is applied again (db/outbox.py).

Revision ID: 0010
Revises: 0009
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None

TABLES = ("audit_log", "run_events")


def upgrade() -> None:
    for table in TABLES:
        op.add_column(table, sa.Column("record_key", sa.String(length=32), nullable=True))
        op.create_unique_constraint(f"{table}_record_key_key", table, ["record_key"])


def downgrade() -> None:
    for table in TABLES:
        op.drop_constraint(f"{table}_record_key_key", table, type_="unique")
        op.drop_column(table, "record_key")
