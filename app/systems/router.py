from __future__ import annotations

from tipover.app.common import Id, Page, Revision
from tipover.app.deps import DB, Admin, Paging, Reader
from tipover.app.gate import api_router
from tipover.app.systems import service
from tipover.app.systems.schemas import SystemIn, SystemOut, SystemRevisionOut

router = api_router(prefix="/systems", tags=["systems"])


@router.get("", response_model=Page[SystemOut])
def list_systems(db: DB, _: Reader, page: Paging) -> Page[SystemOut]:
    return service.page(db, page)


@router.post("", response_model=SystemOut, status_code=201)
def create_system(body: SystemIn, db: DB, who: Admin) -> SystemOut:
    row = service.create(db, body, who.user.id)
    db.commit()
    return service.out(db, row)


@router.get("/{system_id}", response_model=SystemOut)
def get_system(system_id: Id, db: DB, _: Reader) -> SystemOut:
    return service.out(db, service.get(db, system_id))


@router.post("/{system_id}/revisions", response_model=SystemOut, status_code=201)
def revise_system(system_id: Id, body: SystemIn, db: DB, who: Admin) -> SystemOut:
    row = service.get(db, system_id)
    service.add_revision(db, row, body, who.user.id)
    db.commit()
    return service.out(db, row)


@router.get("/{system_id}/revisions/{revision}", response_model=SystemRevisionOut)
def get_system_revision(system_id: Id, revision: Revision, db: DB, _: Reader) -> SystemRevisionOut:
    return SystemRevisionOut.model_validate(service.revision(db, system_id, revision))


revisions_router = api_router(prefix="/system-revisions", tags=["systems"])


@revisions_router.get("/{revision_id}", response_model=SystemRevisionOut)
def get_system_revision_by_id(revision_id: Id, db: DB, _: Reader) -> SystemRevisionOut:
    """A revision by its own id (what an analysis's ``system_revision_id`` points at)."""
    return SystemRevisionOut.model_validate(service.revision_by_id(db, revision_id))
