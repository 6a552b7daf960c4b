"""Parameter sets as immutable revisions, validated against their system's latest revision."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from tipover.app import audit, revisions
from tipover.app.common import Page, PageParams, fetch, json_sha256, matching, newest, paginate
from tipover.app.models import ParameterSet, ParameterSetRevision
from tipover.app.parameter_sets.schemas import ParameterRevisionOut, ParameterSetOut
from tipover.app.systems.schemas import RevisionOut
from tipover.app.systems.service import default_system_id
from tipover.app.systems.service import get as get_system
from tipover.app.systems.service import latest_revision as latest_system_revision
from tipover.core.model.system import load_system
from tipover.core.parameters.parameter_set import parameters_from_dict


def _validate(db: Session, system_id: int, document: dict[str, Any]):  # type: ignore[no-untyped-def]
    system = load_system(latest_system_revision(db, system_id).document)
    return parameters_from_dict(document, system, source="document")


def create(
    db: Session,
    system_id: int | None,
    name: str | None,
    document: dict[str, Any],
    comment: str | None,
    user_id: int | None,
) -> ParameterSet:
    """A new parameter set of ``system_id`` (default: the first system) with its first revision."""
    system_id = system_id if system_id is not None else default_system_id(db)
    get_system(db, system_id)
    ps = _validate(db, system_id, document)
    row = ParameterSet(name=name or ps.name, system_id=system_id)
    audit.added(db, row, user_id, "create", "parameter_set", name=row.name)
    add_revision(db, row, document, comment, user_id)
    return row


def add_revision(
    db: Session, row: ParameterSet, document: dict[str, Any], comment: str | None, user_id: int | None
) -> ParameterSetRevision:
    ps = _validate(db, row.system_id, document)
    rev = ParameterSetRevision(
        parameter_set_id=row.id,
        revision=revisions.next_number(db, ParameterSetRevision.parameter_set_id, row.id),
        document=document,
        sha256=json_sha256(document),
        form=ps.form,
        label=ps.label,
        warnings=list(ps.warnings),
        comment=comment,
        created_by=user_id,
    )
    return revisions.store(db, rev, "parameter_set", row.id, user_id)


def get(db: Session, parameter_set_id: int) -> ParameterSet:
    return fetch(db, ParameterSet, parameter_set_id, "parameter set")


def latest_revision(db: Session, parameter_set_id: int) -> ParameterSetRevision:
    return revisions.latest(
        db, ParameterSetRevision.parameter_set_id, parameter_set_id, f"no parameter set {parameter_set_id}"
    )


def revision(db: Session, parameter_set_id: int, number: int) -> ParameterSetRevision:
    missing = f"parameter set {parameter_set_id} has no revision {number}"
    return revisions.numbered(db, ParameterSetRevision.parameter_set_id, parameter_set_id, number, missing)


def revision_by_id(db: Session, revision_id: int) -> ParameterSetRevision:
    return fetch(db, ParameterSetRevision, revision_id, "parameter set revision")


def default_for_system(db: Session, system_id: int) -> ParameterSet:
    missing = f"system {system_id} has no parameter set: POST /api/v1/parameter-sets first"
    return newest(db, ParameterSet.system_id == system_id, ParameterSet.id, missing)


def page(db: Session, paging: PageParams, system_id: int | None) -> Page[ParameterSetOut]:
    query = matching(select(ParameterSet), (ParameterSet.system_id, system_id))
    return paginate(db, query, [ParameterSet.id], paging, lambda row: out(db, row))


def out(db: Session, row: ParameterSet, reanalysis_ids: list[int] | None = None) -> ParameterSetOut:
    revs = revisions.all_of(db, ParameterSetRevision.parameter_set_id, row.id)
    return ParameterSetOut(
        id=row.id,
        name=row.name,
        system_id=row.system_id,
        created_at=row.created_at,
        latest=ParameterRevisionOut.model_validate(revs[-1]),
        revisions=[RevisionOut.model_validate(r) for r in revs],
        reanalysis_ids=reanalysis_ids or [],
    )
