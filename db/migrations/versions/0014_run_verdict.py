"""runs.verdict*: an operator's pass/fail verdict and comment on a run (docs/metrics.md)

Revision ID: 0014
Revises: 0013
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0014"
down_revision = "0013"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("runs", sa.Column("verdict", sa.String(length=8), nullable=True))
    op.add_column("runs", sa.Column("verdict_comment", sa.Text(), nullable=True))
    op.add_column("runs", sa.Column("verdict_by", sa.String(length=64), nullable=True))
    op.add_column("runs", sa.Column("verdict_at", sa.Double(), nullable=True))
    op.create_check_constraint(
        "ck_runs_verdict", "runs", "verdict IS NULL OR verdict IN ('pass', 'fail')"
    )


def downgrade() -> None:
    op.drop_constraint("ck_runs_verdict", "runs", type_="check")
    for column in ("verdict_at", "verdict_by", "verdict_comment", "verdict"):
        op.drop_column("runs", column)
