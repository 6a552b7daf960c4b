from __future__ import annotations

from fastapi import Request

from tipover.app.analyses import service as analyses
from tipover.app.common import Id, Page, Revision
from tipover.app.deps import DB, Admin, Paging, Reader
from tipover.app.gate import api_router
from tipover.app.parameter_sets import service
from tipover.app.parameter_sets.schemas import (
    ParameterRevisionIn,
    ParameterRevisionOut,
    ParameterSetIn,
    ParameterSetOut,
)

router = api_router(prefix="/parameter-sets", tags=["parameter sets"])


@router.get("", response_model=Page[ParameterSetOut])
def list_parameter_sets(
    db: DB, _: Reader, page: Paging, system_id: Id | None = None
) -> Page[ParameterSetOut]:
    return service.page(db, page, system_id)


@router.post("", response_model=ParameterSetOut, status_code=201)
def create_parameter_set(body: ParameterSetIn, db: DB, who: Admin) -> ParameterSetOut:
    row = service.create(db, body.system_id, body.name, body.document, body.comment, who.user.id)
    db.commit()
    return service.out(db, row)


@router.get("/{parameter_set_id}", response_model=ParameterSetOut)
def get_parameter_set(parameter_set_id: Id, db: DB, _: Reader) -> ParameterSetOut:
    return service.out(db, service.get(db, parameter_set_id))


@router.post("/{parameter_set_id}/revisions", response_model=ParameterSetOut, status_code=201)
def revise_parameter_set(
    parameter_set_id: Id, body: ParameterRevisionIn, request: Request, db: DB, who: Admin
) -> ParameterSetOut:
    row = service.get(db, parameter_set_id)
    service.add_revision(db, row, body.document, body.comment, who.user.id)
    queued = analyses.reanalyze(db, who.user.id, row, body.reanalyze_trajectory_ids)
    db.commit()
    analyses.dispatch(request.app.state, queued)
    return service.out(db, row, queued)


@router.get("/{parameter_set_id}/revisions/{revision}", response_model=ParameterRevisionOut)
def get_parameter_revision(
    parameter_set_id: Id, revision: Revision, db: DB, _: Reader
) -> ParameterRevisionOut:
    return ParameterRevisionOut.model_validate(service.revision(db, parameter_set_id, revision))


revisions_router = api_router(prefix="/parameter-set-revisions", tags=["parameter sets"])


@revisions_router.get("/{revision_id}", response_model=ParameterRevisionOut)
def get_parameter_revision_by_id(revision_id: Id, db: DB, _: Reader) -> ParameterRevisionOut:
    """A revision by its own id (what an analysis's ``parameter_set_revision_id`` points at)."""
    return ParameterRevisionOut.model_validate(service.revision_by_id(db, revision_id))
