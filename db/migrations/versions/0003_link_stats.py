"""link statistics; telemetry indexed by (field, time)

Revision ID: 0003
Revises: 0002
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "link_stats",
        sa.Column("id", sa.BigInteger(), nullable=False),
        sa.Column("field_id", sa.String(length=32), nullable=False),
        sa.Column("participant", sa.String(length=32), nullable=False),
        sa.Column("t", sa.Double(), nullable=False),
        sa.Column("rate_hz", sa.Double(), nullable=False),
        sa.Column("latency_ms_p50", sa.Double(), nullable=True),
        sa.Column("latency_ms_p99", sa.Double(), nullable=True),
        sa.Column("states", sa.BigInteger(), nullable=False),
        sa.Column("lost", sa.BigInteger(), nullable=False),
        sa.Column("duplicates", sa.BigInteger(), nullable=False),
        sa.Column("restarts", sa.BigInteger(), nullable=False),
        sa.Column("commands", sa.BigInteger(), nullable=False),
        sa.Column("unacked", sa.BigInteger(), nullable=False),
        sa.Column("rtt_ms_p50", sa.Double(), nullable=True),
        sa.Column("rtt_ms_max", sa.Double(), nullable=True),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index(
        "ix_link_stats_field_participant_t", "link_stats", ["field_id", "participant", "t"]
    )
    op.drop_index("ix_telemetry_field_participant_t", table_name="telemetry")
    op.create_index("ix_telemetry_field_t", "telemetry", ["field_id", "t_sent"])


def downgrade() -> None:
    op.drop_index("ix_telemetry_field_t", table_name="telemetry")
    op.create_index(
        "ix_telemetry_field_participant_t", "telemetry", ["field_id", "participant", "t_sent"]
    )
    op.drop_index("ix_link_stats_field_participant_t", table_name="link_stats")
    op.drop_table("link_stats")
