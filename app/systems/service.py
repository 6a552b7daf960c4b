"""Systems as immutable revisions under a stable id."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from tipover.app import audit, revisions
from tipover.app.common import Page, PageParams, fetch, json_sha256, paginate
from tipover.app.errors import NotFound
from tipover.app.models import System, SystemRevision
from tipover.app.systems.schemas import RevisionOut, SystemIn, SystemOut, SystemRevisionOut
from tipover.core.model.system import load_system


def latest_revision(db: Session, system_id: int) -> SystemRevision:
    return revisions.latest(db, SystemRevision.system_id, system_id, f"no system {system_id}")


def revision(db: Session, system_id: int, number: int) -> SystemRevision:
    return revisions.numbered(
        db, SystemRevision.system_id, system_id, number, f"system {system_id} has no revision {number}"
    )


def revision_by_id(db: Session, revision_id: int) -> SystemRevision:
    return fetch(db, SystemRevision, revision_id, "system revision")


def default_system_id(db: Session) -> int:
    sid = db.scalar(select(func.min(System.id)))
    if sid is None:
        raise NotFound("no system is stored yet: POST /api/v1/systems first")
    return sid


def create(db: Session, body: SystemIn, user_id: int | None, package_key: str | None = None) -> System:
    system = load_system(body.document)  # validates; InputError -> 422
    row = audit.added(db, System(name=system.name), user_id, "create", "system", name=system.name)
    add_revision(db, row, body, user_id, package_key)
    return row


def add_revision(
    db: Session, row: System, body: SystemIn, user_id: int | None, package_key: str | None = None
) -> SystemRevision:
    row.name = load_system(body.document).name
    rev = SystemRevision(
        system_id=row.id,
        revision=revisions.next_number(db, SystemRevision.system_id, row.id),
        document=body.document,
        sha256=json_sha256(body.document),
        warn_alpha_hat=body.warn_alpha_hat,
        warn_margin_mm=body.warn_margin_mm,
        comment=body.comment,
        package_key=package_key,
        created_by=user_id,
    )
    return revisions.store(db, rev, "system", row.id, user_id)


def get(db: Session, system_id: int) -> System:
    return fetch(db, System, system_id, "system")


def page(db: Session, paging: PageParams) -> Page[SystemOut]:
    return paginate(db, select(System), [System.id], paging, lambda row: out(db, row))


def out(db: Session, row: System) -> SystemOut:
    revs = revisions.all_of(db, SystemRevision.system_id, row.id)
    return SystemOut(
        id=row.id,
        name=row.name,
        created_at=row.created_at,
        latest=SystemRevisionOut.model_validate(revs[-1]),
        revisions=[RevisionOut.model_validate(r) for r in revs],
    )
