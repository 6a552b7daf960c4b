"""Small shared pieces of the routers and services: paging, JSON hashing, lookups by id."""

from __future__ import annotations

import hashlib
import json
from datetime import UTC, datetime
from typing import Annotated, Any, Generic, TypeVar

from annotated_types import Interval
from fastapi import Query
from pydantic import AfterValidator, BaseModel, ConfigDict, field_validator
from sqlalchemy.orm import Session

from app.errors import NotFound

T = TypeVar("T")
M = TypeVar("M")


def fetch(db: Session, model: type[M], row_id: int, what: str) -> M:
    """The row of ``model`` with primary key ``row_id``; 404 ``no <what> <id>`` when there is none."""
    row = db.get(model, row_id)
    if row is None:
        raise NotFound(f"no {what} {row_id}")
    return row


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int
    limit: int
    offset: int


def as_utc(ts: datetime) -> datetime:
    """The same instant in UTC; a naive timestamp is taken as UTC (SQLite hands back naive
    datetimes for timezone-aware columns, and stores what it is given without the offset)."""
    if ts.tzinfo is None:
        return ts.replace(tzinfo=UTC)
    try:
        return ts.astimezone(UTC)
    except OverflowError:
        raise ValueError("timestamp out of range") from None


# A timestamp filter: compared in UTC on every database (SQLite would ignore the offset).
UtcDateTime = Annotated[datetime, AfterValidator(as_utc)]


class Out(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    @field_validator("*", mode="after")
    @classmethod
    def _utc(cls, v: Any) -> Any:
        """Timestamps are answered in UTC, with the offset, on every database."""
        return as_utc(v) if isinstance(v, datetime) else v


# Row ids (path, query and body): positive and within BIGINT, so a huge number is a 422
# instead of a driver overflow (SQLite and psycopg raise on integers over 64 bits).
DB_INT_MAX = 2**63 - 1
Id = Annotated[int, Interval(ge=1, le=DB_INT_MAX)]
Revision = Annotated[int, Interval(ge=1, le=2**31 - 1)]  # an INTEGER column


LimitQ = Annotated[int, Query(ge=1, le=500, description="page size")]
OffsetQ = Annotated[int, Query(ge=0, le=10**9, description="rows to skip")]


def json_sha256(doc: Any) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
