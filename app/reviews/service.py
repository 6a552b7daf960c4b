"""Review history across all analyses: who decided what, when, on which motion."""

from __future__ import annotations

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from tipover.app.common import Page, PageParams, matching, paginate, sort_by
from tipover.app.models import Analysis, Review, Trajectory, User
from tipover.app.reviews.schemas import ReviewHistoryOut, ReviewQuery

SORTABLE = {
    "id": Review.id,
    "created_at": Review.created_at,
    "analysis_id": Review.analysis_id,
    "trajectory_name": Trajectory.name,
    "username": User.username,
    "decision": Review.decision,
}
"""The history's ``sort`` fields and their columns."""


def page(db: Session, paging: PageParams, where: ReviewQuery) -> Page[ReviewHistoryOut]:
    """The decisions ``where`` selects, with the reviewer's name and the trajectory reviewed
    (``q``: a part of either name), newest first or by its ``sort`` (one of :data:`SORTABLE`)."""
    terms = sort_by(db, where.sort, SORTABLE, Review.id) or [Review.id.desc()]
    query = (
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
    if where.q:
        either = or_(
            Trajectory.name.icontains(where.q, autoescape=True),
            User.username.icontains(where.q, autoescape=True),
        )
        query = query.where(either)
    query = matching(
        query,
        (Review.decision, where.decision),
        (Review.user_id, where.user_id),
        (Review.analysis_id, where.analysis_id),
    )
    return paginate(db, query, terms, paging, lambda row: ReviewHistoryOut.model_validate(dict(row._mapping)))
