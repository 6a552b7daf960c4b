"""Systems as immutable revisions under a stable id."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from tipover.app import audit
from tipover.app.common import fetch, json_sha256
from tipover.app.errors import NotFound
from tipover.app.models import System, SystemRevision
from tipover.app.systems.schemas import RevisionOut, SystemIn, SystemOut, SystemRevisionOut
from tipover.core.model.system import load_system


def latest_revision(db: Session, system_id: int) -> SystemRevision:
    rev = db.scalar(
        select(SystemRevision)
        .where(SystemRevision.system_id == system_id)
        .order_by(SystemRevision.revision.desc())
        .limit(1)
    )
    if rev is None:
        raise NotFound(f"no system {system_id}")
    return rev


def default_system_id(db: Session) -> int:
    sid = db.scalar(select(func.min(System.id)))
    if sid is None:
        raise NotFound("no system is stored yet: POST /api/v1/systems first")
    return sid


def create(db: Session, body: SystemIn, user_id: int | None) -> System:
    system = load_system(body.document)  # validates; InputError -> 422
    row = System(name=system.name)
    db.add(row)
    db.flush()
    add_revision(db, row, body, user_id)
    audit.record(db, user_id, "create", "system", row.id, name=row.name)
    return row


def add_revision(db: Session, row: System, body: SystemIn, user_id: int | None) -> SystemRevision:
    system = load_system(body.document)
    n = db.scalar(select(func.max(SystemRevision.revision)).where(SystemRevision.system_id == row.id)) or 0
    rev = SystemRevision(
        system_id=row.id,
        revision=n + 1,
        document=body.document,
        sha256=json_sha256(body.document),
        warn_alpha_hat=body.warn_alpha_hat,
        warn_margin_mm=body.warn_margin_mm,
        comment=body.comment,
        created_by=user_id,
    )
    row.name = system.name
    db.add(rev)
    db.flush()
    if n:
        audit.record(db, user_id, "revise", "system", row.id, revision=rev.revision)
    return rev


def get(db: Session, system_id: int) -> System:
    return fetch(db, System, system_id, "system")


def out(db: Session, row: System) -> SystemOut:
    revs = list(
        db.scalars(
            select(SystemRevision).where(SystemRevision.system_id == row.id).order_by(SystemRevision.revision)
        )
    )
    return SystemOut(
        id=row.id,
        name=row.name,
        created_at=row.created_at,
        latest=SystemRevisionOut.model_validate(revs[-1]),
        revisions=[RevisionOut.model_validate(r) for r in revs],
    )
