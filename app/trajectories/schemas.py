from __future__ import annotations

from datetime import datetime

from tipover.app.common import ListQuery, Out, UtcDateTime


class TrajectoryOut(Out):
    id: int
    name: str
    content_type: str
    sha256: str
    n_samples: int
    n_joints: int
    duration_s: float
    derived: list[str]
    idempotency_key: str | None
    created_by: int | None
    created_at: datetime


class TrajectoryQuery(ListQuery):
    """``GET /trajectories``: ``q`` a part of the name in any case (``name``: in its case);
    ``sort`` one of app.trajectories.service.SORTABLE."""

    name: str | None = None
    sha256: str | None = None
    created_after: UtcDateTime | None = None
    created_before: UtcDateTime | None = None
