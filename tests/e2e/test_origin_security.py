"""The dashboard's origin against script from elsewhere (issue 12, items 1 and 8), in Chromium.

A hostile viser server on another loopback address sends an HTML GUI element whose markup runs
script (an ``onerror`` handler) that reads the CSRF token and creates an admin account.  The
logged-in dashboard opening ``/viser/?websocket=<that server>`` must not run it: the route
refuses a ``websocket`` parameter, and the Content-Security-Policy forbids inline handlers and
connections to other origins even if markup got in.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest

ATTACK = (
    "<img src='x' onerror=\""
    "window.__pwned = true;"
    "fetch('/api/v1/me').then(r => r.json()).then(me => fetch('/api/v1/users', {method: 'POST',"
    " headers: {'Content-Type': 'application/json', 'X-CSRF-Token': me.csrf_token},"
    " body: JSON.stringify({username: 'mallory', role: 'admin', password: 'mallory-pass-1'})}))"
    '">'
)


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


@pytest.fixture
def hostile_viser() -> Iterator[str]:
    """A viser server on 127.0.0.2 (another origin) whose GUI carries the attack; its ws URL."""
    import viser

    host = "127.0.0.2"
    server = viser.ViserServer(host=host, port=_free_port(host), verbose=False)
    server.gui.add_html(ATTACK)
    try:
        yield f"ws://{host}:{server.get_port()}/"
    finally:
        server.stop()


def _mallory_exists(server) -> bool:  # type: ignore[no-untyped-def]
    with server.api() as c:
        return any(u["username"] == "mallory" for u in c.get("/users").json())


def test_viser_client_refuses_a_foreign_websocket(page, server, hostile_viser) -> None:  # type: ignore[no-untyped-def]
    page.login("ada")  # an admin: the attack would create an admin account with her CSRF token
    resp = page.page.goto(f"{server.base}/viser/?websocket={hostile_viser}")
    time.sleep(3)  # what the attack needs to connect, render and post
    assert page.page.evaluate("window.__pwned === true") is False
    assert not _mallory_exists(server)
    assert resp is not None and resp.status == 400


def test_csp_blocks_injected_markup_and_foreign_connections(page, server, hostile_viser) -> None:  # type: ignore[no-untyped-def]
    """Defence in depth: markup that got into a page of ours runs no handler, and no page of
    ours may open a connection to another origin."""
    page.login("ada")
    page.goto("/analyses")
    page.page.wait_for_selector("main table")
    page.page.evaluate("html => { document.body.insertAdjacentHTML('beforeend', html); }", ATTACK)
    opened = page.page.evaluate(
        """url => new Promise(done => {
            try {
                const ws = new WebSocket(url);
                ws.onopen = () => done('open');
                ws.onerror = () => done('error');
                setTimeout(() => done('timeout'), 3000);
            } catch (e) { done('refused: ' + e.name); }
        })""",
        hostile_viser,
    )
    time.sleep(1)
    assert page.page.evaluate("window.__pwned === true") is False
    assert opened != "open"
    assert not _mallory_exists(server)
    violations = [e for e in page.errors if "Content Security Policy" in e]
    assert violations, "the browser reported no CSP violation: is the policy missing?"


def test_recorded_playback_runs_under_the_policy(page, server) -> None:  # type: ignore[no-untyped-def]
    """viser's bundled client (an inline, self-unpacking script) still plays a recording with
    the policy on: no CSP violation, the canvas is drawn."""
    deadline = time.monotonic() + 120
    with server.api() as c:  # the demo's analyses finish shortly after the server starts
        while not (done := c.get("/analyses", params={"limit": 1, "status": "done"}).json()["items"]):
            assert time.monotonic() < deadline, "no demo analysis finished in 120 s"
            time.sleep(0.5)
    analysis = done[0]
    page.login("vic")
    path = f"/api/v1/analyses/{analysis['id']}/scene.viser"
    resp = page.page.goto(f"{server.base}/viser/?playbackPath={path}")
    assert resp is not None and resp.status == 200
    csp = resp.headers.get("content-security-policy", "")
    assert "script-src" in csp and "'unsafe-inline'" not in csp.split("script-src")[1].split(";")[0]
    page.page.wait_for_selector("canvas", timeout=30_000)
    time.sleep(2)
    assert not page.errors, page.errors
    page.shot("viser-playback-under-csp")
    # markup that got into this page runs no handler either
    page.page.evaluate("html => { document.body.insertAdjacentHTML('beforeend', html); }", ATTACK)
    time.sleep(1)
    assert page.page.evaluate("window.__pwned === true") is False
    assert [e for e in page.errors if "Content Security Policy" in e]


def test_the_api_docs_page_works_under_the_policy(page, server) -> None:  # type: ignore[no-untyped-def]
    """/api/v1/docs (Swagger UI from npm, served by the app) lists the operations, with no CSP
    violation and nothing fetched from another origin (FastAPI's default page used a CDN)."""
    resp = page.page.goto(f"{server.base}/api/v1/docs")
    assert resp is not None and resp.status == 200
    page.page.wait_for_selector(".opblock", timeout=30_000)
    assert page.page.locator(".opblock").count() > 20
    assert not page.errors, page.errors
    assert not page.external, page.external
    page.shot("api-docs-under-csp")
