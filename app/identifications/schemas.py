from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from tipover.app.common import Out


class IdentificationLog(BaseModel):
    name: str = Field(description="the uploaded file's name")
    role: Literal["offset", "identification", "validation"]
    sha256: str = Field(description="of the uploaded bytes")
    n_samples: int = Field(description="rows of the file")


class IdentificationOptions(BaseModel):
    model: Literal["auto", "ext", "full"] = Field(description="as requested (the report names the one used)")
    period_s: float | None = Field(description="excitation period of the first log, s (None: not periodic)")
    cutoff_hz: float | None = Field(description="low-pass cut-off, Hz (None: the engine's default fs / 40)")
    physical: bool = Field(description="physically consistent (bound-constrained) fit")


class IdentificationSummary(BaseModel):
    model: str = Field(description="the model used: ext or full")
    condition_number: float = Field(description="of the weighted regressor")
    chi2_dof: float
    warnings: list[str]
    rmse_after: dict[str, float] = Field(
        description="RMSE after identification on the identification log, N (fx..fz) and N m (mx..mz)"
    )


class IdentificationOut(Out):
    id: int
    parameter_set_id: int
    parameter_set_revision_id: int = Field(description="the revision this run created")
    revision: int = Field(description="its number within the parameter set")
    prior_revision_id: int = Field(description="the revision identified against (known / prior values)")
    system_revision_id: int
    options: IdentificationOptions
    logs: list[IdentificationLog]
    analysis_ids: list[int] = Field(description="re-analyses queued with the new revision")
    compute_s: float = Field(description="reading, identification and report in the worker process, s")
    summary: IdentificationSummary
    created_by: int | None
    created_at: datetime


class IdentificationDetail(IdentificationOut):
    report: dict[str, Any] = Field(
        description="core.identification.report.report_dict (docs/identification.md)"
    )
