from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from tipover.app.common import Id, Out
from tipover.app.systems.schemas import RevisionOut


class ParameterSetIn(BaseModel):
    system_id: Id | None = Field(
        None, description="the system these parameters are for (default: the first system)"
    )
    name: str | None = Field(None, max_length=200)
    document: dict[str, Any] = Field(description="a parameter file in the standard, wrench or thesis form")
    comment: str | None = Field(None, max_length=2000)


class ParameterRevisionIn(BaseModel):
    document: dict[str, Any]
    comment: str | None = Field(None, max_length=2000)
    reanalyze_trajectory_ids: list[Id] = Field(
        default_factory=list,
        max_length=1000,
        description="analyse these trajectories again with the new revision",
    )


class ParameterRevisionOut(RevisionOut):
    parameter_set_id: int
    form: str
    label: str | None
    warnings: list[str]
    document: dict[str, Any]


class ParameterSetOut(Out):
    id: int
    name: str
    system_id: int
    created_at: datetime
    latest: ParameterRevisionOut
    revisions: list[RevisionOut]
    reanalysis_ids: list[int] = Field(default_factory=list, description="analyses queued by this request")
