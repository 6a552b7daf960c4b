"""The audit log: who changed or decided what.  Written in the same transaction as the change."""

from __future__ import annotations

from typing import Any, TypeVar

from sqlalchemy.orm import Session

from tipover.app.models import AuditEntry

R = TypeVar("R")


def record(
    db: Session, user_id: int | None, action: str, target_type: str, target_id: int | None, **details: Any
) -> None:
    db.add(
        AuditEntry(
            user_id=user_id, action=action, target_type=target_type, target_id=target_id, details=details
        )
    )


def added(
    db: Session,
    row: R,
    user_id: int | None,
    action: str,
    target_type: str,
    target_id: int | None = None,
    **details: Any,
) -> R:
    """``row`` added and flushed (so it has its id), and ``action`` on it in the audit log
    (on ``target_id``, else on the row's own id)."""
    db.add(row)
    db.flush()
    record(db, user_id, action, target_type, row.id if target_id is None else target_id, **details)  # type: ignore[attr-defined]
    return row
