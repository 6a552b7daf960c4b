"""What a route takes from the request besides its body, as typed parameters: the database
session, the caller and the role it needs, the page of a list.  Every router uses these names
(``db: DB``, ``who: Admin``, ``page: Paging``…); no other module declares a dependency.  (A
list's filters, search and sort are its feature's query model: ``Annotated[…Query, Query()]``.)

Roles and what they may do: :data:`app.security.PERMISSIONS`.  A role requirement carries its
permissions as ``.permissions``, so the gate (app/gate.py) checks them before a body is read.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Annotated

from fastapi import Depends, Query, Request
from sqlalchemy.orm import Session

from tipover.app.common import PageParams
from tipover.app.security import Principal, authenticate, check_permission


def get_db(request: Request) -> Iterator[Session]:
    """A session per request.  Handlers commit explicitly before they answer, so a response
    never reports a write that could still fail; anything uncommitted is rolled back."""
    with request.app.state.db.sessions() as s:
        try:
            yield s
        finally:
            s.rollback()


DB = Annotated[Session, Depends(get_db)]


def current_principal(request: Request, db: DB) -> Principal:
    """The caller; checked already by the gate (``app/gate.py``) on routes that take a body."""
    checked = getattr(request.state, "principal", None)
    return checked if checked is not None else authenticate(request, db)


Caller = Annotated[Principal, Depends(current_principal)]
"""Whoever is logged in, whatever the role."""


def require(*permissions: str) -> Callable[[Principal], Principal]:
    """Dependency: the caller must be authenticated and hold one of ``permissions`` (which the
    dependency carries as ``.permissions``, for the gate)."""

    def dep(principal: Caller) -> Principal:
        return check_permission(principal, permissions)

    dep.permissions = permissions  # type: ignore[attr-defined]
    return dep


Reader = Annotated[Principal, Depends(require("read"))]
Runner = Annotated[Principal, Depends(require("run"))]
Reviewer = Annotated[Principal, Depends(require("review"))]
Admin = Annotated[Principal, Depends(require("admin"))]
Adviser = Annotated[Principal, Depends(require("run", "review"))]
"""Asking the advisor: who runs motions and who reviews them (the reviewer's next question)."""


LimitQ = Annotated[int, Query(ge=1, le=500, description="page size")]
OffsetQ = Annotated[int, Query(ge=0, le=10**9, description="rows to skip")]


def page_params(limit: LimitQ = 50, offset: OffsetQ = 0) -> PageParams:
    return PageParams(limit=limit, offset=offset)


Paging = Annotated[PageParams, Depends(page_params)]
"""``?limit=`` (1..500, default 50) and ``?offset=`` of a list route."""
