"""viser servers that no browser can reach: no TCP port, a private Unix socket at most.

viser 1.1.1 always starts its websocket server (``websockets.asyncio.server.serve``) on a TCP
``host:port`` inside ``ViserServer.__init__`` and offers no hook for the handshake.  So
:func:`sealed_server` constructs it on ``127.0.0.1`` port 0 and, at once, in viser's own
event loop (one atomic step there, public websockets APIs only):

1. finds the websockets ``Server`` of that loop (:func:`gc.get_referrers` of the loop: it is
   the only one there);
2. replaces its ``process_request`` by one that answers 403 to every request;
3. closes its listening sockets, so the port is gone (a connection is refused);
4. aborts any connection accepted in the moments before.

During those moments (construction to seal, a few ms) the server held nothing: no scene, no
GUI, no analysis; whatever connected then is cut off before anything is added.

:func:`open_unix` then serves the same viser handler on a Unix socket in a fresh directory
only this user can enter (mode 0700), and refuses any handshake lacking the per-process
secret header that only the app's relay (app/web/live.py) sends.  Browsers cannot open Unix
sockets at all, so no page of any origin reaches a viser server.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import hmac
import http
import io
import secrets
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import viser
from websockets.asyncio.server import Server, ServerConnection, unix_serve
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

SECRET_HEADER = "X-Tipover-Relay"
MAX_MESSAGE = 50 * 1024 * 1024
"""viser's own limit for one incoming websocket message."""


def _viser_loop(server: viser.ViserServer) -> asyncio.AbstractEventLoop:
    return server._event_loop  # the loop of viser's server thread (set in its __init__)


def _websockets_server(loop: asyncio.AbstractEventLoop) -> Server:
    found = [r for r in gc.get_referrers(loop) if isinstance(r, Server) and r.loop is loop]
    if len(found) != 1:
        raise RuntimeError(f"expected one websockets server on viser's loop, found {len(found)}")
    return found[0]


def _refuse(connection: ServerConnection, request: Request) -> Response:
    return connection.respond(http.HTTPStatus.FORBIDDEN, "no direct connections\n")


def _viser_subprotocol(connection: ServerConnection, offered: Sequence[str]) -> Subprotocol | None:
    """viser's own choice: the first ``viser-v<version>`` offered (its handler checks it)."""
    return next((Subprotocol(p) for p in offered if p.startswith("viser-v")), None)


def sealed_server(label: str = "Tipover Review") -> viser.ViserServer:
    """A running :class:`viser.ViserServer` without any listening socket (see the module)."""
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints the TCP address we close
        server = viser.ViserServer(host="127.0.0.1", port=0, label=label, verbose=False)
    loop = _viser_loop(server)

    async def seal() -> None:
        ws = _websockets_server(loop)
        ws.process_request = _refuse
        ws.server.close()  # the asyncio server: stops listening, closes its sockets
        for connection in list(ws.handlers):
            connection.transport.abort()

    try:
        asyncio.run_coroutine_threadsafe(seal(), loop).result(timeout=10)
    except BaseException:
        server.stop()
        raise
    return server


@dataclass
class UnixEndpoint:
    """A viser server's handler on a private Unix socket; :meth:`close` ends it."""

    path: str
    secret: str
    _server: Server
    _loop: asyncio.AbstractEventLoop
    _closed: bool = field(default=False)

    @property
    def headers(self) -> dict[str, str]:
        """What the relay sends with its handshake."""
        return {SECRET_HEADER: self.secret}

    def close(self) -> None:
        """Stop listening, close its connections and remove the socket (idempotent)."""
        if self._closed:
            return
        self._closed = True

        async def stop() -> None:
            self._server.close()
            await self._server.wait_closed()

        with contextlib.suppress(Exception):
            asyncio.run_coroutine_threadsafe(stop(), self._loop).result(timeout=5)
        shutil.rmtree(Path(self.path).parent, ignore_errors=True)


def open_unix(server: viser.ViserServer) -> UnixEndpoint:
    """Serve ``server`` (made by :func:`sealed_server`) on a Unix socket for the relay."""
    loop = _viser_loop(server)
    secret = secrets.token_urlsafe(32)
    directory = tempfile.mkdtemp(prefix="tipover-live-")  # mode 0700
    path = str(Path(directory) / "viser.sock")

    def check(connection: ServerConnection, request: Request) -> Response | None:
        if not hmac.compare_digest(request.headers.get(SECRET_HEADER, ""), secret):
            return connection.respond(http.HTTPStatus.FORBIDDEN, "relay only\n")
        return None

    async def start() -> Server:
        handler = _websockets_server(loop).handler  # viser's own connection handler
        return await unix_serve(
            handler,
            path,
            process_request=check,
            max_size=MAX_MESSAGE,
            compression=None,
            select_subprotocol=_viser_subprotocol,
        )

    try:
        ws = asyncio.run_coroutine_threadsafe(start(), loop).result(timeout=10)
    except BaseException:
        shutil.rmtree(directory, ignore_errors=True)
        raise
    return UnixEndpoint(path, secret, ws, loop)
