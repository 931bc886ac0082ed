"""runs.site: the field's site when the run started (docs/site.md)

Revision ID: 0012
Revises: 0011
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects.postgresql import JSONB

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("runs", sa.Column("site", JSONB, nullable=True))


def downgrade() -> None:
    op.drop_column("runs", "site")
