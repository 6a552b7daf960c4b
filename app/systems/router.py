from __future__ import annotations

from sqlalchemy import func, select

from tipover.app.common import Id, LimitQ, OffsetQ, Page, Revision, fetch
from tipover.app.errors import NotFound
from tipover.app.gate import api_router
from tipover.app.models import System, SystemRevision
from tipover.app.security import Admin, DbDep, Reader
from tipover.app.systems import service
from tipover.app.systems.schemas import SystemIn, SystemOut, SystemRevisionOut

router = api_router(prefix="/systems", tags=["systems"])


@router.get("", response_model=Page[SystemOut])
def list_systems(db: DbDep, _: Reader, limit: LimitQ = 50, offset: OffsetQ = 0) -> Page[SystemOut]:
    rows = db.scalars(select(System).order_by(System.id).limit(limit).offset(offset))
    total = db.scalar(select(func.count(System.id))) or 0
    return Page(items=[service.out(db, r) for r in rows], total=total, limit=limit, offset=offset)


@router.post("", response_model=SystemOut, status_code=201)
def create_system(body: SystemIn, db: DbDep, who: Admin) -> SystemOut:
    row = service.create(db, body, who.user.id)
    db.commit()
    return service.out(db, row)


@router.get("/{system_id}", response_model=SystemOut)
def get_system(system_id: Id, db: DbDep, _: Reader) -> SystemOut:
    return service.out(db, service.get(db, system_id))


@router.post("/{system_id}/revisions", response_model=SystemOut, status_code=201)
def revise_system(system_id: Id, body: SystemIn, db: DbDep, who: Admin) -> SystemOut:
    row = service.get(db, system_id)
    service.add_revision(db, row, body, who.user.id)
    db.commit()
    return service.out(db, row)


@router.get("/{system_id}/revisions/{revision}", response_model=SystemRevisionOut)
def get_system_revision(system_id: Id, revision: Revision, db: DbDep, _: Reader) -> SystemRevisionOut:
    rev = db.scalar(
        select(SystemRevision).where(
            SystemRevision.system_id == system_id, SystemRevision.revision == revision
        )
    )
    if rev is None:
        raise NotFound(f"system {system_id} has no revision {revision}")
    return SystemRevisionOut.model_validate(rev)


revisions_router = api_router(prefix="/system-revisions", tags=["systems"])


@revisions_router.get("/{revision_id}", response_model=SystemRevisionOut)
def get_system_revision_by_id(revision_id: Id, db: DbDep, _: Reader) -> SystemRevisionOut:
    """A revision by its own id (what an analysis's ``system_revision_id`` points at)."""
    return SystemRevisionOut.model_validate(fetch(db, SystemRevision, revision_id, "system revision"))
