"""The live 3D viewer in Chromium, behind the login (issue 12, item 3; the websocket checks
themselves are in tests/app/test_live_security.py)."""

from __future__ import annotations

import time

from . import conftest as e2e


def test_a_logged_in_browser_sees_the_live_viewer(browser, server) -> None:  # type: ignore[no-untyped-def]
    """A real `tipover serve` and Chromium: logged out, /live/ is refused; logged in as a viewer,
    viser's client connects through /live and shows the analysis dropdown with a demo analysis
    (reloaded until the demo's analyses are done), without errors or requests off localhost."""
    p = e2e.Page(browser, server)
    try:
        p.goto("/live/")
        assert "log in" in p.page.content().lower()  # the 401 problem, not the viewer
        p.login("vic")
        sockets: list[str] = []
        p.page.on("websocket", lambda ws: sockets.append(ws.url))
        chosen = "[...document.querySelectorAll('input')].map(e => e.value).join('|')"
        deadline = time.monotonic() + 120
        while True:
            p.goto("/live/")
            p.page.wait_for_selector("canvas", timeout=60_000)
            try:
                p.page.wait_for_function(f"{chosen}.includes('q1_quintic_T')", timeout=10_000)
                break
            except Exception:
                assert time.monotonic() < deadline, p.page.evaluate(chosen)
        assert sockets and all(u == server.base.replace("http://", "ws://") + "/live" for u in sockets)
        p.page.wait_for_timeout(1500)  # let software WebGL draw the scene
        p.shot("12_live_viewer_logged_in")
        assert not [e for e in p.errors if "401" not in e], p.errors  # the logged-out page's 401
        assert not p.external, p.external
    finally:
        p.close()
