"""runs: the ψ the planner is commanded, decided when the run starts

Revision ID: 0007
Revises: 0006
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("runs", sa.Column("psi_command_s", sa.Double(), nullable=True))


def downgrade() -> None:
    op.drop_column("runs", "psi_command_s")
