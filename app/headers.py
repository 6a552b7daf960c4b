"""Security headers on every response: the browser runs no script of anybody else in our origin.

Every HTML page gets :data:`PAGE_POLICY` (a route may set a stricter or a page-specific policy
itself, as ``/viser/`` does: app/web/viser_client.py); every other response gets
:data:`DATA_POLICY`, so a JSON or CSV answer opened as a document can run nothing and be
framed by nobody.  All responses get ``nosniff`` (a download is never guessed to be HTML),
``X-Frame-Options`` (for browsers without ``frame-ancestors``), no referrer (login links hold a
secret in their path) and same-origin opener/resource policies (no other site embeds our
answers or keeps a handle on our windows).
"""

from __future__ import annotations

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

PAGE_POLICY = "; ".join(
    (
        "default-src 'self'",
        "script-src 'self'",  # no inline script, no eval, no other origin
        "style-src 'self' 'unsafe-inline'",  # style attributes set by the scripts
        "img-src 'self' data: blob:",
        "font-src 'self' data:",
        "connect-src 'self'",
        "worker-src 'self' blob:",
        "object-src 'none'",
        "base-uri 'none'",
        "form-action 'self'",
        "frame-ancestors 'self'",
    )
)
DATA_POLICY = "default-src 'none'; frame-ancestors 'none'; sandbox"

COMMON = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "SAMEORIGIN",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Opener-Policy": "same-origin",
    "Cross-Origin-Resource-Policy": "same-origin",
}


class SecurityHeaders:
    """ASGI middleware adding the headers above to every HTTP response (module docstring)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for name, value in COMMON.items():
                    headers.setdefault(name, value)
                if "content-security-policy" not in headers:
                    html = headers.get("content-type", "").startswith("text/html")
                    headers["Content-Security-Policy"] = PAGE_POLICY if html else DATA_POLICY
            await send(message)

        await self.app(scope, receive, send_with_headers)
