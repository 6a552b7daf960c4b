from __future__ import annotations

from fastapi import Request
from sqlalchemy import func, select

from tipover.app.analyses import service as analyses
from tipover.app.common import Id, LimitQ, OffsetQ, Page, Revision, fetch
from tipover.app.errors import NotFound
from tipover.app.gate import api_router
from tipover.app.models import ParameterSet, ParameterSetRevision
from tipover.app.parameter_sets import service
from tipover.app.parameter_sets.schemas import (
    ParameterRevisionIn,
    ParameterRevisionOut,
    ParameterSetIn,
    ParameterSetOut,
)
from tipover.app.security import Admin, DbDep, Reader
from tipover.app.systems.service import default_system_id

router = api_router(prefix="/parameter-sets", tags=["parameter sets"])


@router.get("", response_model=Page[ParameterSetOut])
def list_parameter_sets(
    db: DbDep, _: Reader, system_id: Id | None = None, limit: LimitQ = 50, offset: OffsetQ = 0
) -> Page[ParameterSetOut]:
    q = select(ParameterSet)
    if system_id is not None:
        q = q.where(ParameterSet.system_id == system_id)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = db.scalars(q.order_by(ParameterSet.id).limit(limit).offset(offset))
    return Page(items=[service.out(db, r) for r in rows], total=total, limit=limit, offset=offset)


@router.post("", response_model=ParameterSetOut, status_code=201)
def create_parameter_set(body: ParameterSetIn, db: DbDep, who: Admin) -> ParameterSetOut:
    system_id = body.system_id if body.system_id is not None else default_system_id(db)
    row = service.create(db, system_id, body.name, body.document, body.comment, who.user.id)
    db.commit()
    return service.out(db, row)


@router.get("/{parameter_set_id}", response_model=ParameterSetOut)
def get_parameter_set(parameter_set_id: Id, db: DbDep, _: Reader) -> ParameterSetOut:
    return service.out(db, service.get(db, parameter_set_id))


@router.post("/{parameter_set_id}/revisions", response_model=ParameterSetOut, status_code=201)
def revise_parameter_set(
    parameter_set_id: Id, body: ParameterRevisionIn, request: Request, db: DbDep, who: Admin
) -> ParameterSetOut:
    row = service.get(db, parameter_set_id)
    service.add_revision(db, row, body.document, body.comment, who.user.id)
    queued = [
        analyses.submit(db, who.user.id, tid, row.system_id, row.id, {}).id
        for tid in dict.fromkeys(body.reanalyze_trajectory_ids)
    ]
    db.commit()
    analyses.dispatch(request.app.state, queued)
    return service.out(db, row, queued)


@router.get("/{parameter_set_id}/revisions/{revision}", response_model=ParameterRevisionOut)
def get_parameter_revision(
    parameter_set_id: Id, revision: Revision, db: DbDep, _: Reader
) -> ParameterRevisionOut:
    rev = db.scalar(
        select(ParameterSetRevision).where(
            ParameterSetRevision.parameter_set_id == parameter_set_id,
            ParameterSetRevision.revision == revision,
        )
    )
    if rev is None:
        raise NotFound(f"parameter set {parameter_set_id} has no revision {revision}")
    return ParameterRevisionOut.model_validate(rev)


revisions_router = api_router(prefix="/parameter-set-revisions", tags=["parameter sets"])


@revisions_router.get("/{revision_id}", response_model=ParameterRevisionOut)
def get_parameter_revision_by_id(revision_id: Id, db: DbDep, _: Reader) -> ParameterRevisionOut:
    """A revision by its own id (what an analysis's ``parameter_set_revision_id`` points at)."""
    rev = fetch(db, ParameterSetRevision, revision_id, "parameter set revision")
    return ParameterRevisionOut.model_validate(rev)
