"""Lockstep campaigns on the job queue: the campaign's kind, spec and state, and its draws

Revision ID: 0013
Revises: 0012
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects.postgresql import JSONB

revision = "0013"
down_revision = "0012"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column(
        "campaigns", sa.Column("kind", sa.String(16), nullable=False, server_default="field")
    )
    op.add_column("campaigns", sa.Column("vut", sa.String(200), nullable=True))
    op.add_column(
        "campaigns",
        sa.Column("repeat_invalid", sa.Integer, nullable=False, server_default=sa.text("0")),
    )
    op.add_column(
        "campaigns",
        sa.Column("round_size", sa.Integer, nullable=False, server_default=sa.text("1")),
    )
    op.add_column("campaigns", sa.Column("status", sa.String(16), nullable=True))
    op.add_column(
        "campaigns", sa.Column("round", sa.Integer, nullable=False, server_default=sa.text("0"))
    )
    op.add_column("campaigns", sa.Column("calibration_state", JSONB, nullable=True))
    op.add_column("campaigns", sa.Column("finished_at", sa.Double, nullable=True))
    op.create_table(
        "campaign_draws",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column(
            "campaign_id",
            sa.Integer,
            sa.ForeignKey("campaigns.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column("index", sa.Integer, nullable=False),
        sa.Column("round", sa.Integer, nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("psi_command_s", sa.Double, nullable=True),
        sa.Column("tries", sa.Integer, nullable=False, server_default=sa.text("0")),
        sa.Column("worker", sa.String(64), nullable=True),
        sa.Column("started_at", sa.Double, nullable=True),
        sa.Column("finished_at", sa.Double, nullable=True),
        sa.Column("result", sa.JSON, nullable=True),
        sa.UniqueConstraint("campaign_id", "index", name="uq_campaign_draws_index"),
    )
    op.create_index("ix_campaign_draws_status", "campaign_draws", ["campaign_id", "status"])


def downgrade() -> None:
    op.drop_index("ix_campaign_draws_status", table_name="campaign_draws")
    op.drop_table("campaign_draws")
    for column in (
        "finished_at",
        "calibration_state",
        "round",
        "status",
        "round_size",
        "repeat_invalid",
        "vut",
        "kind",
    ):
        op.drop_column("campaigns", column)
