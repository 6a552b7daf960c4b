"""Uploads: keep the bytes and their SHA-256, parse and validate with the engine, store arrays.

A platform path in the upload is checked against the upload system's drive here (the
non-holonomic constraint, eq. 2.46, within ``platform.drive.slip_tolerance``), so a path the
platform cannot drive is refused at once (422 naming the time and the slip), not at analysis.
"""

from __future__ import annotations

import hashlib

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app import audit, blobs
from app.errors import Conflict, NotFound, Unprocessable
from app.models import Trajectory
from app.storage import trajectory_to_npz
from app.systems.service import latest_revision
from core.platform_motion import platform_motion
from core.system import RobotSystem, load_system
from core.trajectory import Trajectory as EngineTrajectory
from core.trajectory import read_trajectory


def _fmt(name: str, content_type: str) -> str | None:
    if name.lower().endswith(".json") or "json" in content_type:
        return "json"
    if name.lower().endswith(".csv") or "csv" in content_type:
        return "csv"
    return None


def find_idempotent(db: Session, user_id: int, key: str, sha: str) -> Trajectory | None:
    row = db.scalar(
        select(Trajectory).where(Trajectory.created_by == user_id, Trajectory.idempotency_key == key)
    )
    if row is not None and row.sha256 != sha:
        raise Conflict(f"Idempotency-Key {key!r} was used for a different upload (trajectory {row.id})")
    return row


def check_platform(system: RobotSystem, traj: EngineTrajectory) -> None:
    """Raise the engine's InputError (422) when the platform path is not drivable by the
    system's differential drive; nothing to check for a standing platform."""
    if traj.platform is not None:
        platform_motion(system, traj.t, traj.platform)


def upload(
    db: Session,
    *,
    data: bytes,
    name: str,
    content_type: str,
    system_id: int,
    user_id: int,
    idempotency_key: str | None,
    max_samples: int,
    release_connection: bool = False,
) -> tuple[Trajectory, bool]:
    """Store one upload; returns (row, created).  A retried upload with the same key returns
    the first row.  ``release_connection``: the session holds nothing uncommitted, so it may
    give its connection back while the file is parsed (CPU work, seconds for big files)."""
    sha = hashlib.sha256(data).hexdigest()
    if idempotency_key:
        existing = find_idempotent(db, user_id, idempotency_key, sha)
        if existing is not None:
            return existing, False
    system = load_system(latest_revision(db, system_id).document)
    if release_connection:
        db.rollback()
    traj = read_trajectory(
        data,
        n_joints=system.n_joints,
        joint_names=system.joint_names,
        fmt=_fmt(name, content_type),
        source=name,
        platform_joint=system.drive.joint_name,
    )  # type: ignore[arg-type]
    if traj.n_samples > max_samples:
        raise Unprocessable(
            f"{name}: {traj.n_samples} samples, the limit is {max_samples}",
            errors=[{"field": "file", "message": "too many samples"}],
        )
    check_platform(system, traj)
    original, arrays = blobs.stage(db, data, sha), blobs.stage(db, trajectory_to_npz(traj))
    row = Trajectory(
        name=name,
        content_type=content_type,
        original_key=blobs.put(db, original),
        sha256=sha,
        arrays_key=blobs.put(db, arrays),
        n_samples=traj.n_samples,
        n_joints=traj.n_joints,
        duration_s=traj.duration_s,
        derived=list(traj.derived),
        idempotency_key=idempotency_key,
        created_by=user_id,
    )
    db.add(row)
    try:
        db.flush()
    except IntegrityError:  # a concurrent retry with the same key won the race
        db.rollback()
        if idempotency_key:
            existing = find_idempotent(db, user_id, idempotency_key, sha)
            if existing is not None:
                return existing, False
        raise
    audit.record(db, user_id, "upload", "trajectory", row.id, name=name, sha256=sha)
    return row, True


def get(db: Session, trajectory_id: int) -> Trajectory:
    row = db.get(Trajectory, trajectory_id)
    if row is None:
        raise NotFound(f"no trajectory {trajectory_id}")
    return row
