"""One error hierarchy, one place that turns it into RFC 9457 problem+json.

Domain code raises :class:`AppError` subclasses (or the engine's :class:`core.InputError`,
which maps to 422 with its row/column/field); request validation errors become 422 with the
field path, and so does a value the database refuses (``DataError``); a :class:`ServerError`
(a lost blob, an unmigrated database) and anything unexpected become a 5xx without internals
(logged with the trace).
"""

from __future__ import annotations

import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from pydantic import BaseModel, Field
from sqlalchemy.exc import DataError
from starlette.exceptions import HTTPException as StarletteHTTPException

from tipover.core.errors import InputError

log = logging.getLogger("tipover")
PROBLEM = "application/problem+json"


class AppError(Exception):
    """An error the API answers as problem+json with ``status`` and ``title``; ``detail`` says
    what is wrong, ``errors`` where (field, or source/row/column of a file)."""

    status = 400
    title = "Bad request"

    def __init__(self, detail: str, *, errors: list[dict[str, Any]] | None = None) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = errors or []


class BadRequest(AppError):
    """400: the request itself is malformed (a query the page does not take)."""


class NotAuthenticated(AppError):
    """401 (with ``WWW-Authenticate: Bearer``): no, unknown, expired or revoked credentials."""

    status, title = 401, "Not authenticated"


class Forbidden(AppError):
    """403: authenticated, but the role may not do this (or a cookie session without CSRF)."""

    status, title = 403, "Forbidden"


class NotFound(AppError):
    status, title = 404, "Not found"


class Conflict(AppError):
    """409: the records' state does not allow it (not done yet, do not fit together)."""

    status, title = 409, "Conflict"


class TooLarge(AppError):
    status, title = 413, "Content too large"


class Unprocessable(AppError):
    """422: the input is understood but invalid, naming the field."""

    status, title = 422, "Unprocessable content"


class TooManyRequests(AppError):
    """429; ``retry_after_s`` becomes the ``Retry-After`` header (whole seconds, rounded up)."""

    status, title = 429, "Too many requests"

    def __init__(self, detail: str, *, retry_after_s: float) -> None:
        super().__init__(detail)
        self.retry_after_s = retry_after_s


class ServerError(AppError):
    """Our side failed (5xx): logged with its trace and ``detail``, answered with
    ``public_detail`` only (no internals: paths, database addresses)."""

    status, title = 500, "Internal error"
    public_detail = "an unexpected error occurred; it has been logged"


class NotMigratedError(ServerError):
    """The database schema is not at the code's migration head (``tipover db upgrade``); the
    app refuses to start, and the command line prints ``detail``."""

    status, title = 503, "Service unavailable"


class StorageError(ServerError):
    """A stored blob is missing or damaged (app/blobs.py): the data directory lost a file."""


class ProblemOut(BaseModel):
    """RFC 9457 problem details, as every error of this API is answered."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    errors: list[dict[str, Any]] | None = Field(
        None, description="what is wrong where: field, or source/row/column of a file, message, hint"
    )


def _problem_response(description: str) -> dict[str, Any]:
    return {"description": description, "content": {PROBLEM: {"schema": ProblemOut.model_json_schema()}}}


# Declared on every API route (app/main.py), so clients know the error shape from the spec.
PROBLEM_RESPONSES: dict[int | str, dict[str, Any]] = {
    401: _problem_response("not authenticated: no, unknown or revoked credentials"),
    403: _problem_response("authenticated, but the role may not do this (or a missing CSRF header)"),
    404: _problem_response("no such record"),
    409: _problem_response("conflicts with the record's state (e.g. no timeline before done)"),
    413: _problem_response("request body over the route's limit (TIPOVER_MAX_JSON_BYTES, _UPLOAD_BYTES)"),
    422: _problem_response("invalid input, naming the field or the file's row and column"),
}
TOO_MANY_LOGINS = {429: _problem_response("too many failed logins: wait the Retry-After seconds")}


def problem(
    status: int,
    title: str,
    detail: str,
    errors: list[dict[str, Any]] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    body: dict[str, Any] = {"type": "about:blank", "title": title, "status": status, "detail": detail}
    if errors:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, media_type=PROBLEM, headers=headers)


def _wants_a_page(request: Request) -> bool:
    """A browser navigating to a page address (not the API, a static file or the 3D client)."""
    path = request.url.path
    if request.method != "GET" or path.startswith(("/api/", "/static/", "/viser/", "/live")):
        return False
    return "text/html" in request.headers.get("accept", "")


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(AppError)
    async def _app_error(request: Request, exc: AppError) -> JSONResponse:
        if isinstance(exc, ServerError):
            log.error("unexpected error on %s %s: %s", request.method, request.url.path, exc, exc_info=exc)
            return problem(exc.status, exc.title, exc.public_detail)
        headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else None
        if isinstance(exc, TooManyRequests):
            headers = {"Retry-After": str(max(1, math.ceil(exc.retry_after_s)))}
        return problem(exc.status, exc.title, exc.detail, exc.errors, headers)

    @app.exception_handler(InputError)
    async def _input_error(_: Request, exc: InputError) -> JSONResponse:
        return problem(422, "Invalid input", str(exc), [exc.to_dict()])

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = []
        for e in exc.errors():
            loc = [str(p) for p in e.get("loc", ())]
            errors.append({"field": ".".join(loc), "message": e.get("msg", "invalid")})
        detail = "; ".join(f"{x['field']}: {x['message']}" for x in errors[:5])
        return problem(422, "Invalid request", detail, errors)

    @app.exception_handler(DataError)
    async def _data_error(request: Request, exc: DataError) -> JSONResponse:
        # The database refused a value of the request that validation let through (PostgreSQL:
        # a NUL character in a text column, a number out of a column's range, Infinity in JSON).
        reason = str(exc.orig).splitlines()[0] if exc.orig is not None else "invalid value"
        log.warning("database refused a value on %s %s: %s", request.method, request.url.path, reason)
        return problem(422, "Invalid input", f"the database cannot store a value of this request: {reason}")

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        shell = getattr(request.app.state, "dashboard_shell", None)
        if exc.status_code == 404 and shell is not None and shell.is_file() and _wants_a_page(request):
            # a person's browser at an unknown page address: the dashboard's own 404 page
            return FileResponse(shell, status_code=404, headers={"Cache-Control": "no-cache"})
        return problem(exc.status_code, str(exc.detail), str(exc.detail))

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return problem(500, "Internal error", "an unexpected error occurred; it has been logged")
