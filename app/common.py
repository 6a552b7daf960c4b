"""Small shared pieces of the services: lookups by id, filters, sorting, one page of a query,
canonical JSON and its hash, the response models' base and the id types."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated, Any, Generic, TypeVar

from annotated_types import Interval
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator
from sqlalchemy import Select, String, func, select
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


def newest(db: Session, where: Any, order: Any, missing: str) -> Any:
    """The row of ``order``'s table with the highest ``order`` among those ``where`` selects
    (a column comparison); 404 ``missing`` when there is none."""
    row = db.scalar(select(order.class_).where(where).order_by(order.desc()).limit(1))
    if row is None:
        raise NotFound(missing)
    return row


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int
    limit: int
    offset: int


class ListQuery(BaseModel):
    """The search and sort of a list route's query; each list adds its filters.  ``q``: a part
    of a name, matched literally and case-insensitively; ``sort``: ``field`` ascending or
    ``-field`` descending, from the list's allow-list (:func:`sort_by`)."""

    q: str | None = Field(None, max_length=300, description="part of the name (any case)")
    sort: str | None = Field(None, max_length=40, description="column, '-column' descending")


@dataclass(frozen=True)
class PageParams:
    """Which page a list route is asked for (``?limit=&offset=``, app.deps.Paging)."""

    limit: int = 50
    offset: int = 0


def paginate(
    db: Session, query: Select[Any], order_by: Sequence[Any], page: PageParams, item: Callable[[Any], T]
) -> Page[T]:
    """The ``page`` of ``query`` in the order ``order_by``, with the total count of its rows;
    ``item`` makes each row an answer's item (the entity, for a query of one entity; the row,
    whose fields are the selected columns, else)."""
    total = db.scalar(select(func.count()).select_from(query.order_by(None).subquery())) or 0
    result = db.execute(query.order_by(*order_by).limit(page.limit).offset(page.offset))
    rows = result.scalars() if len(result.keys()) == 1 else result
    return Page(items=[item(r) for r in rows], total=total, limit=page.limit, offset=page.offset)


def matching(query: Select[Any], *conditions: tuple[Any, Any]) -> Select[Any]:
    """``query`` where ``column == value`` for each (column, value) whose value is given."""
    for column, value in conditions:
        if value is not None:
            query = query.where(column == value)
    return query


def created_between(
    query: Select[Any], column: Any, after: datetime | None, before: datetime | None
) -> Select[Any]:
    """``query`` where ``after <= column < before`` (either bound may be missing)."""
    if after:
        query = query.where(column >= after)
    if before:
        query = query.where(column < before)
    return query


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


def canonical_json(doc: Any) -> str:
    """``doc`` as JSON text with sorted keys and no spaces: equal documents, equal text."""
    return json.dumps(doc, sort_keys=True, separators=(",", ":"))


def json_sha256(doc: Any) -> str:
    """The SHA-256 (hex) of ``doc``'s :func:`canonical_json` (a revision's ``sha256``)."""
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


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
