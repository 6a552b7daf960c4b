"""The live 3D viewer under the app, behind the login: ``GET /live/`` answers viser's bundled
client (as app/web/viser_client.py serves it: loader at ``/viser/loader.js``, its strict
policy), whose websocket (the page URL without its trailing slash: ``/live``) is relayed
here to the live viser server's private Unix socket (:mod:`app.viz.relay`).

The upgrade of ``/live`` is refused with 403 (a close with 4403 before accepting) unless

- the ``Origin`` header is the app's own (``http://`` or ``https://`` + the ``Host`` header):
  a page of another origin cannot use the browser's cookie here;
- the caller is authenticated as for the API (:func:`app.security.authenticate`: a browser
  session cookie that has not expired, of a user not disabled; or an API token) with the
  ``read`` permission (every role).

The session is checked again every ``RECHECK_S`` seconds while the viewer stays open: a
logout, an expiry or a disabled user closes it (4401).  :func:`mount_live` adds the routes
to an app; ``tipover serve`` does that when the live viewer runs (else ``/live/`` is a 404).
"""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, FastAPI, Request, WebSocket
from fastapi.responses import HTMLResponse
from starlette.concurrency import run_in_threadpool
from websockets.asyncio.client import ClientConnection, unix_connect
from websockets.exceptions import ConnectionClosed

from tipover.app.deps import Reader
from tipover.app.errors import BadRequest, Forbidden, NotAuthenticated
from tipover.app.security import authenticate
from tipover.app.viz.live import LiveScene
from tipover.app.web import viser_client

REFUSED = 4403
LOGGED_OUT = 4401
RECHECK_S = 60.0

router = APIRouter(include_in_schema=False)


@router.get("/live/")
def live_client(request: Request, _: Reader) -> HTMLResponse:
    """viser's bundled client (as ``/viser/`` serves it: loader moved out, strict policy);
    it connects to ``ws(s)://<this host>/live``.  No query parameter is accepted: a
    ``?websocket=`` would point the page at another server."""
    if request.query_params:
        raise BadRequest("/live/ takes no query parameters")
    page, _loader = viser_client.client()
    headers = {"Cache-Control": "private, max-age=3600", "Content-Security-Policy": viser_client.POLICY}
    return HTMLResponse(page, headers=headers)


def same_origin(websocket: WebSocket) -> bool:
    """The handshake's ``Origin`` is this app's own origin (scheme and ``Host`` header)."""
    host = websocket.headers.get("host")
    scheme = "https" if websocket.url.scheme == "wss" else "http"
    return bool(host) and websocket.headers.get("origin") == f"{scheme}://{host}"


def allowed(websocket: WebSocket) -> bool:
    """The caller is authenticated (as for a GET of the API) and may read."""
    request = Request({**websocket.scope, "type": "http", "method": "GET"})
    with websocket.app.state.db.sessions() as db:
        try:
            return authenticate(request, db).can("read")
        except (NotAuthenticated, Forbidden):
            return False
        finally:
            db.rollback()


@router.websocket("/live")
async def live_socket(websocket: WebSocket) -> None:
    """Check the caller at the upgrade, then relay frames both ways to the viser server."""
    live: LiveScene = websocket.app.state.live
    if not same_origin(websocket) or not await run_in_threadpool(allowed, websocket):
        await websocket.close(code=REFUSED)  # before accept: the upgrade answers 403
        return
    offered = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
    async with unix_connect(
        live.endpoint.path,
        uri="ws://localhost/",
        subprotocols=offered or None,  # type: ignore[arg-type]
        additional_headers=live.endpoint.headers,
        max_size=None,  # the browser's own limit applies to what viser sends
        compression=None,
    ) as upstream:
        await websocket.accept(subprotocol=upstream.subprotocol)
        tasks = [
            asyncio.create_task(_down(upstream, websocket)),
            asyncio.create_task(_up(websocket, upstream)),
            asyncio.create_task(_recheck(websocket)),
        ]
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            code, reason = next(iter(done)).result()
        finally:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
    with contextlib.suppress(Exception):
        await websocket.close(code=code, reason=reason)


async def _down(upstream: ClientConnection, websocket: WebSocket) -> tuple[int, str]:
    """viser -> browser, until viser closes (its close code is passed on)."""
    try:
        async for message in upstream:
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)
    except ConnectionClosed:
        pass
    code = upstream.close_code
    return (code, upstream.close_reason or "") if code and code not in (1005, 1006) else (1000, "")


async def _up(websocket: WebSocket, upstream: ClientConnection) -> tuple[int, str]:
    """browser -> viser, until the browser leaves."""
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            await upstream.close()
            return 1000, ""
        data = message.get("bytes")
        await upstream.send(data if data is not None else message.get("text", ""))


async def _recheck(websocket: WebSocket) -> tuple[int, str]:
    """Ends the relay when the caller is no longer authenticated."""
    while True:
        await asyncio.sleep(RECHECK_S)
        if not await run_in_threadpool(allowed, websocket):
            return LOGGED_OUT, "logged out"


def mount_live(app: FastAPI, live: LiveScene) -> None:
    """Serve ``live`` at ``/live/`` (page) and ``/live`` (websocket) of ``app``."""
    app.state.live = live
    app.include_router(router)
