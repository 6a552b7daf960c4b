"""Submitting analyses (pinned to exact revisions), handing them to the worker, reviews."""

from __future__ import annotations

import logging
from typing import Any

from sqlalchemy.orm import Session

from tipover.app import audit
from tipover.app.common import fetch
from tipover.app.errors import Conflict, Unprocessable
from tipover.app.models import Analysis, ParameterSetRevision, Review, SystemRevision, Trajectory
from tipover.app.parameter_sets import service as parameter_sets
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
    n = len(sysrev.document["arm"]["dh"])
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
    db.add(row)
    db.flush()
    audit.record(db, user_id, "submit", "analysis", row.id, trajectory_id=traj.id)
    return row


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
    rev = Review(analysis_id=analysis.id, user_id=user_id, decision=decision, comment=comment)
    db.add(rev)
    analysis.review_state = decision
    db.flush()
    audit.record(db, user_id, "review", "analysis", analysis.id, decision=decision)
    return rev
