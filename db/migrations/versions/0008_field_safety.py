"""field safety: the e-stop latch and the arming hold in the database; every e-stop and its acks

Revision ID: 0008
Revises: 0007
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "field_safety",
        sa.Column("field_id", sa.String(length=32), nullable=False),
        sa.Column("estop_latched", sa.Boolean(), server_default=sa.false(), nullable=False),
        sa.Column("latched_at", sa.Double(), nullable=True),
        sa.Column("latched_by", sa.String(length=64), nullable=True),
        sa.Column("hold_reason", sa.Text(), nullable=True),
        sa.Column("hold_allows_reset", sa.Boolean(), server_default=sa.false(), nullable=False),
        sa.Column("api_instance", sa.String(length=64), nullable=True),
        sa.Column("updated_at", sa.Double(), nullable=False),
        sa.PrimaryKeyConstraint("field_id"),
    )
    op.create_table(
        "estops",
        sa.Column("id", sa.BigInteger(), nullable=False),
        sa.Column("key", sa.String(length=32), nullable=False),
        sa.Column("field_id", sa.String(length=32), nullable=False),
        sa.Column("actor", sa.String(length=64), nullable=False),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("at", sa.Double(), nullable=False),
        sa.Column("participants", postgresql.JSONB(astext_type=sa.Text()), nullable=False),
        sa.Column("acked_at", postgresql.JSONB(astext_type=sa.Text()), nullable=False),
        sa.Column("sends", sa.Integer(), nullable=False),
        sa.Column("confirmed_at", sa.Double(), nullable=True),
        sa.Column("alarm", sa.Text(), nullable=True),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("key"),
    )
    op.create_index("ix_estops_field_at", "estops", ["field_id", "at"], unique=False)


def downgrade() -> None:
    op.drop_index("ix_estops_field_at", table_name="estops")
    op.drop_table("estops")
    op.drop_table("field_safety")
