"""The gate of every API route that takes a body: who calls and whether they may, before a byte
of the body is read; how many bytes the route takes; JSON parsed in a worker thread.

FastAPI reads and parses a route's JSON body *before* it solves the route's dependencies, on
the event loop: an unauthenticated 189 MB ``POST /systems`` stalled every other request for
17 s while it was received and parsed, only to be refused for want of a token.
:class:`GuardedRoute` (the ``route_class`` of every router, see :func:`api_router`) wraps the
route's handler so that, in this order:

1. a route that takes a body and needs a permission (a :func:`app.deps.require`
   dependency) authenticates the caller and checks the role, in a worker thread, before the
   body is read: a 401/403 is answered without reading it.  The checked principal is handed to
   the route's own dependency (``request.state.principal``), so nothing is checked twice;
2. a JSON body is read up to ``TIPOVER_MAX_JSON_BYTES`` (4 MiB; 64 KiB on routes without
   login, i.e. the login itself), a declared or streamed excess answered with 413 at once;
3. the JSON is checked and parsed by :func:`app.jsonbody.check_json` in a worker thread (422
   naming position, nesting limit or number size), and FastAPI is handed the parsed document
   instead of parsing it again on the loop.

Uploads (routes that declare their own ``requestBody`` and read the request themselves) keep
the upload limit of the outer ``BodyLimit`` middleware and parse in upload processes.
"""

from __future__ import annotations

import email.message
from collections.abc import Callable, Coroutine
from typing import Any

import anyio
from fastapi import APIRouter, params
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from starlette.requests import Request
from starlette.responses import Response
from starlette.types import Receive, Scope

from tipover.app.errors import TooLarge
from tipover.app.jsonbody import check_json
from tipover.app.security import Principal, admit

PUBLIC_JSON_BYTES = 64 * 2**10
"""Body limit of routes that take JSON without a login (the login itself)."""


def required_permissions(dependant: Dependant) -> tuple[str, ...] | None:
    """The permissions of the first :func:`app.deps.require` dependency of a route
    (depth first), or None for a route anyone may call."""
    for dep in dependant.dependencies:
        found = getattr(dep.call, "permissions", None)
        if found is not None:
            return tuple(found)
        inner = required_permissions(dep)
        if inner is not None:
            return inner
    return None


def _is_json(content_type: str | None) -> bool:
    """As FastAPI decides whether to parse a body as JSON (``application/json`` or ``+json``)."""
    if not content_type:
        return False
    message = email.message.Message()
    message["content-type"] = content_type
    subtype = message.get_content_subtype()
    is_json = subtype == "json" or subtype.endswith("+json")
    return message.get_content_maintype() == "application" and is_json


async def read_limited(request: Request, limit: int, setting: str) -> bytes:
    """The whole body, or :class:`TooLarge` as soon as the declared or received size passes
    ``limit`` bytes (nothing more is read)."""
    too_big = TooLarge(f"request body over the {limit} byte limit of this route ({setting})")
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise too_big
    chunks, seen = [], 0
    async for chunk in request.stream():
        seen += len(chunk)
        if seen > limit:
            raise too_big
        chunks.append(chunk)
    return b"".join(chunks)


class CheckedRequest(Request):
    """A request whose body was read and whose JSON was parsed by the gate."""

    def __init__(self, scope: Scope, receive: Receive, body: bytes, document: Any) -> None:
        super().__init__(scope, receive)
        self._checked_body, self._document = body, document

    async def body(self) -> bytes:
        return self._checked_body

    async def json(self) -> Any:
        return self._document


class GuardedRoute(APIRoute):
    """An API route whose handler runs behind the gate (module docstring)."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        permissions = required_permissions(self.dependant)
        json_body = self.body_field is not None and not isinstance(self.body_field.field_info, params.Form)
        own_body = not json_body and "requestBody" in (self.openapi_extra or {})
        if not (json_body or own_body):
            return handler  # nothing to read: the route's dependencies authenticate as before

        async def guarded(request: Request) -> Response:
            if permissions is not None:
                principal: Principal = await anyio.to_thread.run_sync(admit, request, permissions)
                request.state.principal = principal
            if not json_body:
                return await handler(request)
            settings = request.app.state.settings
            if permissions is None:
                limit, setting = min(PUBLIC_JSON_BYTES, settings.max_json_bytes), "routes without login"
            else:
                limit, setting = settings.max_json_bytes, "TIPOVER_MAX_JSON_BYTES"
            body = await read_limited(request, limit, setting)
            document = None
            if body and _is_json(request.headers.get("content-type")):
                document = await anyio.to_thread.run_sync(check_json, body)
            return await handler(CheckedRequest(request.scope, request.receive, body, document))

        return guarded


def multipart_body(
    properties: dict[str, Any], *, required: list[str], also: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The ``openapi_extra`` of an upload route, which reads its own body: a required
    ``multipart/form-data`` body of these fields, or (``also``) other media types."""
    form = {"schema": {"type": "object", "required": required, "properties": properties}}
    return {"requestBody": {"required": True, "content": {"multipart/form-data": form, **(also or {})}}}


def api_router(**kwargs: Any) -> APIRouter:
    """An ``APIRouter`` whose routes are :class:`GuardedRoute` (every router of the API)."""
    return APIRouter(route_class=GuardedRoute, **kwargs)
