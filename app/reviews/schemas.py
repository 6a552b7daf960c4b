from __future__ import annotations

from datetime import datetime
from typing import Literal

from tipover.app.common import Id, ListQuery, Out


class ReviewHistoryOut(Out):
    id: int
    analysis_id: int
    trajectory_id: int
    trajectory_name: str
    user_id: int
    username: str
    decision: str
    comment: str
    created_at: datetime


class ReviewQuery(ListQuery):
    """``GET /reviews``: ``q`` a part of the trajectory's name or the reviewer's (any case);
    ``sort`` one of app.reviews.service.SORTABLE."""

    decision: Literal["approved", "rejected", "changes_requested"] | None = None
    user_id: Id | None = None
    analysis_id: Id | None = None
