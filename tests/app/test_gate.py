"""The gate (issue 12, items 2 and 11): no body is read before the caller is authenticated and
allowed, each route takes at most its limit, and malformed JSON gets a 422 that says where.

The "before any byte" tests run a real uvicorn server and write only the request head with a
huge ``Content-Length``: a server that waits for the body never answers them in time.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator

import pytest
import uvicorn

from tipover.app.main import create_app

from .conftest import Service
from .test_access import NEEDS

API = "/api/v1"
HUGE = 190 * 2**20


@pytest.fixture
def live_server(settings) -> Iterator[tuple[str, int, Service]]:  # type: ignore[no-untyped-def]
    """A real uvicorn server (its own thread) on a free port, with a token per role."""
    from tipover.app.models import User
    from tipover.app.security import create_token

    app = create_app(settings)
    headers = {}
    with app.state.db.session() as s:
        for role in ("viewer", "admin"):
            user = User(username=f"gate-{role}", role=role)
            s.add(user)
            s.flush()
            headers[role] = {"Authorization": f"Bearer {create_token(s, user, 'gate')[1]}"}
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    try:
        yield "127.0.0.1", port, headers  # type: ignore[misc]
    finally:
        server.should_exit = True
        thread.join(10)
        app.state.db.engine.dispose()


def head_only(
    host: str, port: int, method: str, path: str, headers: dict[str, str], wait_s: float = 5.0
) -> str:
    """Send a request head declaring a ``HUGE`` JSON body and no body byte; the status line
    answered within ``wait_s`` (empty when none)."""
    lines = [
        f"{method} {path} HTTP/1.1",
        f"Host: {host}:{port}",
        "Content-Type: application/json",
        f"Content-Length: {HUGE}",
    ] + [f"{k}: {v}" for k, v in headers.items()]
    with socket.create_connection((host, port), timeout=wait_s) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        try:
            answer = s.recv(4096).decode("latin-1")
        except TimeoutError:
            return ""
    return answer.split("\r\n", 1)[0]


BODY_ROUTES = sorted(
    (m, p.replace("{analysis_id}", "1").replace("{system_id}", "1").replace("{parameter_set_id}", "1"))
    for (m, p) in NEEDS
    if m in ("POST", "PUT", "PATCH")
)


def test_no_body_is_read_before_authentication(live_server) -> None:  # type: ignore[no-untyped-def]
    host, port, _ = live_server
    for method, path in BODY_ROUTES:
        assert head_only(host, port, method, path, {}).startswith("HTTP/1.1 401"), (method, path)


def test_no_body_is_read_before_the_role_check(live_server) -> None:  # type: ignore[no-untyped-def]
    host, port, headers = live_server
    status = head_only(host, port, "POST", f"{API}/systems", headers["viewer"])
    assert status.startswith("HTTP/1.1 403"), status


def test_an_allowed_caller_over_the_json_limit_gets_413_at_once(live_server) -> None:  # type: ignore[no-untyped-def]
    host, port, headers = live_server
    status = head_only(host, port, "POST", f"{API}/systems", headers["admin"])
    assert status.startswith("HTTP/1.1 413"), status


def test_the_login_takes_a_small_body_only(live_server) -> None:  # type: ignore[no-untyped-def]
    host, port, _ = live_server
    assert head_only(host, port, "POST", f"{API}/auth/login", {}).startswith("HTTP/1.1 413")


def test_a_streamed_body_over_the_limit_is_cut_off(service: Service) -> None:
    limit = service.settings.max_json_bytes

    def chunks() -> Iterator[bytes]:  # no Content-Length: the size shows only while reading
        yield b'{"name": "'
        for _ in range(limit // 2**16 + 2):
            yield b"x" * 2**16
        yield b'"}'

    headers = service.as_("admin") | {"Content-Type": "application/json"}
    r = service.client.post(f"{API}/systems", content=chunks(), headers=headers)
    assert r.status_code == 413
    assert "TIPOVER_MAX_JSON_BYTES" in r.json()["detail"]


def _post_raw(service: Service, body: bytes) -> dict:
    r = service.client.post(
        f"{API}/systems", content=body, headers=service.as_("admin") | {"Content-Type": "application/json"}
    )
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    return r.json()


def test_deep_nesting_is_refused_naming_the_limit_and_place(service: Service) -> None:
    problem = _post_raw(service, b'{"document": ' + b"[" * 100_000 + b"]" * 100_000 + b"}")
    err = problem["errors"][0]
    assert "nested" in problem["detail"] and "64" in problem["detail"]
    assert (err["field"], err["line"], err["column"]) == ("body", 1, 14 + 63)


def test_a_5000_digit_integer_is_refused_naming_it(service: Service) -> None:
    problem = _post_raw(service, b'{\n  "document": {},\n  "warn_alpha_hat": ' + b"7" * 5000 + b"\n}")
    err = problem["errors"][0]
    assert "digits" in problem["detail"]
    assert (err["field"], err["line"], err["column"]) == ("body.warn_alpha_hat", 3, 21)


def test_a_syntax_error_names_line_and_column(service: Service) -> None:
    problem = _post_raw(service, b'{\n  "document": {},\n  "comment": [1, 2,]\n}')
    err = problem["errors"][0]
    assert (err["line"], err["column"]) == (3, 20)
    assert "line 3, column 20" in problem["detail"]


def test_nan_is_not_json(service: Service) -> None:
    problem = _post_raw(service, b'{"document": {}, "warn_alpha_hat": NaN}')
    assert "NaN is not a JSON number in warn_alpha_hat" in problem["detail"]
    assert problem["errors"][0]["column"] == 36
    assert problem["errors"][0]["field"] == "body.warn_alpha_hat"


def test_a_good_document_goes_through_the_gate_unchanged(service: Service) -> None:
    """A valid system document goes through the gate unchanged (the demo preset)."""
    from importlib.resources import files

    doc = json.loads(files("tipover.core.presets").joinpath("roberta_p80_on_lynx.json").read_text())
    r = service.client.post(f"{API}/systems", json={"document": doc}, headers=service.as_("admin"))
    assert r.status_code == 201, r.text
    got = service.client.get(f"{API}/systems/{r.json()['id']}", headers=service.as_("viewer")).json()
    assert got["name"] == doc["name"]
