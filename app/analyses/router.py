from __future__ import annotations

from typing import Annotated, Literal

import anyio
import pyarrow as pa
from fastapi import Query, Request, Response
from fastapi.responses import StreamingResponse
from sqlalchemy import case, func, select

from tipover.app import blobs
from tipover.app.analyses import service
from tipover.app.analyses.schemas import AnalysisIn, AnalysisOut, ReviewIn, ReviewOut
from tipover.app.analyses.stream import csv_chunks, json_chunks
from tipover.app.analyses.timeline import TimelineWindowOut, window
from tipover.app.common import Id, LimitQ, OffsetQ, Page, SearchQ, UtcDateTime, sort_by
from tipover.app.disposition import content_disposition
from tipover.app.errors import Conflict
from tipover.app.gate import api_router
from tipover.app.models import Analysis, AnalysisResult, Review, SystemRevision, Trajectory
from tipover.app.security import DbDep, Reader, Reviewer, Runner
from tipover.app.storage import timeline_from_parquet

router = api_router(prefix="/analyses", tags=["analyses"])
FINISHED = ("done", "failed")


@router.post(
    "", response_model=AnalysisOut, status_code=202, responses={200: {"description": "finished within ?wait"}}
)
async def create_analysis(
    body: AnalysisIn,
    request: Request,
    response: Response,
    db: DbDep,
    who: Runner,
    wait: Annotated[float, Query(ge=0, le=300, description="seconds to wait for the result")] = 0,
) -> AnalysisOut:
    def submit() -> AnalysisOut:
        row = service.submit(
            db,
            who.user.id,
            body.trajectory_id,
            body.system_id,
            body.parameter_set_id,
            body.options.model_dump(),
        )
        db.commit()
        service.dispatch(request.app.state, [row.id])
        return AnalysisOut.model_validate(row)

    def reread(analysis_id: int) -> AnalysisOut:
        db.expire_all()
        out = AnalysisOut.model_validate(service.get(db, analysis_id))
        db.rollback()
        return out

    # database work in threads: the event loop keeps serving other requests meanwhile
    out = await anyio.to_thread.run_sync(submit)
    db.rollback()  # no connection held while waiting
    if wait > 0 and out.status not in FINISHED and await request.app.state.waiters.wait(out.id, wait):
        out = await anyio.to_thread.run_sync(reread, out.id)
    if out.status in FINISHED:
        response.status_code = 200
    return out


ANALYSIS_SORT = {
    "id": Analysis.id,
    "created_at": Analysis.created_at,
    "trajectory_name": Trajectory.name,
    "status": Analysis.status,
    "verdict": Analysis.verdict,
    "min_alpha_hat": Analysis.min_alpha_hat,
    "min_margin_mm": Analysis.min_margin_mm,
    "review_state": Analysis.review_state,
}


@router.get("", response_model=Page[AnalysisOut])
def list_analyses(
    db: DbDep,
    _: Reader,
    limit: LimitQ = 50,
    offset: OffsetQ = 0,
    status: Literal["queued", "running", "done", "failed"] | None = None,
    verdict: Literal["stable", "unstable"] | None = None,
    review_state: Literal["none", "pending", "approved", "rejected", "changes_requested"] | None = None,
    flagged: bool | None = None,
    system_id: Id | None = None,
    trajectory_id: Id | None = None,
    created_after: UtcDateTime | None = None,
    created_before: UtcDateTime | None = None,
    order: Literal["newest", "flagged_first"] = "newest",
    q: SearchQ = None,
    sort: Annotated[str | None, Query(max_length=40, description="column, '-column' descending")] = None,
) -> Page[AnalysisOut]:
    """Filterable list; ``flagged=true&review_state=pending`` is the operators' queue.  ``q``
    searches the trajectory's name; ``sort`` one of ANALYSIS_SORT (NULLs last)."""
    terms = sort_by(db, sort, ANALYSIS_SORT, Analysis.id)
    search = q
    q = select(Analysis)
    if search:
        q = q.where(
            Analysis.trajectory_id.in_(
                select(Trajectory.id).where(Trajectory.name.icontains(search, autoescape=True))
            )
        )
    for col, value in (
        (Analysis.status, status),
        (Analysis.verdict, verdict),
        (Analysis.review_state, review_state),
        (Analysis.flagged, flagged),
        (Analysis.trajectory_id, trajectory_id),
    ):
        if value is not None:
            q = q.where(col == value)
    if system_id is not None:
        q = q.where(
            Analysis.system_revision_id.in_(
                select(SystemRevision.id).where(SystemRevision.system_id == system_id)
            )
        )
    if created_after:
        q = q.where(Analysis.created_at >= created_after)
    if created_before:
        q = q.where(Analysis.created_at < created_before)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    if terms is not None:
        if sort and sort.lstrip("-") == "trajectory_name":
            q = q.join(Trajectory, Trajectory.id == Analysis.trajectory_id)
        q = q.order_by(*terms)
    elif order == "flagged_first":
        # failed first (someone must act on the reason), then the operators' queue, then flagged
        failed = case((Analysis.status == "failed", 0), else_=1)
        pending = case((Analysis.review_state == "pending", 0), else_=1)
        q = q.order_by(failed, pending, Analysis.flagged.desc(), Analysis.id.desc())
    else:
        q = q.order_by(Analysis.id.desc())
    rows = db.scalars(q.limit(limit).offset(offset))
    return Page(items=[AnalysisOut.model_validate(r) for r in rows], total=total, limit=limit, offset=offset)


