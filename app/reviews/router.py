"""Review history across all analyses: who decided what, when, on which motion."""

from __future__ import annotations

from typing import Annotated

from fastapi import Query

from tipover.app.common import Page
from tipover.app.deps import DB, Paging, Reader
from tipover.app.gate import api_router
from tipover.app.reviews import service
from tipover.app.reviews.schemas import ReviewHistoryOut, ReviewQuery

router = api_router(prefix="/reviews", tags=["reviews"])


@router.get("", response_model=Page[ReviewHistoryOut])
def list_reviews(
    db: DB, _: Reader, page: Paging, where: Annotated[ReviewQuery, Query()]
) -> Page[ReviewHistoryOut]:
    """Newest first, with the reviewer's name and the trajectory reviewed; ``q`` a part of the
    trajectory's name or the reviewer's (any case); ``sort`` one of app.reviews.service.SORTABLE."""
    return service.page(db, page, where)
