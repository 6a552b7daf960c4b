from __future__ import annotations

from typing import Annotated

import anyio
from fastapi import Header, Query, Request, Response
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from tipover.app import blobs
from tipover.app.common import Id, LimitQ, OffsetQ, Page, SearchQ, UtcDateTime, sort_by
from tipover.app.disposition import content_disposition
from tipover.app.errors import Unprocessable
from tipover.app.gate import api_router
from tipover.app.models import Trajectory
from tipover.app.security import DbDep, Principal, Reader, Runner
from tipover.app.systems.service import default_system_id
from tipover.app.trajectories import service
from tipover.app.trajectories.multipart import parse_multipart
from tipover.app.trajectories.schemas import TrajectoryOut

router = api_router(prefix="/trajectories", tags=["trajectories"])

# Uploads are handled this many at a time, from the first body byte to the stored row; the
# others wait with their bodies unread (TCP flow control holds them in the clients' buffers).
# Streaming 100 bodies at once made every event-loop turn handle 100 sockets' chunks, and a
# read that needs several turns waited behind all of them (bench/RESULTS.md).  Parsing and
# storing run in threads of their own, so reads never wait for the shared thread pool either.
_UPLOADS = anyio.CapacityLimiter(4)
_RECEIVING = anyio.Semaphore(4)

UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {
                        "file": {"type": "string", "format": "binary"},
                        "name": {"type": "string"},
                    },
                }
            },
            "application/json": {"schema": {"type": "object", "description": "ROS 2 JointTrajectory"}},
            "text/csv": {"schema": {"type": "string"}},
        },
    }
}


@router.post(
    "",
    response_model=TrajectoryOut,
    status_code=201,
    openapi_extra=UPLOAD_BODY,
    responses={200: {"description": "an earlier upload with the same Idempotency-Key"}},
)
async def upload_trajectory(
    request: Request,
    response: Response,
    who: Runner,
    db: DbDep,
    system_id: Id | None = None,
    name: str | None = None,
    idempotency_key: Annotated[str | None, Header(max_length=200)] = None,
) -> TrajectoryOut:
    """Upload a trajectory: multipart field ``file`` (CSV or JSON), or the file as the body
    (``application/json`` for ROS 2 JointTrajectory, ``text/csv``).  The name (``name``, else
    the multipart field ``name``, else the file's name) may not hold control characters."""
    if name is not None:
        service.check_name(name, "name")  # before the body is read
    async with _RECEIVING:
        row, created = await _receive_and_store(request, who, db, system_id, name, idempotency_key)
    if not created:
        response.status_code = 200
    return TrajectoryOut.model_validate(row)


async def _receive_and_store(
    request: Request,
    who: Principal,
    db: Session,
    system_id: int | None,
    name: str | None,
    idempotency_key: str | None,
) -> tuple[Trajectory, bool]:
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype == "multipart/form-data":
        raw, multipart = await request.body(), True
        fname, ftype = name or "upload", ""
    elif ctype in ("application/json", "text/csv"):
        raw, multipart = await request.body(), False
        fname = name or ("upload.json" if ctype == "application/json" else "upload.csv")
        ftype = ctype
    else:
        raise Unprocessable(
            f"unsupported content type {ctype!r}",
            errors=[
                {"field": "content-type", "message": "use multipart/form-data, application/json or text/csv"}
            ],
        )
    settings = request.app.state.settings

    def store() -> tuple[Trajectory, bool]:
        data, upload_name, upload_type = raw, fname, ftype
        if multipart:
            parts = parse_multipart(raw, request.headers["content-type"])
            file = parts.get("file")
            if file is None or file.filename is None:
                raise Unprocessable(
                    "multipart upload needs the file in the field 'file'",
                    errors=[{"field": "file", "message": "missing"}],
                )
            data, upload_type = file.data, file.content_type
            field_name = parts["name"].data.decode("utf-8", "replace") if "name" in parts else ""
            service.check_name(field_name, "name")
            service.check_name(file.filename, "file")
            upload_name = name or field_name or file.filename or "upload"
        sid = system_id if system_id is not None else default_system_id(db)
        row, created = service.upload(
            db,
            data=data,
            name=upload_name,
            content_type=upload_type,
            system_id=sid,
            user_id=who.user.id,
            idempotency_key=idempotency_key,
            max_samples=settings.max_samples,
            release_connection=True,
            processes=request.app.state.uploads,
        )
        db.commit()
        return row, created

    return await anyio.to_thread.run_sync(store, limiter=_UPLOADS)


TRAJECTORY_SORT = {
    c: getattr(Trajectory, c) for c in ("id", "name", "n_samples", "n_joints", "duration_s", "created_at")
}


@router.get("", response_model=Page[TrajectoryOut])
def list_trajectories(
    db: DbDep,
    _: Reader,
    limit: LimitQ = 50,
    offset: OffsetQ = 0,
    name: str | None = None,
    sha256: str | None = None,
    created_after: UtcDateTime | None = None,
    created_before: UtcDateTime | None = None,
    q: SearchQ = None,
    sort: Annotated[str | None, Query(max_length=40, description="column, '-column' descending")] = None,
) -> Page[TrajectoryOut]:
    """Newest first; ``q`` a part of the name in any case (``name``: exact case); ``sort`` one
    of TRAJECTORY_SORT."""
    terms = sort_by(db, sort, TRAJECTORY_SORT, Trajectory.id) or [Trajectory.id.desc()]
    search = q
    q = select(Trajectory)
    if search:
        q = q.where(Trajectory.name.icontains(search, autoescape=True))
    if name:
        q = q.where(Trajectory.name.contains(name, autoescape=True))
    if sha256:
        q = q.where(Trajectory.sha256 == sha256.lower())
    if created_after:
        q = q.where(Trajectory.created_at >= created_after)
    if created_before:
        q = q.where(Trajectory.created_at < created_before)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = db.scalars(q.order_by(*terms).limit(limit).offset(offset))
    return Page(
        items=[TrajectoryOut.model_validate(r) for r in rows], total=total, limit=limit, offset=offset
    )


@router.get("/{trajectory_id}", response_model=TrajectoryOut)
def get_trajectory(trajectory_id: Id, db: DbDep, _: Reader) -> TrajectoryOut:
    return TrajectoryOut.model_validate(service.get(db, trajectory_id))


@router.get(
    "/{trajectory_id}/original",
    response_class=Response,
    responses={200: {"content": {"application/octet-stream": {}}}},
)
def download_original(trajectory_id: Id, db: DbDep, _: Reader) -> Response:
    """The uploaded bytes, unchanged (check them against ``sha256``), as an attachment under
    the trajectory's name (RFC 6266: an ASCII ``filename``, the exact name in ``filename*``)."""
    row = service.get(db, trajectory_id)
    return Response(
        blobs.get(db, row.original_key),
        media_type=row.content_type or "application/octet-stream",
        headers={"Content-Disposition": content_disposition(row.name)},
    )
