"""identification runs from force-torque logs (issue 7)
"""

import sqlalchemy as sa

from alembic import op

revision, down_revision = "0004", "0003"

ID = sa.BigInteger().with_variant(sa.Integer(), "sqlite")


def upgrade() -> None:
    op.create_table(
        "identifications",
        sa.Column("id", ID, nullable=False),
        sa.Column("parameter_set_id", ID, nullable=False),
        sa.Column("parameter_set_revision_id", ID, nullable=False),
        sa.Column("prior_revision_id", ID, nullable=False),
        sa.Column("system_revision_id", ID, nullable=False),
        sa.Column("options", sa.JSON(), nullable=False),
        sa.Column("logs", sa.JSON(), nullable=False),
        sa.Column("analysis_ids", sa.JSON(), nullable=False),
        sa.Column("compute_s", sa.Float(), nullable=False),
        sa.Column("summary", sa.JSON(), nullable=False),
        sa.Column("report_json", sa.JSON(), nullable=False),
        sa.Column("report_html", sa.LargeBinary(), nullable=False),
        sa.Column("created_by", ID, nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["parameter_set_id"], ["parameter_sets.id"]),
        sa.ForeignKeyConstraint(["parameter_set_revision_id"], ["parameter_set_revisions.id"]),
        sa.ForeignKeyConstraint(["prior_revision_id"], ["parameter_set_revisions.id"]),
        sa.ForeignKeyConstraint(["system_revision_id"], ["system_revisions.id"]),
        sa.ForeignKeyConstraint(["created_by"], ["users.id"]),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index("ix_identifications_parameter_set_id", "identifications", ["parameter_set_id"])
    if op.get_bind().dialect.name == "postgresql":  # as the other blobs (migration 0002)
        op.execute("ALTER TABLE identifications ALTER COLUMN report_html SET STORAGE EXTERNAL")


def downgrade() -> None:
    op.drop_index("ix_identifications_parameter_set_id", table_name="identifications")
    op.drop_table("identifications")
