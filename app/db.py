"""Engine, sessions and the migration check."""

from __future__ import annotations

import logging
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import Engine, create_engine, event, make_url
from sqlalchemy.orm import Session, sessionmaker

from tipover.app.config import Settings
from tipover.app.errors import NotMigratedError

# the top-level alembic/ of a checkout; tipover/alembic in the wheel
MIGRATIONS = Path(__file__).resolve().parents[1] / "alembic"
log = logging.getLogger("tipover")


def private_dir(path: Path) -> None:
    """Create ``path`` (and its parents) with mode 0700; an existing directory that others may
    read or enter is made 0700, with a warning (it held the data of a version before this)."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    mode = stat.S_IMODE(path.stat().st_mode)
    if mode & 0o077:
        os.chmod(path, 0o700)
        log.warning(
            "data directory %s was accessible to other users (mode %s): made it 0700", path, oct(mode)
        )


def _private_sqlite(settings: Settings) -> None:
    """The data directory 0700 and the SQLite file with its -wal/-shm 0600, before SQLite opens
    it: SQLite creates the file with mode 0644 less the umask and gives -wal/-shm the file's
    mode, so a missing file is created empty (a valid empty database) with 0600 first."""
    private_dir(settings.data_dir)
    database = make_url(settings.sqlalchemy_url).database
    if not database or database == ":memory:" or database.startswith("file:"):
        return
    path = Path(database)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.close(os.open(path, os.O_CREAT | os.O_WRONLY, 0o600))
    for p in (path, path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")):
        try:
            if stat.S_IMODE(p.stat().st_mode) & 0o077:
                os.chmod(p, 0o600)
        except FileNotFoundError:
            pass


def make_engine(settings: Settings, *, autocheckpoint: bool = True) -> Engine:
    """SQLite gets WAL, foreign keys and a busy timeout (several worker processes write), and a
    data directory and database file only its user can read (:func:`_private_sqlite`).

    ``autocheckpoint=False``: commits never copy the write-ahead log back into the database
    file themselves (with megabyte blobs nearly every commit did, inside the request: 11 ms
    against 4 ms for a 3.7 MB insert); the process that asks for this must run
    :func:`checkpoint` periodically (``tipover serve`` does, from its maintenance thread)."""
    if settings.is_sqlite:
        _private_sqlite(settings)
        # connections to a local file are cheap: keep one for every thread that may hold one
        # (anyio's 40 request threads + uploads + maintenance), so none is opened per request
        engine = create_engine(
            settings.sqlalchemy_url, connect_args={"timeout": 30}, pool_size=50, max_overflow=50
        )

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn, _record) -> None:  # type: ignore[no-untyped-def]
            cur = dbapi_conn.cursor()
            # larger pages for a file of megabyte blobs (shorter overflow chains); only takes
            # effect on a new, empty file, so it must come before the switch to WAL
            cur.execute("PRAGMA page_size=16384")
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.execute("PRAGMA synchronous=NORMAL")
            if not autocheckpoint:
                cur.execute("PRAGMA wal_autocheckpoint=0")
            cur.close()

        return engine
    return create_engine(settings.sqlalchemy_url, pool_pre_ping=True, pool_size=10, max_overflow=40)


def alembic_config(url: str):  # type: ignore[no-untyped-def]
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(settings: Settings, revision: str = "head") -> None:
    from alembic import command

    if settings.is_sqlite:
        _private_sqlite(settings)
    command.upgrade(alembic_config(settings.sqlalchemy_url), revision)


def downgrade(settings: Settings, revision: str = "base") -> None:
    from alembic import command

    command.downgrade(alembic_config(settings.sqlalchemy_url), revision)


def check_migrated(engine: Engine, url: str) -> None:
    """Raise :class:`NotMigratedError` unless the database is at the newest migration."""
    from alembic.runtime.migration import MigrationContext
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(alembic_config(url)).get_current_head()
    with engine.connect() as conn:
        current = MigrationContext.configure(conn).get_current_revision()
    if current != head:
        raise NotMigratedError(
            f"database {engine.url.render_as_string(hide_password=True)} is at migration "
            f"{current or 'none'}, the code needs {head}: run `tipover db upgrade`"
        )


def checkpoint(engine: Engine) -> None:
    """Copy what the SQLite write-ahead log holds into the database file, without waiting
    for readers or blocking writers (PASSIVE); nothing to do on other databases."""
    if engine.dialect.name == "sqlite":
        with engine.connect() as conn:
            conn.exec_driver_sql("PRAGMA wal_checkpoint(PASSIVE)")


class Database:
    """Engine + session factory for one database (``autocheckpoint``: see :func:`make_engine`)."""

    def __init__(self, settings: Settings, *, autocheckpoint: bool = True) -> None:
        self.settings = settings
        self.engine = make_engine(settings, autocheckpoint=autocheckpoint)
        self.sessions = sessionmaker(self.engine, expire_on_commit=False)

    @contextmanager
    def session(self) -> Iterator[Session]:
        """A session committed on success, rolled back on any error."""
        with self.sessions() as s:
            try:
                yield s
                s.commit()
            except BaseException:
                s.rollback()
                raise
