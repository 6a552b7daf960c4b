from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from tipover.app.common import Out


class SystemIn(BaseModel):
    document: dict[str, Any] = Field(description="a system file (README 'System file')")
    warn_alpha_hat: float | None = Field(
        None, allow_inf_nan=False, description="flag analyses whose min alpha_hat is below this"
    )
    warn_margin_mm: float | None = Field(
        None, allow_inf_nan=False, description="flag analyses whose min margin (mm) is below this"
    )
    comment: str | None = Field(None, max_length=2000)


class RevisionOut(Out):
    id: int
    revision: int
    sha256: str
    comment: str | None
    created_by: int | None
    created_at: datetime


class SystemRevisionOut(RevisionOut):
    system_id: int
    document: dict[str, Any]
    package_key: str | None = Field(
        None, description="SHA-256 of the robot description package it was imported from (its meshes)"
    )
    warn_alpha_hat: float | None
    warn_margin_mm: float | None


class SystemOut(Out):
    id: int
    name: str
    created_at: datetime
    latest: SystemRevisionOut
    revisions: list[RevisionOut]
