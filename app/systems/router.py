from __future__ import annotations

import anyio
from fastapi import Request

from tipover.app.common import Id, Page, Revision
from tipover.app.deps import DB, Admin, Paging, Reader
from tipover.app.gate import api_router, multipart_body
from tipover.app.systems import imported, service
from tipover.app.systems.package_form import PACKAGE_FIELDS, package_form
from tipover.app.systems.schemas import SystemIn, SystemOut, SystemRevisionOut

router = api_router(prefix="/systems", tags=["systems"])

PACKAGE_BODY = multipart_body(PACKAGE_FIELDS, required=["file", "contacts"])
_PACKAGES = anyio.CapacityLimiter(2)  # unpacking and importing a package: seconds of CPU each


@router.get("", response_model=Page[SystemOut])
def list_systems(db: DB, _: Reader, page: Paging) -> Page[SystemOut]:
    return service.page(db, page)


@router.post("", response_model=SystemOut, status_code=201)
def create_system(body: SystemIn, db: DB, who: Admin) -> SystemOut:
    row = imported.create(db, body, who.user.id)
    db.commit()
    return service.out(db, row)


@router.post("/package", response_model=SystemOut, status_code=201, openapi_extra=PACKAGE_BODY)
async def create_system_from_package(request: Request, db: DB, who: Admin) -> SystemOut:
    """A system from a robot description package (multipart: ``file`` a .zip or .tar.gz with
    the URDF and its meshes, ``contacts`` and the other ``tipover system from-urdf`` options);
    the package is stored once and its meshes show in the 3D scene."""
    raw = await request.body()

    def store() -> SystemOut:
        form = package_form(raw, request.headers.get("content-type", ""))
        row = imported.create_from_package(db, form, who.user.id)
        db.commit()
        return service.out(db, row)

    return await anyio.to_thread.run_sync(store, limiter=_PACKAGES)


@router.post(
    "/{system_id}/revisions/package", response_model=SystemOut, status_code=201, openapi_extra=PACKAGE_BODY
)
async def revise_system_from_package(system_id: Id, request: Request, db: DB, who: Admin) -> SystemOut:
    """A new revision of the system from a robot description package (fields as for creating)."""
    raw = await request.body()

    def store() -> SystemOut:
        row = service.get(db, system_id)
        form = package_form(raw, request.headers.get("content-type", ""))
        imported.revise_from_package(db, row, form, who.user.id)
        db.commit()
        return service.out(db, row)

    return await anyio.to_thread.run_sync(store, limiter=_PACKAGES)


@router.get("/{system_id}", response_model=SystemOut)
def get_system(system_id: Id, db: DB, _: Reader) -> SystemOut:
    return service.out(db, service.get(db, system_id))


@router.post("/{system_id}/revisions", response_model=SystemOut, status_code=201)
def revise_system(system_id: Id, body: SystemIn, db: DB, who: Admin) -> SystemOut:
    row = service.get(db, system_id)
    imported.revise(db, row, body, who.user.id)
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
