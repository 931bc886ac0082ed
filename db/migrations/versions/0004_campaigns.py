"""campaigns

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-20 09:00:00.000000
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

RUNS_CAMPAIGN_FK = "fk_runs_campaign_id_campaigns"


def upgrade() -> None:
    op.create_table(
        "campaigns",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("field_id", sa.String(length=32), nullable=False),
        sa.Column("scenario_key", sa.String(length=64), nullable=False),
        sa.Column("method", sa.String(length=32), nullable=False),
        sa.Column("sampling", sa.String(length=16), nullable=False),
        sa.Column("n_runs", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("pet_s", sa.Double(), nullable=True),
        sa.Column("proposal_mean_s", sa.Double(), nullable=True),
        sa.Column("proposal_std_s", sa.Double(), nullable=True),
        sa.Column("data_source", sa.String(length=200), nullable=False),
        sa.Column("data_provenance", sa.String(length=16), nullable=False),
        sa.Column("draws", postgresql.JSONB(astext_type=sa.Text()), nullable=False),
        sa.Column("created_by", sa.String(length=64), nullable=True),
        sa.Column("created_at", sa.Double(), nullable=False),
        sa.ForeignKeyConstraint(["scenario_key"], ["scenarios.key"]),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index(op.f("ix_campaigns_created_at"), "campaigns", ["created_at"], unique=False)
    op.add_column("runs", sa.Column("campaign_id", sa.Integer(), nullable=True))
    op.add_column("runs", sa.Column("psi_target_s", sa.Double(), nullable=True))
    op.add_column("runs", sa.Column("weight", sa.Double(), nullable=True))
    op.create_index(op.f("ix_runs_campaign_id"), "runs", ["campaign_id"], unique=False)
    op.create_foreign_key(
        RUNS_CAMPAIGN_FK, "runs", "campaigns", ["campaign_id"], ["id"], ondelete="SET NULL"
    )


def downgrade() -> None:
    op.drop_constraint(RUNS_CAMPAIGN_FK, "runs", type_="foreignkey")
    op.drop_index(op.f("ix_runs_campaign_id"), table_name="runs")
    op.drop_column("runs", "weight")
    op.drop_column("runs", "psi_target_s")
    op.drop_column("runs", "campaign_id")
    op.drop_index(op.f("ix_campaigns_created_at"), table_name="campaigns")
    op.drop_table("campaigns")
