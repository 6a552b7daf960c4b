"""Robot description packages (URDF issue 15, item 4)

Adds ``system_revisions.package_key``: the blob (app/blobs.py) of the ``.zip`` / ``.tar.gz``
a revision's document was imported from, for the 3D scene's meshes (nullable: a revision
written as a system file has none).  The downgrade drops the column; the package blobs stay
(nothing else names them) until a later cleanup.
"""

import sqlalchemy as sa

from alembic import op

revision, down_revision = "0007", "0006"


def upgrade() -> None:
    with op.batch_alter_table("system_revisions") as batch:  # SQLite: a foreign key needs the copy
        batch.add_column(sa.Column("package_key", sa.String(64), nullable=True))
        batch.create_foreign_key("fk_system_revisions_package_key", "blobs", ["package_key"], ["key"])


def downgrade() -> None:
    with op.batch_alter_table("system_revisions") as batch:
        batch.drop_constraint("fk_system_revisions_package_key", type_="foreignkey")
        batch.drop_column("package_key")
