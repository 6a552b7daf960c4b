"""Review history across all analyses: who decided what, when, on which motion."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from fastapi import Query
from sqlalchemy import func, or_, select

from tipover.app.common import Id, LimitQ, OffsetQ, Out, Page, SearchQ, sort_by
from tipover.app.gate import api_router
from tipover.app.models import Analysis, Review, Trajectory, User
from tipover.app.security import DbDep, Reader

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


REVIEW_SORT = {
    "id": Review.id,
    "created_at": Review.created_at,
    "analysis_id": Review.analysis_id,
    "trajectory_name": Trajectory.name,
    "username": User.username,
    "decision": Review.decision,
}


@router.get("", response_model=Page[ReviewHistoryOut])
def list_reviews(
    db: DbDep,
    _: Reader,
    limit: LimitQ = 50,
    offset: OffsetQ = 0,
    decision: Literal["approved", "rejected", "changes_requested"] | None = None,
    user_id: Id | None = None,
    analysis_id: Id | None = None,
    q: SearchQ = None,
    sort: Annotated[str | None, Query(max_length=40, description="column, '-column' descending")] = None,
) -> Page[ReviewHistoryOut]:
    """Newest first, with the reviewer's name and the trajectory reviewed; ``q`` a part of the
    trajectory's name or the reviewer's (any case); ``sort`` one of REVIEW_SORT."""
    terms = sort_by(db, sort, REVIEW_SORT, Review.id) or [Review.id.desc()]
    search = q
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
    if search:
        q = q.where(
            or_(
                Trajectory.name.icontains(search, autoescape=True),
                User.username.icontains(search, autoescape=True),
            )
        )
    if decision is not None:
        q = q.where(Review.decision == decision)
    if user_id is not None:
        q = q.where(Review.user_id == user_id)
    if analysis_id is not None:
        q = q.where(Review.analysis_id == analysis_id)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = db.execute(q.order_by(*terms).limit(limit).offset(offset)).mappings()
    items = [ReviewHistoryOut.model_validate(dict(r)) for r in rows]
    return Page(items=items, total=total, limit=limit, offset=offset)
