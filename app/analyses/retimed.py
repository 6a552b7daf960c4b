"""The motion retimed to the advisor's safe speed (``GET /api/v1/analyses/{id}/retimed.csv``).

A flagged analysis stores the advisor's answer in ``summary["advice"]``
(:func:`app.analyses.compute.advice`); its ``retimed.time_scale`` s plays the same path s times
slower (SPEC §2 time scaling: t' = t0 + s (t - t0), qd' = qd/s, qdd' = qdd/s^2; a platform
path and the trajectory's own payload schedule retimed alike, :func:`core.advisor.speed.retime`).
The file is :func:`core.motion.writers.write_trajectory`'s CSV, which uploads back as a trajectory.
Payloads given in the analysis's ``options`` are not in the file: give them again, with their
times multiplied by s about t0.
"""

from __future__ import annotations

import tempfile
from pathlib import Path, PurePath

from sqlalchemy.orm import Session

from tipover.app import blobs
from tipover.app.analyses import service
from tipover.app.analyses.compute import system_of
from tipover.app.errors import Conflict
from tipover.app.models import SystemRevision, Trajectory
from tipover.app.storage import trajectory_from_npz


def retimed_csv(arrays: bytes, sysrev: SystemRevision, name: str, scale: float) -> bytes:
    """The stored trajectory (npz ``arrays``) played ``scale`` times slower, as CSV bytes
    (``t, q1..qn, qd1..qdn, qdd1..qddn`` in s, rad, rad/s, rad/s^2, plus platform and payload
    columns)."""
    from tipover.core.advisor.speed import retime
    from tipover.core.motion.writers import write_trajectory

    system = system_of(sysrev)
    traj = trajectory_from_npz(arrays, system.joint_names, name)
    with tempfile.TemporaryDirectory(prefix="tipover-retimed-") as tmp:
        path = Path(tmp) / "retimed.csv"
        write_trajectory(path, retime(traj, scale))
        return path.read_bytes()


def retimed_source(db: Session, analysis_id: int) -> tuple[bytes, SystemRevision, str, float]:
    """The stored arrays, system revision (detached) and name of the analysed trajectory, and
    the advisor's slowest safe time scale; 409 when the analysis is not done, not flagged,
    already safe at its own speed, or no speed makes it safe.  Ends the read transaction."""
    row = service.done(db, analysis_id, "no advice yet")
    adv = (row.summary or {}).get("advice")
    if adv is None:
        raise Conflict(f"analysis {analysis_id} is not flagged: it has no advice to retime by")
    retimed = adv.get("retimed")
    if retimed is None:
        why = adv.get("error") or (
            "no speed makes it safe"
            if (adv.get("speed") or {}).get("min_time_scale") is None
            else "it needs no slower timing"
        )
        raise Conflict(f"analysis {analysis_id} has no retimed trajectory: {why}")
    traj = db.get(Trajectory, row.trajectory_id)
    sysrev = db.get(SystemRevision, row.system_revision_id)
    assert traj is not None and sysrev is not None  # rows are never deleted
    arrays, name = blobs.get(db, traj.arrays_key), traj.name
    db.expunge(sysrev)
    db.rollback()  # no connection held while the file is written
    return arrays, sysrev, name, float(retimed["time_scale"])


def retimed_filename(name: str, scale: float) -> str:
    """``<stem>_retimed_x<scale>.csv`` of the trajectory named ``name``."""
    stem = PurePath(name).stem or "trajectory"
    return f"{stem}_retimed_x{scale:.4g}.csv"
