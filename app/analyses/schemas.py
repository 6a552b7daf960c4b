from __future__ import annotations

import math
from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field, field_validator

from app.common import Id, Out


class AnalysisOptionsIn(BaseModel):
    nominal: Literal["first", "max"] | float = Field(
        "first", description="alpha_nom: first sample, most stable sample, or a positive value"
    )

    @field_validator("nominal")
    @classmethod
    def _positive(cls, v: Any) -> Any:
        if isinstance(v, float) and not 0 < v < math.inf:
            raise ValueError("a nominal value must be positive and finite")
        return v


class AnalysisIn(BaseModel):
    trajectory_id: Id
    system_id: Id | None = Field(None, description="default: the trajectory's first system")
    parameter_set_id: Id | None = Field(None, description="default: the system's newest parameter set")
    options: AnalysisOptionsIn = Field(default_factory=AnalysisOptionsIn)


class AnalysisOut(Out):
    id: int
    trajectory_id: int
    system_revision_id: int
    parameter_set_revision_id: int
    options: dict[str, Any]
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    attempts: int
    verdict: str | None
    min_alpha_hat: float | None
    min_margin_mm: float | None
    flagged: bool
    review_state: str
    summary: dict[str, Any] | None
    error: dict[str, Any] | None
    created_by: int | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    compute_s: float | None


class ReviewIn(BaseModel):
    decision: Literal["approved", "rejected", "changes_requested"]
    comment: str = Field("", max_length=10_000)


class ReviewOut(Out):
    id: int
    analysis_id: int
    user_id: int
    decision: str
    comment: str
    created_at: datetime
