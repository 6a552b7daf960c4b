"""Submitting analyses (pinned to exact revisions), handing them to the worker, reviews."""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Any

import pyarrow as pa
from sqlalchemy import case, select
from sqlalchemy.orm import Session

from tipover.app import audit, blobs
from tipover.app.analyses.compute import system_of
from tipover.app.analyses.schemas import AnalysisOut, AnalysisQuery
from tipover.app.common import Page, PageParams, created_between, fetch, matching, paginate, sort_by
from tipover.app.errors import Conflict, Unprocessable
from tipover.app.models import (
    Analysis,
    AnalysisResult,
    ParameterSet,
    ParameterSetRevision,
    Review,
    SystemRevision,
    Trajectory,
)
from tipover.app.parameter_sets import service as parameter_sets
from tipover.app.storage import timeline_from_parquet
from tipover.app.systems import service as systems
from tipover.app.trajectories import service as trajectories

log = logging.getLogger("tipover")


def current_revisions(
    db: Session, trajectory_id: int, system_id: int | None, parameter_set_id: int | None
) -> tuple[Trajectory, SystemRevision, ParameterSetRevision]:
    """The trajectory and the current system and parameter-set revisions a new analysis (or an
    advice) uses: the parameter set's system, else the given or default system and its default
    parameter set.  404 for an unknown id, 409 when the records do not fit together."""
    traj = trajectories.get(db, trajectory_id)
    if parameter_set_id is not None:
        ps = parameter_sets.get(db, parameter_set_id)
        if system_id is not None and ps.system_id != system_id:
            raise Conflict(f"parameter set {ps.id} is for system {ps.system_id}, not {system_id}")
        system_id = ps.system_id
    else:
        system_id = system_id if system_id is not None else systems.default_system_id(db)
        ps = parameter_sets.default_for_system(db, system_id)
    sysrev = systems.latest_revision(db, system_id)
    n = system_of(sysrev).n_joints
    if traj.n_joints != n:
        raise Conflict(f"trajectory {traj.id} has {traj.n_joints} joints, system {system_id} has {n}")
    return traj, sysrev, parameter_sets.latest_revision(db, ps.id)


def submit(
    db: Session,
    user_id: int | None,
    trajectory_id: int,
    system_id: int | None,
    parameter_set_id: int | None,
    options: dict[str, Any],
) -> Analysis:
    """A queued analysis row pinned to the current revisions (not committed here)."""
    traj, sysrev, prev = current_revisions(db, trajectory_id, system_id, parameter_set_id)
    row = Analysis(
        trajectory_id=traj.id,
        system_revision_id=sysrev.id,
        parameter_set_revision_id=prev.id,
        options=options,
        created_by=user_id,
    )
    return audit.added(db, row, user_id, "submit", "analysis", trajectory_id=traj.id)


def reanalyze(db: Session, user_id: int | None, ps: ParameterSet, trajectory_ids: Iterable[int]) -> list[int]:
    """The ids of new analyses of each trajectory (once) with the parameter set's newest
    revision, after a new one (not committed here)."""
    return [submit(db, user_id, tid, ps.system_id, ps.id, {}).id for tid in dict.fromkeys(trajectory_ids)]


def dispatch(state: Any, analysis_ids: list[int]) -> None:
    """After commit: hand ids to the queue (Celery); embedded workers poll the table instead.
    A failed send is harmless: the row is queued and the re-delivery loop sends it again."""
    if state.settings.worker != "celery" or not analysis_ids:
        return
    from tipover.app.worker.celery_app import enqueue

    for aid in analysis_ids:
        try:
            enqueue(aid)
        except Exception as exc:  # broker down: the row stays queued, redelivery retries it
            log.warning("could not send analysis %s to the broker: %s", aid, exc)


def get(db: Session, analysis_id: int) -> Analysis:
    return fetch(db, Analysis, analysis_id, "analysis")


SORTABLE = {
    "id": Analysis.id,
    "created_at": Analysis.created_at,
    "trajectory_name": Trajectory.name,
    "status": Analysis.status,
    "verdict": Analysis.verdict,
    "min_alpha_hat": Analysis.min_alpha_hat,
    "min_margin_mm": Analysis.min_margin_mm,
    "review_state": Analysis.review_state,
}
"""The list's ``sort`` fields and their columns."""


