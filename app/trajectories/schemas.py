from __future__ import annotations

from datetime import datetime

from tipover.app.common import Out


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
