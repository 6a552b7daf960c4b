"""The audit log: who changed or decided what.  Written in the same transaction as the change."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from tipover.app.models import AuditEntry


def record(
    db: Session, user_id: int | None, action: str, target_type: str, target_id: int | None, **details: Any
) -> None:
    db.add(
        AuditEntry(
            user_id=user_id, action=action, target_type=target_type, target_id=target_id, details=details
        )
    )
