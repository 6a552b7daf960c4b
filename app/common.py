"""Small shared pieces of the routers and services: paging, sorting, JSON hashing, lookups by id."""

from __future__ import annotations

import hashlib
import json
from datetime import UTC, datetime
from typing import Annotated, Any, Generic, TypeVar

from annotated_types import Interval
from fastapi import Query
from pydantic import AfterValidator, BaseModel, ConfigDict, field_validator
from sqlalchemy import String
from sqlalchemy.orm import Session

from tipover.app.errors import NotFound, Unprocessable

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


# Search text of the list routes: a part of a name, matched literally and case-insensitively.
SearchQ = Annotated[str | None, Query(max_length=300, description="part of the name (any case)")]


def sort_by(db: Session, sort: str | None, columns: dict[str, Any], tiebreak: Any) -> list[Any] | None:
    """ORDER BY terms for ``sort`` (``field`` ascending, ``-field`` descending) from the
    allow-list ``columns``, NULLs last in both directions, ties by ``tiebreak`` ascending;
    None when no sort is asked for.  Text compares by code point on every database (PostgreSQL's
    locale collation would order ``a-2`` and ``A`` differently from SQLite and from Python).
    An unknown field is a 422 naming ``query.sort`` and the fields it may be."""
    if sort is None:
        return None
    field = sort[1:] if sort.startswith("-") else sort
    col = columns.get(field)
    if col is None:
        allowed = ", ".join(sorted(columns))
        raise Unprocessable(
            f"query.sort: cannot sort by {sort!r}",
            errors=[
                {"field": "query.sort", "message": f"must be one of {allowed}; '-' before it: descending"}
            ],
        )
    if db.get_bind().dialect.name == "postgresql" and isinstance(col.type, String):
        col = col.collate("C")
    term = col.desc() if sort.startswith("-") else col.asc()
    return [term.nulls_last(), tiebreak.asc()]
