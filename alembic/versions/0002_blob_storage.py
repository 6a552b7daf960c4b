"""PostgreSQL: store the large binary columns uncompressed, out of line

The blobs are Parquet, npz or the uploaded file: TOAST's default pglz compression made an
upload five times slower (150 ms against 32 ms for a 2 MiB CSV, bench/bench_service.py) for
little gain on float data.  SQLite has no such setting: nothing to do there.
"""

from alembic import op

revision, down_revision = "0002", "0001"

COLUMNS = (("trajectories", "original"), ("trajectories", "arrays"), ("analysis_results", "timeline"))


def _set(storage: str) -> None:
    if op.get_bind().dialect.name != "postgresql":
        return
    for table, column in COLUMNS:
        op.execute(f"ALTER TABLE {table} ALTER COLUMN {column} SET STORAGE {storage}")


def upgrade() -> None:
    _set("EXTERNAL")


def downgrade() -> None:
    _set("EXTENDED")
