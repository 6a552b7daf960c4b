"""Identification runs: the target parameter set, the job for the worker process, and the one
transaction that stores the run with its new parameter-set revision, re-analyses and audit."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from tipover.app import audit
from tipover.app.analyses import service as analyses
from tipover.app.common import Page, PageParams, fetch, matching, paginate
from tipover.app.identifications.form import IdentificationForm
from tipover.app.identifications.models import Identification
from tipover.app.identifications.schemas import IdentificationDetail, IdentificationOut
from tipover.app.models import ParameterSetRevision
from tipover.app.parameter_sets import service as parameter_sets
from tipover.app.systems import service as systems


@dataclass(frozen=True)
class Target:
    """What an identification is for: the parameter set it revises, the revision it starts from
    (the prior: known kappa for ``ext``, "before" for ``full``) and the system revision."""

    parameter_set_id: int
    prior_revision_id: int
    prior_document: dict[str, Any]
    prior_source: str
    system_revision_id: int
    system_document: dict[str, Any]


def target(db: Session, parameter_set_id: int | None) -> Target:
    """The given parameter set, or the default system's default set (404 when there is none).
    Ends the read transaction: no connection is held while the identification runs."""
    if parameter_set_id is None:
        ps = parameter_sets.default_for_system(db, systems.default_system_id(db))
    else:
        ps = parameter_sets.get(db, parameter_set_id)
    prior = parameter_sets.latest_revision(db, ps.id)
    sysrev = systems.latest_revision(db, ps.system_id)
    out = Target(
        ps.id,
        prior.id,
        prior.document,
        f"parameter set {ps.id} revision {prior.revision}",
        sysrev.id,
        sysrev.document,
    )
    db.rollback()
    return out


def job(t: Target, form: IdentificationForm) -> dict[str, Any]:
    """The worker process's input (:func:`app.identifications.compute.run_job`)."""
    return {
        "system": t.system_document,
        "prior": t.prior_document,
        "prior_source": t.prior_source,
        "offset": (form.offset.name, form.offset.data),
        "logs": [(u.name, u.data) for u in form.logs],
        "options": form.options(),
    }


def summary(report: dict[str, Any]) -> dict[str, Any]:
    """What a list shows: model, condition number, chi^2/dof, warnings, RMSE after (identification log)."""
    return {
        "model": report["model"],
        "condition_number": report["condition_number"],
        "chi2_dof": report["chi2_dof"],
        "warnings": report["warnings"],
        "rmse_after": report["logs"][0]["rmse"]["after"],
    }


def store(
    db: Session, t: Target, form: IdentificationForm, result: dict[str, Any], user_id: int
) -> Identification:
    """In one transaction: the new revision (document = the engine's parameter document), the
    queued re-analyses, the run and the audit entry.  Committed here."""
    ps = parameter_sets.get(db, t.parameter_set_id)
    comment = form.comment or (
        f"identified ({result['report']['model']} model) from {form.logs[0].name}, offset {form.offset.name}"
    )
    rev = parameter_sets.add_revision(db, ps, result["document"], comment, user_id)
    queued = analyses.reanalyze(db, user_id, ps, form.reanalyze_trajectory_ids)
    row = Identification(
        parameter_set_id=ps.id,
        parameter_set_revision_id=rev.id,
        prior_revision_id=t.prior_revision_id,
        system_revision_id=t.system_revision_id,
        options=form.options(),
        logs=result["logs"],
        analysis_ids=queued,
        compute_s=result["compute_s"],
        summary=summary(result["report"]),
        report_json=result["report"],
        report_html=result["html"],
        created_by=user_id,
    )
    audit.added(
        db,
        row,
        user_id,
        "identify",
        "identification",
        parameter_set_id=ps.id,
        revision=rev.revision,
        logs=[{"name": lg["name"], "sha256": lg["sha256"]} for lg in result["logs"]],
        reanalysis_ids=queued,
    )
    db.commit()
    return row


def get(db: Session, identification_id: int) -> Identification:
    return fetch(db, Identification, identification_id, "identification")


def page(db: Session, paging: PageParams, parameter_set_id: int | None) -> Page[IdentificationOut]:
    """The runs (of one parameter set, if given), newest first, with their revision numbers."""
    query = select(Identification, ParameterSetRevision.revision).join(
        ParameterSetRevision, ParameterSetRevision.id == Identification.parameter_set_revision_id
    )
    query = matching(query, (Identification.parameter_set_id, parameter_set_id))
    return paginate(db, query, [Identification.id.desc()], paging, lambda row: out(*row))


def revision_numbers(db: Session, revision_ids: list[int]) -> dict[int, int]:
    rows = db.execute(
        select(ParameterSetRevision.id, ParameterSetRevision.revision).where(
            ParameterSetRevision.id.in_(revision_ids)
        )
    )
    return {rid: n for rid, n in rows}


def out(row: Identification, revision: int) -> IdentificationOut:
    return IdentificationOut(
        id=row.id,
        parameter_set_id=row.parameter_set_id,
        parameter_set_revision_id=row.parameter_set_revision_id,
        revision=revision,
        prior_revision_id=row.prior_revision_id,
        system_revision_id=row.system_revision_id,
        options=row.options,
        logs=row.logs,
        analysis_ids=row.analysis_ids,
        compute_s=row.compute_s,
        summary=row.summary,
        created_by=row.created_by,
        created_at=row.created_at,
    )


def detail(db: Session, row: Identification) -> IdentificationDetail:
    base = out(row, revision_numbers(db, [row.parameter_set_revision_id])[row.parameter_set_revision_id])
    return IdentificationDetail(**base.model_dump(), report=row.report_json)
