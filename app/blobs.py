"""Content-addressed storage of the large byte strings: uploads, their parsed arrays, timelines.

A blob's key is the SHA-256 (hex) of its bytes; the ``blobs`` table has one row per key, and
the rows that use a blob name it by key (``trajectories.original_key`` …), so equal bytes are
stored once.  Where the bytes are depends on the database:

- **SQLite** (embedded): in files beside the database, ``<dir>/blobs/ab/ab12…`` (the row's
  ``data`` is NULL).  A file is written under a temporary name, flushed to disk and renamed into
  place before the transaction that names it commits, so a committed row always finds its
  bytes; a transaction that fails afterwards leaves at most an unnamed file (harmless, the next
  upload of the same bytes reuses it).  Inside SQLite, megabyte blobs went through the
  write-ahead log and back into the database file: each byte written twice, and under a burst
  of uploads the log grew by hundreds of MB because readers kept it from restarting — that was
  half of an upload's cost (bench/RESULTS.md, service, session 3, item 1).
- **PostgreSQL** (scale-out, workers on other machines): in ``blobs.data``, stored
  uncompressed out of line (migration 0005, as 0002 did for the old columns).

Writing is two steps: :func:`stage` puts the bytes in place outside any lock, :func:`put`
names them in the transaction.  The functions take a Session or a Connection (a migration
passes its own) and never update a stored blob: a key's bytes never change.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Connection, Engine, select
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from tipover.app.errors import StorageError
from tipover.app.models import Blob

Bind = Session | Connection | Engine

log = logging.getLogger("tipover")


def _engine(bind: Bind) -> Engine:
    return (bind.get_bind() if isinstance(bind, Session) else bind).engine


def blob_dir(bind: Bind) -> Path | None:
    """The directory of an SQLite database's blob files; None where the database keeps them."""
    url = _engine(bind).url
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        return None
    return Path(url.database).resolve().parent / "blobs"


def _path(root: Path, key: str) -> Path:
    return root / key[:2] / key


def write_file(root: Path, key: str, data: bytes) -> None:
    """Put ``data`` durably at its place under ``root`` (nothing to do when it is there).

    Only the service's user may read them: directories 0700, files 0600 (``mkstemp``'s mode,
    kept by the rename), whatever the umask."""
    target = _path(root, key)
    if target.exists() and target.stat().st_size == len(data):
        return
    root.mkdir(mode=0o700, parents=True, exist_ok=True)  # mode: only for the last part
    target.parent.mkdir(mode=0o700, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{key[:8]}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(target.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # the rename itself survives a power cut
    finally:
        os.close(dir_fd)


@dataclass(frozen=True)
class Staged:
    """Bytes made durable by :func:`stage`, not yet named in the database."""

    key: str
    size: int
    data: bytes | None  # for a database that keeps the bytes itself


def stage(bind: Bind, data: bytes, key: str | None = None) -> Staged:
    """Write ``data`` where it belongs (SQLite: its file, synced) without touching the
    database, so no lock is held meanwhile; :func:`put` names it in the transaction.
    ``key``: the SHA-256 hex of ``data`` when the caller computed it already (an upload does)."""
    return stage_at(blob_dir(bind), data, key)


def stage_at(root: Path | None, data: bytes, key: str | None = None) -> Staged:
    """:func:`stage` for a process without a database connection (the upload processes):
    ``root`` is :func:`blob_dir` of the database, None where the database keeps the bytes."""
    key = key or hashlib.sha256(data).hexdigest()
    if root is not None:
        write_file(root, key, data)
        return Staged(key, len(data), None)
    return Staged(key, len(data), data)


def put(bind: Session | Connection, blob: Staged | bytes) -> str:
    """Name a staged blob (or stage and name ``bytes``) in the current transaction; its key.
    Stage first where the transaction already holds a write lock (SQLite has one writer)."""
    staged = blob if isinstance(blob, Staged) else stage(bind, blob)
    insert = sqlite_insert if _engine(bind).dialect.name == "sqlite" else pg_insert
    stmt = insert(Blob).values(key=staged.key, size=staged.size, data=staged.data)
    bind.execute(stmt.on_conflict_do_nothing(index_elements=["key"]))
    return staged.key


def get(bind: Session | Connection, key: str) -> bytes:
    """The bytes under ``key``; :class:`StorageError` when they are missing or damaged."""
    root = blob_dir(bind)
    if root is None:
        data = bind.execute(select(Blob.data).where(Blob.key == key)).scalar()
        if data is None:
            raise StorageError(f"blob {key} is missing from the database")
        return bytes(data)
    return read_file(root, key, bind.execute(select(Blob.size).where(Blob.key == key)).scalar())


def read_file(root: Path, key: str, size: int | None) -> bytes:
    """The bytes of the file under ``root`` for ``key``, checked against the stored ``size``."""
    path = _path(root, key)
    # the message reaches API callers (an analysis's failure): it names the file below the
    # data directory, never the server's absolute paths (the log has them)
    shown = f"<data dir>/{path.relative_to(root.parent)}" if root.parent in path.parents else path.name
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        log.error("blob %s is missing: no file %s", key, path)
        raise StorageError(f"blob {key} is missing: no file {shown}") from None
    if size is None or len(data) != size:
        log.error("blob %s is damaged or unknown: %s has %d bytes, stored %s", key, path, len(data), size)
        raise StorageError(f"blob {key} is damaged or unknown: {shown} has {len(data)} bytes, stored {size}")
    return data
