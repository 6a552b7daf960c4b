"""Security headers on every response and the ``/viser/`` page's limits (issue 12, items 1, 8)."""

from __future__ import annotations

import pytest

from tipover.app.headers import PAGE_POLICY
from tipover.app.web.viser_client import POLICY as VISER_POLICY

from .conftest import Service

API = "/api/v1"
COMMON = {
    "x-content-type-options": "nosniff",
    "x-frame-options": "SAMEORIGIN",
    "referrer-policy": "no-referrer",
}


def _common(r) -> None:  # type: ignore[no-untyped-def]
    for name, value in COMMON.items():
        assert r.headers.get(name) == value, (r.url, name, r.headers.get(name))


@pytest.mark.parametrize("path", ["/", "/analyses", "/analyses/1", "/login", "/reviews"])
def test_dashboard_pages_carry_the_strict_policy(service: Service, path: str) -> None:
    r = service.client.get(path)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    _common(r)
    csp = r.headers["content-security-policy"]
    assert csp == PAGE_POLICY
    directives = dict(d.strip().split(" ", 1) for d in csp.split(";"))
    assert directives["script-src"] == "'self'"
    assert directives["connect-src"] == "'self'"
    assert directives["object-src"] == "'none'"
    assert directives["frame-ancestors"] == "'self'"


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [
        ("GET", f"{API}/health", 200),
        ("GET", f"{API}/systems", 401),
        ("GET", f"{API}/no-such-thing", 404),
        ("GET", "/static/js/app.js", 200),
    ],
)
def test_every_other_response_can_run_nothing(service: Service, method: str, path: str, status: int) -> None:
    r = service.client.request(method, path)
    assert r.status_code == status
    _common(r)
    assert r.headers["content-security-policy"].startswith("default-src 'none'")


def test_an_over_limit_body_answer_has_the_headers_too(service: Service) -> None:
    r = service.client.post(
        f"{API}/trajectories",
        content=b"x",
        headers=service.as_("editor") | {"Content-Length": str(service.settings.max_upload_bytes + 1)},
    )
    assert r.status_code == 413
    _common(r)


def test_viser_page_plays_a_stored_recording_under_its_own_policy(service: Service) -> None:
    r = service.client.get(
        "/viser/", params={"playbackPath": f"{API}/analyses/7/scene.viser"}, headers=service.as_("viewer")
    )
    assert r.status_code == 200
    assert r.headers["content-security-policy"] == VISER_POLICY
    assert b"<script" in r.content and b'src="/viser/loader.js"' in r.content
    _common(r)
    loader = service.client.get("/viser/loader.js", headers=service.as_("viewer"))
    assert loader.status_code == 200 and loader.headers["content-type"].startswith("text/javascript")
    assert b"e.textContent=code" not in loader.content  # the application runs from a blob: URL


@pytest.mark.parametrize(
    "query",
    [
        {"websocket": "ws://127.0.0.2:8080/"},
        {"playbackPath": f"{API}/analyses/7/scene.viser", "websocket": "ws://127.0.0.2:8080/"},
        {},
        {"playbackPath": "https://evil.example/scene.viser"},
        {"playbackPath": "//evil.example/api/v1/analyses/7/scene.viser"},
        {"playbackPath": f"{API}/analyses/7/scene.viser/../../../users"},
        {"playbackPath": f"{API}/trajectories/7/original"},
    ],
)
def test_viser_page_refuses_anything_but_a_stored_recording(service: Service, query: dict[str, str]) -> None:
    r = service.client.get("/viser/", params=query, headers=service.as_("viewer"))
    assert r.status_code == 400, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    assert "<script" not in r.text


def test_viser_page_needs_a_login(service: Service) -> None:
    r = service.client.get("/viser/", params={"playbackPath": f"{API}/analyses/7/scene.viser"})
    assert r.status_code == 401


def test_an_unknown_page_address_gets_the_dashboard_404_page(service: Service) -> None:
    """A person's browser at an unknown address sees the dashboard's own "Page not found" (the
    shell routes it), with status 404; programs still get problem+json."""
    page = service.client.get("/no/such/page", headers={"Accept": "text/html,*/*;q=0.8"})
    assert page.status_code == 404 and page.headers["content-type"].startswith("text/html")
    assert page.headers["content-security-policy"] == PAGE_POLICY
    assert b'<main id="main"' in page.content
    for path, accept in (("/no/such/page", "application/json"), (f"{API}/nothing", "text/html")):
        r = service.client.get(path, headers={"Accept": accept})
        assert r.status_code == 404 and r.headers["content-type"].startswith("application/problem+json")
