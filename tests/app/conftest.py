"""Service fixtures: real databases built by the real migrations, one client per test.

``db_kind`` runs a test on a fresh SQLite file and on the real PostgreSQL on localhost
(``TIPOVER_TEST_PG``, default ``postgresql+psycopg://postgres@127.0.0.1:5432/postgres``).
Where PostgreSQL does not answer the PostgreSQL half is skipped with that reason, except under
CI (``CI=true``), where it fails: CI must test the scale-out path.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from tipover.app.config import Settings
from tipover.app.db import Database, upgrade
from tipover.app.main import create_app
from tipover.app.models import Base, User
from tipover.app.security import create_token

PG_ADMIN_URL = os.environ.get("TIPOVER_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
REDIS_URL = os.environ.get("TIPOVER_TEST_REDIS", "redis://127.0.0.1:6379/15")
ROLES = ("viewer", "operator", "editor", "admin")


def _unavailable(what: str, err: Exception) -> None:
    msg = f"{what} is not reachable here ({type(err).__name__}: {str(err).splitlines()[0]})"
    if os.environ.get("CI") == "true":
        pytest.fail(msg + "; CI must run it")
    pytest.skip(msg)


@pytest.fixture(scope="session")
def pg_server() -> Iterator[str]:
    """A fresh PostgreSQL database for this test session; its URL."""
    name = f"tipover_test_{uuid.uuid4().hex[:10]}"
    admin = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as c:
            c.execute(text(f'CREATE DATABASE "{name}"'))
    except Exception as e:
        admin.dispose()
        _unavailable("PostgreSQL", e)
    url = admin.url.set(database=name).render_as_string(hide_password=False)
    yield url
    with admin.connect() as c:
        c.execute(text(f"SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = '{name}'"))
        c.execute(text(f'DROP DATABASE IF EXISTS "{name}"'))
    admin.dispose()


def make_settings(kind: str, tmp_path, request, **extra) -> Settings:  # type: ignore[no-untyped-def]
    if kind == "sqlite":
        return Settings(data_dir=tmp_path / "data", **extra)
    url = request.getfixturevalue("pg_server")
    s = Settings(data_dir=tmp_path / "data", database_url=url, **extra)
    # a clean schema per test: drop everything, then the real migrations build it again
    eng = create_engine(url)
    with eng.begin() as c:
        Base.metadata.drop_all(c)
        c.execute(text("DROP TABLE IF EXISTS alembic_version"))
    eng.dispose()
    return s


@pytest.fixture(params=["sqlite", "postgres"])
def db_kind(request) -> str:  # type: ignore[no-untyped-def]
    return request.param


@pytest.fixture
def settings(db_kind, tmp_path, request) -> Settings:  # type: ignore[no-untyped-def]
    s = make_settings(db_kind, tmp_path, request, lease_s=5.0)
    upgrade(s)
    return s


@dataclass
class Service:
    settings: Settings
    client: TestClient
    db: Database
    headers: dict[str, dict[str, str]]  # role -> Authorization header

    def as_(self, role: str) -> dict[str, str]:
        return self.headers[role]


@pytest.fixture
def service(settings) -> Iterator[Service]:  # type: ignore[no-untyped-def]
    app = create_app(settings)
    db: Database = app.state.db
    headers = {}
    with db.session() as s:
        for role in ROLES:
            user = User(username=f"{role}-user", role=role)
            s.add(user)
            s.flush()
            _, plain = create_token(s, user, f"test {role}")
            headers[role] = {"Authorization": f"Bearer {plain}"}
    with TestClient(app) as client:
        yield Service(settings, client, db, headers)
    db.engine.dispose()


@pytest.fixture
def demo(service) -> Service:  # type: ignore[no-untyped-def]
    """The service with the demo system, reference parameters and §5.4 trajectories queued."""
    from tipover.app.seed import seed_demo

    with service.db.session() as s:
        seed_demo(s, service.settings.max_samples)
    return service


def run_worker(service: Service, jobs: int) -> int:
    """Run queued analyses in this process (the same code the worker processes run)."""
    from tipover.app.worker.embedded import worker_loop

    return worker_loop(service.settings, "pytest", max_jobs=jobs)