def page(db: Session, paging: PageParams, where: AnalysisQuery) -> Page[AnalysisOut]:
    """The analyses ``where`` selects (``q``: a part of the trajectory's name), in the order of
    its ``sort`` (one of :data:`SORTABLE`), else newest first, or (``flagged_first``) failed
    first (someone must act on the reason), then the operators' queue, then flagged."""
    terms = sort_by(db, where.sort, SORTABLE, Analysis.id)
    query = matching(
        select(Analysis),
        (Analysis.status, where.status),
        (Analysis.verdict, where.verdict),
        (Analysis.review_state, where.review_state),
        (Analysis.flagged, where.flagged),
        (Analysis.trajectory_id, where.trajectory_id),
    )
    if where.q:
        named = select(Trajectory.id).where(Trajectory.name.icontains(where.q, autoescape=True))
        query = query.where(Analysis.trajectory_id.in_(named))
    if where.system_id is not None:
        of_system = select(SystemRevision.id).where(SystemRevision.system_id == where.system_id)
        query = query.where(Analysis.system_revision_id.in_(of_system))
    query = created_between(query, Analysis.created_at, where.created_after, where.created_before)
    if terms is not None:
        if where.sort and where.sort.lstrip("-") == "trajectory_name":
            query = query.join(Trajectory, Trajectory.id == Analysis.trajectory_id)
    elif where.order == "flagged_first":
        failed = case((Analysis.status == "failed", 0), else_=1)
        pending = case((Analysis.review_state == "pending", 0), else_=1)
        terms = [failed, pending, Analysis.flagged.desc(), Analysis.id.desc()]
    else:
        terms = [Analysis.id.desc()]
    return paginate(db, query, terms, paging, AnalysisOut.model_validate)


def timeline_blob(db: Session, analysis_id: int) -> bytes:
    """The stored Parquet timeline of a done analysis; 409 before it is done."""
    row = get(db, analysis_id)
    res = db.get(AnalysisResult, analysis_id)
    if row.status != "done" or res is None:
        raise Conflict(f"analysis {analysis_id} is {row.status}: no timeline yet")
    return blobs.get(db, res.timeline_key)


def timeline_table(db: Session, analysis_id: int) -> pa.Table:
    """The decoded timeline of a done analysis (:func:`timeline_blob`)."""
    return timeline_from_parquet(timeline_blob(db, analysis_id))


def done(db: Session, analysis_id: int, missing: str) -> Analysis:
    """The analysis, when it is done; 409 ``analysis <id> is <status>: <missing>`` else."""
    row = get(db, analysis_id)
    if row.status != "done":
        raise Conflict(f"analysis {analysis_id} is {row.status}: {missing}")
    return row


def reviews(db: Session, analysis_id: int) -> list[Review]:
    """The decisions on an analysis, oldest first (404 for an unknown analysis)."""
    get(db, analysis_id)
    return list(db.scalars(select(Review).where(Review.analysis_id == analysis_id).order_by(Review.id)))


def review(db: Session, analysis: Analysis, user_id: int, decision: str, comment: str) -> Review:
    """Record an operator's decision on a finished analysis.  Approving a flagged one (it tips,
    or comes below the warning threshold) needs a comment saying why it may run anyway: 422
    naming ``body.comment`` otherwise (the dashboard also asks for a confirmation)."""
    if analysis.status != "done":
        raise Conflict(f"analysis {analysis.id} is {analysis.status}; only finished analyses are reviewed")
    if decision == "approved" and analysis.flagged and not comment.strip():
        why = "tips over" if analysis.verdict == "unstable" else "is below the warning threshold"
        raise Unprocessable(
            f"analysis {analysis.id} is flagged (the motion {why}): approving it needs a comment "
            "saying why it may run",
            errors=[{"field": "body.comment", "message": "required to approve a flagged analysis"}],
        )
    analysis.review_state = decision
    rev = Review(analysis_id=analysis.id, user_id=user_id, decision=decision, comment=comment)
    return audit.added(db, rev, user_id, "review", "analysis", analysis.id, decision=decision)
