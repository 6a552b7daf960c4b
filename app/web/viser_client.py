"""viser's bundled client, served so that it runs under a strict Content-Security-Policy.

viser ships its client as one HTML file whose only script is inline: a loader that unpacks the
compressed application with WebAssembly and runs it as an *inline* module script.  A policy
that allowed inline script would also allow the markup a hostile viser server can send (an
``onerror`` handler in an HTML GUI element: issue 12, item 1).  So, from the installed package
at run time (nothing of viser's is copied into this repository):

- the page is viser's HTML with the loader moved out to ``/viser/loader.js`` (same
  ``data-*`` attributes, so ``document.currentScript.dataset`` still finds the payload);
- the loader runs the unpacked application from a ``blob:`` URL instead of inline text.

The page's policy allows scripts from our origin and ``blob:`` (only running script can make a
blob URL: injected markup cannot), WebAssembly compilation and the ``new Function`` of viser's
Emscripten bindings; no inline script or handler, and connections only to our origin.  The
route serves recorded playback only (``?playbackPath=`` of a stored scene); ``?websocket=`` is
refused.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

from tipover.app.errors import ServerError

POLICY = "; ".join(
    (
        "default-src 'self'",
        # 'unsafe-eval': the client's Emscripten module (embind) builds its call wrappers with
        # `new Function` at start-up (without it: an EvalError, seen in Chromium).  It lets
        # running script evaluate strings; it runs no injected markup or inline handler.
        "script-src 'self' blob: 'wasm-unsafe-eval' 'unsafe-eval'",
        "style-src 'self' 'unsafe-inline'",
        "img-src 'self' data: blob:",
        "font-src 'self' data:",
        "connect-src 'self' data: blob:",
        "worker-src 'self' blob:",
        "object-src 'none'",
        "base-uri 'none'",
        "form-action 'none'",
        "frame-ancestors 'self'",
    )
)
LOADER_PATH = "/viser/loader.js"
_INLINE = "e.textContent=code;"
_FROM_BLOB = 'e.src=URL.createObjectURL(new Blob([code],{type:"text/javascript"}));'


class ViserClientChanged(ServerError):
    """The installed viser client no longer has the layout this module rewrites."""


@cache
def client() -> tuple[bytes, bytes]:
    """(the page, the loader script) of the installed viser client, rewritten as above."""
    import viser

    html = (Path(viser.__file__).parent / "client" / "build" / "index.html").read_text("utf-8")
    scripts = list(re.finditer(r"<script(?P<attrs>[^>]*)>(?P<body>.*?)</script>", html, re.S))
    if len(scripts) != 1 or "src=" in scripts[0]["attrs"] or scripts[0]["body"].count(_INLINE) != 1:
        raise ViserClientChanged(
            f"viser {viser.__version__}'s client/build/index.html is not one inline loader script "
            f"with one {_INLINE!r}: update app/web/viser_client.py for this viser version"
        )
    m = scripts[0]
    page = html[: m.start()] + f'<script{m["attrs"]} src="{LOADER_PATH}"></script>' + html[m.end() :]
    loader = m["body"].replace(_INLINE, _FROM_BLOB)
    return page.encode("utf-8"), loader.encode("utf-8")
