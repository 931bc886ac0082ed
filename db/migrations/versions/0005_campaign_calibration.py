"""campaigns: run-to-run calibration of the commanded PET

Revision ID: 0005
Revises: 0004
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # Campaigns made before this migration did not calibrate; say so rather than pretend.
    op.add_column(
        "campaigns",
        sa.Column("calibrate", sa.Boolean(), nullable=False, server_default=sa.false()),
    )


def downgrade() -> None:
    op.drop_column("campaigns", "calibrate")
