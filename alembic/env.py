"""Alembic environment: the URL comes from the caller's config (``tipover.app.db.alembic_config``),
else from the service's settings (``alembic -c alembic.ini ...`` in a checkout)."""

from __future__ import annotations

from sqlalchemy import create_engine

import tipover.app.identifications.models  # noqa: F401  (its table joins Base.metadata)
from alembic import context
from tipover.app.models import Base

config = context.config
target_metadata = Base.metadata


def run_migrations_online() -> None:
    url = config.get_main_option("sqlalchemy.url")
    if not url:
        from tipover.app.config import Settings

        url = Settings().sqlalchemy_url
    engine = create_engine(url)
    with engine.connect() as connection:
        context.configure(connection=connection, target_metadata=target_metadata, render_as_batch=True)
        with context.begin_transaction():
            context.run_migrations()
    engine.dispose()


run_migrations_online()
