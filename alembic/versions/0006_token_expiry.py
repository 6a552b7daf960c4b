"""API tokens that expire (security issue 12, item 10)

Adds ``api_tokens.expires_at`` (nullable: tokens made before, and an admin's service tokens,
never expire; a non-admin's token expires at most ``TIPOVER_TOKEN_MAX_DAYS`` after it was
made).  The downgrade drops the column: every token then works until it is revoked.
"""

import sqlalchemy as sa

from alembic import op

revision, down_revision = "0006", "0005"


def upgrade() -> None:
    op.add_column("api_tokens", sa.Column("expires_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("api_tokens") as batch:  # SQLite: the table is copied without it
        batch.drop_column("expires_at")
