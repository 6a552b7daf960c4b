"""blobs by content: files beside an SQLite database, a table in PostgreSQL

Moves ``trajectories.original``, ``trajectories.arrays`` and ``analysis_results.timeline``
into ``blobs`` (app/blobs.py); the rows name them by SHA-256 (``original_key``,
``arrays_key``, ``timeline_key``).  The downgrade copies the bytes back into the columns and
leaves the files where they are.
"""

import hashlib
from datetime import UTC, datetime

import sqlalchemy as sa

from alembic import op
from tipover.app.blobs import blob_dir, read_file, write_file

revision, down_revision = "0005", "0004"

ID = sa.BigInteger().with_variant(sa.Integer(), "sqlite")
# (table, old bytes column, new key column)
MOVED = (
    ("trajectories", "original", "original_key"),
    ("trajectories", "arrays", "arrays_key"),
    ("analysis_results", "timeline", "timeline_key"),
)
blobs = sa.table(
    "blobs",
    sa.column("key", sa.String),
    sa.column("size", sa.BigInteger),
    sa.column("data", sa.LargeBinary),
    sa.column("created_at", sa.DateTime(timezone=True)),
)


def _pk(table: str) -> str:
    return "id" if table == "trajectories" else "analysis_id"


def upgrade() -> None:
    bind = op.get_bind()
    op.create_table(
        "blobs",
        sa.Column("key", sa.String(64), nullable=False),
        sa.Column("size", sa.BigInteger(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("key"),
    )
    if bind.dialect.name == "postgresql":  # uncompressed, out of line (as 0002 did)
        op.execute("ALTER TABLE blobs ALTER COLUMN data SET STORAGE EXTERNAL")
    for table, _, key_col in MOVED:
        op.add_column(table, sa.Column(key_col, sa.String(64), nullable=True))
    root = blob_dir(bind)
    seen: set[str] = set()
    for table, old, key_col in MOVED:
        pk = _pk(table)
        ids = bind.execute(sa.text(f"SELECT {pk} FROM {table}")).scalars().all()
        for row_id in ids:  # one blob in memory at a time
            data = bytes(
                bind.execute(sa.text(f"SELECT {old} FROM {table} WHERE {pk} = :i"), {"i": row_id}).scalar()
            )
            key = hashlib.sha256(data).hexdigest()
            if key not in seen:
                if root is not None:
                    write_file(root, key, data)
                stored = None if root is not None else data
                if bind.execute(sa.select(blobs.c.key).where(blobs.c.key == key)).first() is None:
                    bind.execute(
                        blobs.insert().values(
                            key=key, size=len(data), data=stored, created_at=datetime.now(UTC)
                        )
                    )
                seen.add(key)
            bind.execute(
                sa.text(f"UPDATE {table} SET {key_col} = :k WHERE {pk} = :i"), {"k": key, "i": row_id}
            )
    for table in ("trajectories", "analysis_results"):
        with op.batch_alter_table(table) as batch:
            for t, old, key_col in MOVED:
                if t == table:
                    batch.alter_column(key_col, existing_type=sa.String(64), nullable=False)
                    batch.create_foreign_key(f"fk_{table}_{key_col}", "blobs", [key_col], ["key"])
                    batch.drop_column(old)


def downgrade() -> None:
    bind = op.get_bind()
    for table, old, _ in MOVED:
        op.add_column(table, sa.Column(old, sa.LargeBinary(), nullable=True))
    root = blob_dir(bind)
    for table, old, key_col in MOVED:
        pk = _pk(table)
        rows = bind.execute(sa.text(f"SELECT {pk}, {key_col} FROM {table}")).all()
        for row_id, key in rows:
            size, data = bind.execute(sa.select(blobs.c.size, blobs.c.data).where(blobs.c.key == key)).one()
            data = read_file(root, key, size) if root is not None else data
            bind.execute(sa.text(f"UPDATE {table} SET {old} = :d WHERE {pk} = :i"), {"d": data, "i": row_id})
    for table in ("trajectories", "analysis_results"):
        with op.batch_alter_table(table) as batch:
            for t, old, key_col in MOVED:
                if t == table:
                    batch.drop_constraint(f"fk_{table}_{key_col}", type_="foreignkey")
                    batch.drop_column(key_col)
                    batch.alter_column(old, existing_type=sa.LargeBinary(), nullable=False)
    if bind.dialect.name == "postgresql":  # back to migration 0002's storage
        for table, old, _ in MOVED:
            op.execute(f"ALTER TABLE {table} ALTER COLUMN {old} SET STORAGE EXTERNAL")
    op.drop_table("blobs")
