"""Settings from the environment (``TIPOVER_*``), with embedded defaults."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Service settings.

    Embedded default: SQLite in ``data_dir`` and worker processes inside ``tipover serve``.
    Scale-out: ``TIPOVER_DATABASE_URL=postgresql+psycopg://...`` and ``TIPOVER_WORKER=celery``
    with ``TIPOVER_BROKER_URL=redis://...``.
    """

    model_config = SettingsConfigDict(env_prefix="TIPOVER_", extra="ignore")

    data_dir: Path = Field(Path("data"), description="SQLite file and other local state")
    static_dir: Path | None = Field(
        None,
        description="the dashboard's files with their node_modules (default: the installed package's "
        "tipover/static, in a checkout static/)",
    )
    database_url: str | None = Field(None, description="SQLAlchemy URL; default SQLite in data_dir")
    worker: Literal["embedded", "celery"] = "embedded"
    workers: int = Field(2, ge=0, description="embedded worker processes (0: none, e.g. API-only)")
    upload_processes: int = Field(
        2, ge=0, description="processes of `tipover serve` that parse uploads (0: in the request thread)"
    )
    broker_url: str = "redis://127.0.0.1:6379/0"
    max_upload_bytes: int = Field(
        200 * 2**20, gt=0, description="uploads (trajectories, logs): larger get 413"
    )
    max_json_bytes: int = Field(
        4 * 2**20, gt=0, description="JSON bodies (systems, parameter sets, reviews …): larger get 413"
    )
    max_samples: int = Field(2_000_000, gt=0)
    stream_memory_budget: int = Field(
        1 << 30,
        gt=0,
        description="bytes: an analysis whose CSV or Parquet trajectory would need more in memory "
        "(estimated from its samples) is analysed in chunks from the stored upload (docs/streaming.md)",
    )
    analysis_timeout_s: float = Field(600.0, gt=0)
    lease_s: float = Field(30.0, gt=0, description="a running job whose lease expires is retried")
    max_attempts: int = Field(3, ge=1)
    live_viewer: bool = Field(True, description="the live 3D viewer at /live/, behind the login (false: off)")
    public_url: str | None = Field(
        None,
        description="the address browsers open the service at, e.g. https://tipover.example.org: "
        "printed links (the login links of `tipover serve` and `tipover user login-link`) use it; "
        "default http://HOST:PORT of `tipover serve`, with 127.0.0.1 for a server bound to 0.0.0.0",
    )
    secure_cookies: bool = False
    session_hours: float = 12.0
    login_window_s: float = Field(900.0, gt=0, description="sliding window of the failed-login throttle (s)")
    login_max_failures_per_user: int = Field(
        5, ge=1, description="failed logins of one username within login_window_s; more get 429"
    )
    login_max_failures_per_address: int = Field(
        20, ge=1, description="failed logins from one client address within login_window_s; more get 429"
    )
    token_max_days: float = Field(
        90.0, gt=0, description="longest lifetime of an API token a non-admin makes for themself (days)"
    )

    @field_validator("public_url")
    @classmethod
    def _http_url(cls, v: str | None) -> str | None:
        if v is None or not v.strip():
            return None
        v = v.strip().rstrip("/")
        if not v.startswith(("http://", "https://")) or len(v.split("://", 1)[1]) == 0:
            raise ValueError("must be an http:// or https:// URL, e.g. https://tipover.example.org")
        return v

    @cached_property
    def sqlalchemy_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'tipover.sqlite3').resolve()}"

    @property
    def is_sqlite(self) -> bool:
        return self.sqlalchemy_url.startswith("sqlite")
