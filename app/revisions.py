"""Records kept as immutable, numbered revisions under a stable id (systems, parameter sets).

``parent`` is the revision table's column holding the record's id (``SystemRevision.system_id``,
``ParameterSetRevision.parameter_set_id``); its table has a ``revision`` number, 1 first.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from tipover.app import audit
from tipover.app.common import newest
from tipover.app.errors import NotFound


def next_number(db: Session, parent: Any, parent_id: int) -> int:
    """The number the record's next revision gets (1 for its first)."""
    model = parent.class_
    return (db.scalar(select(func.max(model.revision)).where(parent == parent_id)) or 0) + 1


def all_of(db: Session, parent: Any, parent_id: int) -> list[Any]:
    """The record's revisions, oldest first."""
    model = parent.class_
    return list(db.scalars(select(model).where(parent == parent_id).order_by(model.revision)))


def latest(db: Session, parent: Any, parent_id: int, missing: str) -> Any:
    """The record's newest revision; 404 ``missing`` when it has none (no such record)."""
    return newest(db, parent == parent_id, parent.class_.revision, missing)


def numbered(db: Session, parent: Any, parent_id: int, revision: int, missing: str) -> Any:
    """The record's revision number ``revision``; 404 ``missing`` when it has none such."""
    model = parent.class_
    rev = db.scalar(select(model).where(parent == parent_id, model.revision == revision))
    if rev is None:
        raise NotFound(missing)
    return rev


def store(db: Session, rev: Any, kind: str, parent_id: int, user_id: int | None) -> Any:
    """Add the new revision ``rev`` (flushed); from the second on, the audit log has it as a
    ``revise`` of the ``kind`` record (the first is part of its ``create``)."""
    db.add(rev)
    db.flush()
    if rev.revision > 1:
        audit.record(db, user_id, "revise", kind, parent_id, revision=rev.revision)
    return rev
