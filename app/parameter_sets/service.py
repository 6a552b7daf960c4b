"""Parameter sets as immutable revisions, validated against their system's latest revision."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from tipover.app import audit
from tipover.app.common import fetch, json_sha256
from tipover.app.errors import NotFound
from tipover.app.models import ParameterSet, ParameterSetRevision
from tipover.app.parameter_sets.schemas import ParameterRevisionOut, ParameterSetOut
from tipover.app.systems.schemas import RevisionOut
from tipover.app.systems.service import get as get_system
from tipover.app.systems.service import latest_revision as latest_system_revision
from tipover.core.model.system import load_system
from tipover.core.parameters.parameter_set import parameters_from_dict


def _validate(db: Session, system_id: int, document: dict[str, Any]):  # type: ignore[no-untyped-def]
    system = load_system(latest_system_revision(db, system_id).document)
    return parameters_from_dict(document, system, source="document")


def create(
    db: Session,
    system_id: int,
    name: str | None,
    document: dict[str, Any],
    comment: str | None,
    user_id: int | None,
) -> ParameterSet:
    get_system(db, system_id)
    ps = _validate(db, system_id, document)
    row = ParameterSet(name=name or ps.name, system_id=system_id)
    db.add(row)
    db.flush()
    add_revision(db, row, document, comment, user_id)
    audit.record(db, user_id, "create", "parameter_set", row.id, name=row.name)
    return row


def add_revision(
    db: Session, row: ParameterSet, document: dict[str, Any], comment: str | None, user_id: int | None
) -> ParameterSetRevision:
    ps = _validate(db, row.system_id, document)
    n = (
        db.scalar(
            select(func.max(ParameterSetRevision.revision)).where(
                ParameterSetRevision.parameter_set_id == row.id
            )
        )
        or 0
    )
    rev = ParameterSetRevision(
        parameter_set_id=row.id,
        revision=n + 1,
        document=document,
        sha256=json_sha256(document),
        form=ps.form,
        label=ps.label,
        warnings=list(ps.warnings),
        comment=comment,
        created_by=user_id,
    )
    db.add(rev)
    db.flush()
    if n:
        audit.record(db, user_id, "revise", "parameter_set", row.id, revision=rev.revision)
    return rev


def get(db: Session, parameter_set_id: int) -> ParameterSet:
    return fetch(db, ParameterSet, parameter_set_id, "parameter set")


def latest_revision(db: Session, parameter_set_id: int) -> ParameterSetRevision:
    rev = db.scalar(
        select(ParameterSetRevision)
        .where(ParameterSetRevision.parameter_set_id == parameter_set_id)
        .order_by(ParameterSetRevision.revision.desc())
        .limit(1)
    )
    if rev is None:
        raise NotFound(f"no parameter set {parameter_set_id}")
    return rev


def default_for_system(db: Session, system_id: int) -> ParameterSet:
    row = db.scalar(
        select(ParameterSet)
        .where(ParameterSet.system_id == system_id)
        .order_by(ParameterSet.id.desc())
        .limit(1)
    )
    if row is None:
        raise NotFound(f"system {system_id} has no parameter set: POST /api/v1/parameter-sets first")
    return row


def out(db: Session, row: ParameterSet, reanalysis_ids: list[int] | None = None) -> ParameterSetOut:
    revs = list(
        db.scalars(
            select(ParameterSetRevision)
            .where(ParameterSetRevision.parameter_set_id == row.id)
            .order_by(ParameterSetRevision.revision)
        )
    )
    return ParameterSetOut(
        id=row.id,
        name=row.name,
        system_id=row.system_id,
        created_at=row.created_at,
        latest=ParameterRevisionOut.model_validate(revs[-1]),
        revisions=[RevisionOut.model_validate(r) for r in revs],
        reanalysis_ids=reanalysis_ids or [],
    )
