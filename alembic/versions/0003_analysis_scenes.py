"""recorded 3D scenes of finished analyses
"""

import sqlalchemy as sa

from alembic import op

revision, down_revision = "0003", "0002"


def upgrade() -> None:
    op.create_table(
        "analysis_scenes",
        sa.Column("analysis_id", sa.BigInteger().with_variant(sa.Integer(), "sqlite"), nullable=False),
        sa.Column("recording", sa.LargeBinary(), nullable=False),
        sa.Column("viser_version", sa.String(length=20), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["analysis_id"], ["analyses.id"]),
        sa.PrimaryKeyConstraint("analysis_id"),
    )
    if op.get_bind().dialect.name == "postgresql":  # as the other blobs (migration 0002)
        op.execute("ALTER TABLE analysis_scenes ALTER COLUMN recording SET STORAGE EXTERNAL")


def downgrade() -> None:
    op.drop_table("analysis_scenes")
