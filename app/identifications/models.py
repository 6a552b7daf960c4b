"""The ``identifications`` table (migration 0004): one row per identification run."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Float, ForeignKey, LargeBinary
from sqlalchemy.orm import Mapped, mapped_column

from tipover.app.models import ID, TS, Base, utcnow


class Identification(Base):
    """A run: the revision it created (``parameter_set_revision_id``) from the prior revision
    and system revision it used, its settings, the logs (name, role, SHA-256, samples), a
    summary for lists, the report as JSON and as self-contained HTML (UTF-8)."""

    __tablename__ = "identifications"
    id: Mapped[int] = mapped_column(ID, primary_key=True)
    parameter_set_id: Mapped[int] = mapped_column(ForeignKey("parameter_sets.id"), index=True)
    parameter_set_revision_id: Mapped[int] = mapped_column(ForeignKey("parameter_set_revisions.id"))
    prior_revision_id: Mapped[int] = mapped_column(ForeignKey("parameter_set_revisions.id"))
    system_revision_id: Mapped[int] = mapped_column(ForeignKey("system_revisions.id"))
    options: Mapped[dict[str, Any]] = mapped_column(JSON)
    logs: Mapped[list[Any]] = mapped_column(JSON)
    analysis_ids: Mapped[list[Any]] = mapped_column(JSON, default=list)
    compute_s: Mapped[float] = mapped_column(Float)
    summary: Mapped[dict[str, Any]] = mapped_column(JSON)
    report_json: Mapped[dict[str, Any]] = mapped_column(JSON, deferred=True)
    report_html: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(TS, default=utcnow)
