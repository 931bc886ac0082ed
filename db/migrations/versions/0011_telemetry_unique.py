"""telemetry and commands unique per message: a redelivered message is stored once

The bridge's persistent session is acknowledged only after commit, so the broker redelivers
what a crashed bridge had not acknowledged, some of it already stored; the bridge inserts with
``ON CONFLICT DO NOTHING`` on these keys.  Each unique index replaces the (field_id, t_sent)
index it starts with, so range queries by field and time keep their index and COPY still
maintains only one.  Duplicates already stored are deleted first (the oldest row stays).

Revision ID: 0011
Revises: 0010
"""

from __future__ import annotations

from alembic import op

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None

KEYS = {
    "telemetry": ("ix_telemetry_field_t", "ux_telemetry_message", ("participant", "seq")),
    "commands": (
        "ix_commands_field_t",
        "ux_commands_message",
        ("participant", "channel", "kind", "seq"),
    ),
}


def upgrade() -> None:
    for table, (old, new, rest) in KEYS.items():
        key = ("field_id", "t_sent", *rest)
        same = " and ".join(f"a.{c} = b.{c}" for c in key)
        op.execute(f"delete from {table} a using {table} b where {same} and a.id > b.id")
        op.drop_index(old, table_name=table)
        op.create_index(new, table, list(key), unique=True)


def downgrade() -> None:
    for table, (old, new, _) in KEYS.items():
        op.drop_index(new, table_name=table)
        op.create_index(old, table, ["field_id", "t_sent"])
