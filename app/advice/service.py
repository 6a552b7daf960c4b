"""The stored revisions an advice is computed from, resolved as an analysis's are."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from tipover.app import blobs
from tipover.app.analyses.service import current_revisions


@dataclass(frozen=True)
class Inputs:
    """Plain copies of the stored records (usable after the session let them go): the
    trajectory's id, name and arrays, the current system and parameter-set revisions."""

    trajectory_id: int
    trajectory_name: str
    arrays: bytes
    system_revision_id: int
    system_document: dict[str, Any]
    parameter_set_revision_id: int
    parameter_document: dict[str, Any]


def resolve(db: Session, trajectory_id: int, system_id: int | None, parameter_set_id: int | None) -> Inputs:
    """The revisions a new analysis would use (``app.analyses.service.current_revisions``)."""
    traj, sysrev, prev = current_revisions(db, trajectory_id, system_id, parameter_set_id)
    arrays = blobs.get(db, traj.arrays_key)
    return Inputs(traj.id, traj.name, arrays, sysrev.id, sysrev.document, prev.id, prev.document)
