"""campaigns: the spread of the targets' starts around the one ψ* asks for

Revision ID: 0006
Revises: 0005
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # Campaigns made before this migration placed every start exactly: a spread of 0 m.
    op.add_column(
        "campaigns",
        sa.Column("start_spread_m", sa.Double(), nullable=False, server_default=sa.text("0")),
    )


def downgrade() -> None:
    op.drop_column("campaigns", "start_spread_m")
