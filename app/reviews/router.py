"""Review history across all analyses: who decided what, when, on which motion."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from sqlalchemy import func, select

from app.common import Id, LimitQ, OffsetQ, Out, Page
from app.gate import api_router
from app.models import Analysis, Review, Trajectory, User
from app.security import DbDep, Reader

router = api_router(prefix="/reviews", tags=["reviews"])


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


@router.get("", response_model=Page[ReviewHistoryOut])
def list_reviews(
    db: DbDep,
    _: Reader,
    limit: LimitQ = 50,
    offset: OffsetQ = 0,
    decision: Literal["approved", "rejected", "changes_requested"] | None = None,
    user_id: Id | None = None,
    analysis_id: Id | None = None,
) -> Page[ReviewHistoryOut]:
    """Newest first, with the reviewer's name and the trajectory reviewed."""
    q = (
        select(
            Review.id,
            Review.analysis_id,
            Analysis.trajectory_id,
            Trajectory.name.label("trajectory_name"),
            Review.user_id,
            User.username,
            Review.decision,
            Review.comment,
            Review.created_at,
        )
        .join(Analysis, Analysis.id == Review.analysis_id)
        .join(Trajectory, Trajectory.id == Analysis.trajectory_id)
        .join(User, User.id == Review.user_id)
    )
    if decision is not None:
        q = q.where(Review.decision == decision)
    if user_id is not None:
        q = q.where(Review.user_id == user_id)
    if analysis_id is not None:
        q = q.where(Review.analysis_id == analysis_id)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = db.execute(q.order_by(Review.id.desc()).limit(limit).offset(offset)).mappings()
    items = [ReviewHistoryOut.model_validate(dict(r)) for r in rows]
    return Page(items=items, total=total, limit=limit, offset=offset)