@router.get("/{analysis_id}", response_model=AnalysisOut)
def get_analysis(analysis_id: Id, db: DbDep, _: Reader) -> AnalysisOut:
    return AnalysisOut.model_validate(service.get(db, analysis_id))


@router.get("/{analysis_id}/timeline", responses={200: {"content": {"text/csv": {}, "application/json": {}}}})
def get_timeline(analysis_id: Id, db: DbDep, _: Reader, format: Literal["csv", "json"] = "csv") -> Response:
    """The engine's timeline columns (README "Timeline columns"), CSV or JSON (column -> list),
    streamed in chunks of a few thousand rows (app.analyses.stream: pyarrow formats each chunk
    without the GIL, so the event loop keeps serving; memory is the stored Parquet bytes plus a
    chunk).  CSV: byte for byte pyarrow's writer on the stored table.  JSON: NaN and ±inf are
    ``null`` (valid JSON; they were the invalid tokens NaN/Infinity before)."""
    row = service.get(db, analysis_id)
    res = db.get(AnalysisResult, analysis_id)
    if row.status != "done" or res is None:
        raise Conflict(f"analysis {analysis_id} is {row.status}: no timeline yet")
    blob = blobs.get(db, res.timeline_key)
    db.rollback()  # no connection held while the body streams
    if format == "json":
        return StreamingResponse(json_chunks(blob), media_type="application/json")
    disposition = content_disposition(f"analysis_{analysis_id}_timeline.csv")
    return StreamingResponse(
        csv_chunks(blob), media_type="text/csv", headers={"Content-Disposition": disposition}
    )


@router.get("/{analysis_id}/timeline/window", response_model=TimelineWindowOut)
def get_timeline_window(
    analysis_id: Id,
    request: Request,
    db: DbDep,
    _: Reader,
    columns: Annotated[str, Query(max_length=2000, description="comma-separated column names")] = "alpha_hat",
    t_min: Annotated[float | None, Query(allow_inf_nan=False, description="s")] = None,
    t_max: Annotated[float | None, Query(allow_inf_nan=False, description="s")] = None,
    max_points: Annotated[int, Query(ge=2, le=100_000, description="per column")] = 4000,
) -> TimelineWindowOut:
    """A window of the timeline for plotting: at most ``max_points`` points per column (the
    minimum and maximum of each bucket, so no extreme is hidden), full resolution once the
    window is small enough; plus the unstable runs with their critical edge."""
    row = service.get(db, analysis_id)
    if row.status != "done":
        raise Conflict(f"analysis {analysis_id} is {row.status}: no timeline yet")

    def load() -> pa.Table:
        res = db.get(AnalysisResult, analysis_id)
        assert res is not None  # written with status done, in the same transaction
        return timeline_from_parquet(blobs.get(db, res.timeline_key))

    table = request.app.state.timelines.get(analysis_id, load)
    db.rollback()
    names = [c.strip() for c in columns.split(",") if c.strip()]
    return TimelineWindowOut(**window(table, names, t_min, t_max, max_points))


# recording a scene is CPU work (about 0.1 s per second of motion): one at a time in the API
_SCENES = anyio.CapacityLimiter(1)


@router.get(
    "/{analysis_id}/scene.viser",
    response_class=Response,
    responses={200: {"content": {"application/octet-stream": {}}, "description": "a .viser recording"}},
)
async def get_scene(analysis_id: Id, request: Request, db: DbDep, _: Reader) -> Response:
    """The recorded 3D scene of a done analysis, for viser's bundled client
    (``/viser/?playbackPath=`` this URL); recorded now if no worker has done it yet."""
    from tipover.app.analyses.scene import record

    row = await anyio.to_thread.run_sync(service.get, db, analysis_id)
    if row.status != "done":
        raise Conflict(f"analysis {analysis_id} is {row.status}: no scene yet")
    db.rollback()  # hold no connection while recording
    blob = await anyio.to_thread.run_sync(record, request.app.state.db, analysis_id, limiter=_SCENES)
    assert blob is not None  # done analyses stay done
    cache = {"Cache-Control": "private, max-age=86400"}  # a recording never changes
    return Response(blob, media_type="application/octet-stream", headers=cache)


@router.post("/{analysis_id}/reviews", response_model=ReviewOut, status_code=201)
def create_review(analysis_id: Id, body: ReviewIn, db: DbDep, who: Reviewer) -> ReviewOut:
    rev = service.review(db, service.get(db, analysis_id), who.user.id, body.decision, body.comment)
    db.commit()
    return ReviewOut.model_validate(rev)


@router.get("/{analysis_id}/reviews", response_model=list[ReviewOut])
def list_reviews(analysis_id: Id, db: DbDep, _: Reader) -> list[ReviewOut]:
    service.get(db, analysis_id)
    rows = db.scalars(select(Review).where(Review.analysis_id == analysis_id).order_by(Review.id))
    return [ReviewOut.model_validate(r) for r in rows]
