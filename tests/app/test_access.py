"""Who may call what: every route of the app against every role, and the browser-session flow.

The route list comes from the app itself (``app.routes``, including routes hidden from the
OpenAPI spec), so a new route is checked as soon as it exists: a GET needs ``read`` unless the
table says otherwise, and any other method must be classified in ``NEEDS`` or the test fails.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

import fastapi.routing
import pytest
from sqlalchemy import func, select, update

from tipover.app.models import (
    Analysis,
    ApiToken,
    BrowserSession,
    ParameterSet,
    System,
    Trajectory,
    User,
    utcnow,
)
from tipover.app.security import CSRF_HEADER, PERMISSIONS, SESSION_COOKIE, create_login_link, create_token
from tipover.app.web.routes import PAGES

from .conftest import ROLES, Service, run_worker
from .test_identification_api import identification_request, post_identification

API = "/api/v1"
PROBLEM = "application/problem+json"

# Routes anyone may call.  The login endpoints are public by design (they are how one gets a
# credential); the docs and the spec are public so tools can read them.
PUBLIC = {
    ("GET", f"{API}/health"),
    ("GET", f"{API}/openapi.json"),
    ("GET", f"{API}/docs"),
    ("POST", f"{API}/auth/login"),
    ("GET", "/login/{token}"),
    # the dashboard's HTML shell (no data in it; its script asks the API, which needs a login)
    *(("GET", page) for page in PAGES),
}
ANY_USER = "authenticated"  # any logged-in user, whatever the role (acts on their own things)
NEEDS: dict[tuple[str, str], str | tuple[str, ...]] = {
    ("POST", f"{API}/trajectories"): "run",
    ("POST", f"{API}/analyses"): "run",
    ("POST", f"{API}/advice"): ("run", "review"),
    ("POST", f"{API}/analyses/{{analysis_id}}/reviews"): "review",
    ("POST", f"{API}/systems"): "admin",
    ("POST", f"{API}/systems/{{system_id}}/revisions"): "admin",
    ("POST", f"{API}/systems/package"): "admin",
    ("POST", f"{API}/systems/{{system_id}}/revisions/package"): "admin",
    ("POST", f"{API}/parameter-sets"): "admin",
    ("POST", f"{API}/parameter-sets/{{parameter_set_id}}/revisions"): "admin",
    ("POST", f"{API}/identifications"): "admin",
    ("GET", f"{API}/users"): "admin",
    ("POST", f"{API}/users"): "admin",
    ("GET", f"{API}/me"): ANY_USER,
    ("POST", f"{API}/auth/logout"): ANY_USER,
    ("GET", f"{API}/tokens"): ANY_USER,
    # with a token only admins mint tokens; other roles mint their own, expiring ones from a
    # browser session (tests/app/test_accounts_security.py)
    ("POST", f"{API}/tokens"): "admin",
    ("DELETE", f"{API}/tokens/{{token_id}}"): ANY_USER,
}


def needed(method: str, path: str) -> str | tuple[str, ...] | None:
    """The permission a route needs (None: public)."""
    if (method, path) in PUBLIC:
        return None
    if (method, path) in NEEDS:
        return NEEDS[(method, path)]
    if method == "GET":
        return "read"
    raise AssertionError(f"{method} {path} is not classified: add it to NEEDS in {__file__}")


def allowed(role: str, permission: str | tuple[str, ...]) -> bool:
    """``permission``: one, or a tuple of which any one suffices."""
    if isinstance(permission, tuple):
        return any(allowed(role, p) for p in permission)
    return permission == ANY_USER or permission in PERMISSIONS[role]


def app_routes(app: Any) -> list[tuple[str, str]]:
    """(method, path template) of every HTTP route the app serves."""
    flatten = getattr(fastapi.routing, "iter_route_contexts", None)  # FastAPI >= 0.16x nests routers
    routes = flatten(app.routes) if flatten else app.routes
    out = set()
    for r in routes:
        methods, path = getattr(r, "methods", None), getattr(r, "path", None)
        if methods and path:
            out |= {(m, path) for m in methods - {"HEAD", "OPTIONS"}}
    return sorted(out, key=lambda mp: (mp[1], mp[0]))


def is_problem(r: Any, status: int) -> bool:
    return (
        r.status_code == status
        and r.headers.get("content-type", "").startswith(PROBLEM)
        and r.json().get("status") == status
    )


# ---------------------------------------------------------------------------------------------
# Real inputs for each route, built from the demo records


@dataclass
class Env:
    svc: Service
    ids: dict[str, int]
    csv: bytes
    system_doc: dict[str, Any]
    params_doc: dict[str, Any]
    login: dict[str, str]
    counter: Iterator[int] = field(default_factory=itertools.count)

    def fresh_token_id(self, role: str) -> int:
        with self.svc.db.session() as s:
            u = s.scalar(select(User).where(User.username == f"{role}-user"))
            tok, _ = create_token(s, u, f"to revoke {next(self.counter)}")
            return tok.id

    def fresh_login_link(self) -> str:
        with self.svc.db.session() as s:
            u = s.scalar(select(User).where(User.username == "viewer-user"))
            return create_login_link(s, u)


def make_env(svc: Service) -> Env:
    c, admin = svc.client, svc.as_("admin")
    run_worker(svc, jobs=4)  # the demo analyses finish, so reviews and timelines exist
    with svc.db.session() as s:
        ids = {
            "system_id": s.scalar(select(func.min(System.id))),
            "parameter_set_id": s.scalar(select(func.min(ParameterSet.id))),
            "trajectory_id": s.scalar(select(func.min(Trajectory.id))),
            "analysis_id": s.scalar(select(func.min(Analysis.id)).where(Analysis.status == "done")),
        }
    assert all(ids.values()), ids
    ids["revision"] = 1
    with svc.db.session() as s:  # revision rows by their own id (what analyses point at)
        ids["revision_id"] = s.scalar(select(func.min(Analysis.system_revision_id)))
    ids["identification_id"] = post_identification(svc)["id"]  # the demo has none
    system = c.get(f"{API}/systems/{ids['system_id']}", headers=admin).json()
    params = c.get(f"{API}/parameter-sets/{ids['parameter_set_id']}", headers=admin).json()
    csv = c.get(f"{API}/trajectories/{ids['trajectory_id']}/original", headers=admin).content
    login = {"username": "pw-user", "password": "a long password"}
    r = c.post(f"{API}/users", json=login | {"role": "viewer"}, headers=admin)
    assert r.status_code == 201, r.text
    return Env(svc, ids, csv, system["latest"]["document"], params["latest"]["document"], login)


def package_upload() -> dict[str, Any]:
    """A small robot description package (a cart URDF with four wheels and a 3-joint arm)."""
    import io
    import tarfile

    from tests.core.test_urdf_import_errors import CART, CONTACTS

    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        info = tarfile.TarInfo("cart/robot.urdf")
        info.size = len(CART.encode())
        tar.addfile(info, io.BytesIO(CART.encode()))
    return {
        "files": {"file": ("cart.tar.gz", buf.getvalue(), "application/gzip")},
        "data": {"contacts": CONTACTS},
    }


Body = Callable[[Env, str], dict[str, Any]]
BODIES: dict[tuple[str, str], Body] = {
    ("POST", f"{API}/systems/package"): lambda e, _: package_upload(),
    ("POST", f"{API}/systems/{{system_id}}/revisions/package"): lambda e, _: package_upload(),
    ("POST", f"{API}/systems"): lambda e, _: {"json": {"document": e.system_doc}},
    ("POST", f"{API}/systems/{{system_id}}/revisions"): lambda e, _: {"json": {"document": e.system_doc}},
    ("POST", f"{API}/parameter-sets"): lambda e, _: {
        "json": {"system_id": e.ids["system_id"], "document": e.params_doc}
    },
    ("POST", f"{API}/parameter-sets/{{parameter_set_id}}/revisions"): lambda e, _: {
        "json": {"document": e.params_doc}
    },
    ("POST", f"{API}/trajectories"): lambda e, _: {"files": {"file": ("t.csv", e.csv, "text/csv")}},
    ("POST", f"{API}/identifications"): lambda e, _: identification_request(),
    ("POST", f"{API}/analyses"): lambda e, _: {"json": {"trajectory_id": e.ids["trajectory_id"]}},
    ("POST", f"{API}/advice"): lambda e, _: {"json": {"trajectory_id": e.ids["trajectory_id"]}},
    ("POST", f"{API}/analyses/{{analysis_id}}/reviews"): lambda e, _: {
        "json": {"decision": "approved", "comment": "checked"}  # a flagged one needs a comment
    },
    ("POST", f"{API}/users"): lambda e, role: {
        "json": {"username": f"new-{role}-{next(e.counter)}", "role": "viewer"}
    },
    ("POST", f"{API}/tokens"): lambda e, _: {"json": {"name": "matrix"}},
    ("POST", f"{API}/auth/login"): lambda e, _: {"json": e.login},
}


def request_for(env: Env, method: str, path: str, role: str) -> tuple[str, dict[str, Any]]:
    """A URL with real path parameters and a valid body for ``role`` calling the route."""
    params = dict(env.ids)
    params["token_id"] = env.fresh_token_id(role if role in ROLES else "admin") if "{token_id}" in path else 0
    params["token"] = env.fresh_login_link() if "{token}" in path else ""
    url = path.format(**params)
    body = BODIES.get((method, path))
    return url, (body(env, role) if body else {})


def send(svc: Service, method: str, url: str, headers: dict[str, str], kw: dict[str, Any]) -> Any:
    svc.client.cookies.clear()  # the login routes set a cookie; no request may reuse it
    r = svc.client.request(method, url, headers=headers, follow_redirects=False, **kw)
    svc.client.cookies.clear()
    return r


# ---------------------------------------------------------------------------------------------


def test_every_route_is_classified_and_in_the_spec(service):
    app = service.client.app
    routes = app_routes(app)
    spec = service.client.get(f"{API}/openapi.json").json()
    in_spec = {(m.upper(), p) for p, ops in spec["paths"].items() for m in ops}
    assert in_spec <= set(routes), in_spec - set(routes)  # the route walk misses nothing
    assert len(routes) >= 30
    for method, path in routes:
        needed(method, path)  # raises for an unclassified state-changing route
    assert {k for k in NEEDS if k not in routes} == set(), "NEEDS names routes that are gone"


def test_route_permission_matrix(demo):
    """Unauthenticated -> 401 (problem+json, WWW-Authenticate); a bad token -> 401; a role
    without the permission -> 403; a role with it -> neither (and public routes answer < 400)."""
    env = make_env(demo)
    problems: list[str] = []
    headers = {"anonymous": {}, "bad token": {"Authorization": "Bearer tpv_not-a-real-token"}}
    headers |= {role: demo.as_(role) for role in ROLES}
    for method, path in app_routes(demo.client.app):
        perm = needed(method, path)
        for who, hdrs in headers.items():
            url, kw = request_for(env, method, path, who)
            r = send(demo, method, url, hdrs, kw)
            got = f"{method} {url} as {who}: {r.status_code} {r.text[:200]}"
            if perm is None:
                if r.status_code >= 400:
                    problems.append(f"public route refused: {got}")
            elif who in ("anonymous", "bad token"):
                if not (is_problem(r, 401) and r.headers.get("www-authenticate", "").startswith("Bearer")):
                    problems.append(f"expected 401 problem+json with WWW-Authenticate: {got}")
            elif allowed(who, perm):
                if r.status_code in (401, 403) or r.status_code >= 500:
                    problems.append(f"expected allowed ({perm}): {got}")
            elif not is_problem(r, 403):
                problems.append(f"expected 403 problem+json (needs {perm}): {got}")
    assert not problems, "\n".join(problems)


def test_allowed_roles_really_succeed(demo):
    """Spot check that 'allowed' above means success, not merely a 4xx past the auth check."""
    env = make_env(demo)
    expect = {
        ("POST", f"{API}/trajectories", "editor"): 201,
        ("POST", f"{API}/analyses", "editor"): 202,
        ("POST", f"{API}/analyses/{{analysis_id}}/reviews", "operator"): 201,
        ("POST", f"{API}/systems", "admin"): 201,
        ("POST", f"{API}/systems/{{system_id}}/revisions", "admin"): 201,
        ("POST", f"{API}/parameter-sets", "admin"): 201,
        ("POST", f"{API}/parameter-sets/{{parameter_set_id}}/revisions", "admin"): 201,
        ("POST", f"{API}/users", "admin"): 201,
        ("GET", f"{API}/users", "admin"): 200,
        ("POST", f"{API}/tokens", "admin"): 201,
        ("DELETE", f"{API}/tokens/{{token_id}}", "viewer"): 204,
        ("GET", f"{API}/analyses/{{analysis_id}}/timeline", "viewer"): 200,
        ("GET", f"{API}/systems/{{system_id}}/revisions/{{revision}}", "viewer"): 200,
        ("GET", f"{API}/trajectories/{{trajectory_id}}/original", "viewer"): 200,
        # last: a package revision turns the demo system into the cart
        ("POST", f"{API}/systems/package", "admin"): 201,
        ("POST", f"{API}/systems/{{system_id}}/revisions/package", "admin"): 201,
    }
    for (method, path, role), code in expect.items():
        url, kw = request_for(env, method, path, role)
        r = send(demo, method, url, demo.as_(role), kw)
        assert r.status_code == code, (method, url, role, r.status_code, r.text[:300])


# ---------------------------------------------------------------------------------------------
# Tokens


def test_tokens_are_per_user_and_revocation_is_immediate(service):
    c = service.client
    viewer, editor, admin = service.as_("viewer"), service.as_("editor"), service.as_("admin")
    viewer_id = c.get(f"{API}/me", headers=viewer).json()["id"]
    r = c.post(f"{API}/tokens", json={"name": "laptop", "user_id": viewer_id}, headers=admin)
    assert r.status_code == 201
    tok = r.json()
    mine = {"Authorization": f"Bearer {tok['token']}"}
    assert tok["token"].startswith(tok["prefix"])
    assert c.get(f"{API}/me", headers=mine).json()["username"] == "viewer-user"

    # others see only their own tokens and cannot revoke (or learn about) someone else's
    assert tok["id"] not in [t["id"] for t in c.get(f"{API}/tokens", headers=editor).json()]
    assert tok["id"] in [t["id"] for t in c.get(f"{API}/tokens", headers=viewer).json()]
    assert tok["id"] in [t["id"] for t in c.get(f"{API}/tokens", headers=admin).json()]
    assert is_problem(c.delete(f"{API}/tokens/{tok['id']}", headers=editor), 404)
    assert "token" not in c.get(f"{API}/tokens", headers=viewer).json()[0]  # plain text shown once

    # only an admin makes tokens for another user
    other = c.get(f"{API}/me", headers=editor).json()["id"]
    assert is_problem(c.post(f"{API}/tokens", json={"name": "x", "user_id": other}, headers=viewer), 403)
    r = c.post(f"{API}/tokens", json={"name": "for editor", "user_id": other}, headers=admin)
    assert r.status_code == 201 and r.json()["user_id"] == other
    assert c.get(f"{API}/me", headers={"Authorization": f"Bearer {r.json()['token']}"}).json()["id"] == other

    # revoked -> 401 at once, on every kind of request
    assert c.delete(f"{API}/tokens/{tok['id']}", headers=mine).status_code == 204
    for method, url in (("GET", f"{API}/me"), ("GET", f"{API}/systems"), ("POST", f"{API}/tokens")):
        r = c.request(method, url, headers=mine, json={"name": "again"})
        assert is_problem(r, 401) and r.headers["www-authenticate"] == "Bearer", (url, r.text)
    assert c.delete(f"{API}/tokens/{tok['id']}", headers=viewer).status_code == 204  # idempotent
    assert c.get(f"{API}/me", headers=viewer).status_code == 200  # the viewer's other token still works


@pytest.mark.parametrize(
    "authorization",
    ["Basic dXNlcjpwdw==", "Bearer", "Bearer ", "Token tpv_x", "bearer tpv_unknown", "tpv_x"],
)
def test_malformed_authorization_is_401(service, authorization):
    r = service.client.get(f"{API}/me", headers={"Authorization": authorization})
    assert is_problem(r, 401) and r.headers["www-authenticate"] == "Bearer"


def test_disabled_user_is_locked_out(service):
    """Also once the token was verified: a checked token is trusted for the token cache's
    time (app.security.TOKEN_CACHE_S, shortened here), then asked about again."""
    import time

    c, viewer = service.client, service.as_("viewer")
    assert c.get(f"{API}/me", headers=viewer).status_code == 200
    c.app.state.tokens.ttl_s = 0.2
    with service.db.session() as s:
        s.execute(update(User).where(User.username == "viewer-user").values(disabled=True))
    time.sleep(0.3)
    assert is_problem(c.get(f"{API}/me", headers=viewer), 401)


# ---------------------------------------------------------------------------------------------
# Browser sessions (both databases)


def login(service: Service, username: str, password: str) -> tuple[str, str]:
    """Log in; returns (session cookie value, CSRF token).  Leaves the client's jar empty."""
    c = service.client
    c.cookies.clear()
    r = c.post(f"{API}/auth/login", json={"username": username, "password": password})
    assert r.status_code == 200, r.text
    set_cookie = r.headers["set-cookie"]
    assert set_cookie.startswith(f"{SESSION_COOKIE}=")
    assert "httponly" in set_cookie.lower() and "samesite=lax" in set_cookie.lower()
    cookie = r.cookies[SESSION_COOKIE]
    c.cookies.clear()
    return cookie, r.json()["csrf_token"]


def test_cookie_session_needs_csrf_and_logout_ends_it(demo):
    c, admin = demo.client, demo.as_("admin")
    r = c.post(
        f"{API}/users", json={"username": "alice", "role": "editor", "password": "s3cret-pass"}, headers=admin
    )
    assert r.status_code == 201 and "password" not in r.json() and "password_hash" not in r.json()
    assert is_problem(
        c.post(f"{API}/users", json={"username": "alice", "role": "viewer"}, headers=admin), 409
    )

    # wrong password / unknown user / a user without a password: all the same 401
    for creds in (
        {"username": "alice", "password": "wrong"},
        {"username": "nobody", "password": "s3cret-pass"},
        {"username": "viewer-user", "password": ""},
    ):
        r = c.post(f"{API}/auth/login", json=creds)
        assert is_problem(r, 401) and "www-authenticate" in r.headers, creds
        assert SESSION_COOKIE not in r.cookies

    cookie, csrf = login(demo, "alice", "s3cret-pass")
    jar = {"Cookie": f"{SESSION_COOKIE}={cookie}"}
    me = c.get(f"{API}/me", headers=jar).json()
    assert me["username"] == "alice" and me["role"] == "editor" and me["csrf_token"] == csrf
    assert c.get(f"{API}/trajectories", headers=jar).status_code == 200  # safe methods: no CSRF needed

    body = {"trajectory_id": 1}
    for bad in ({}, {CSRF_HEADER: ""}, {CSRF_HEADER: "wrong"}, {CSRF_HEADER: csrf + "x"}):
        r = c.post(f"{API}/analyses", json=body, headers=jar | bad)
        assert is_problem(r, 403) and CSRF_HEADER in r.json()["detail"], (bad, r.text)
    assert c.get(f"{API}/analyses?limit=500", headers=jar).json()["total"] == 4  # nothing was queued
    ok = jar | {CSRF_HEADER: csrf}
    assert c.post(f"{API}/analyses", json=body, headers=ok).status_code == 202
    assert c.post(f"{API}/tokens", json={"name": "from browser"}, headers=ok).status_code == 201
    assert is_problem(c.delete(f"{API}/tokens/1", headers=jar), 403)  # DELETE needs it as well
    # the role still applies to a session: an editor is not an admin
    assert is_problem(c.post(f"{API}/users", json={"username": "x", "role": "admin"}, headers=ok), 403)
    # another session's CSRF token does not fit this session
    cookie2, csrf2 = login(demo, "alice", "s3cret-pass")
    assert cookie2 != cookie and csrf2 != csrf
    assert is_problem(c.post(f"{API}/analyses", json=body, headers=jar | {CSRF_HEADER: csrf2}), 403)

    # logout is state-changing: CSRF first, then the session is gone for good
    assert is_problem(c.post(f"{API}/auth/logout", headers=jar), 403)
    r = c.post(f"{API}/auth/logout", headers=ok)
    assert r.status_code == 204 and f'{SESSION_COOKIE}=""' in r.headers["set-cookie"]
    c.cookies.clear()
    for method, url in (("GET", f"{API}/me"), ("POST", f"{API}/analyses")):
        r = c.request(method, url, json=body, headers=ok)
        assert is_problem(r, 401) and r.headers["www-authenticate"] == "Bearer", (url, r.text)
    # the second session of the same user is untouched
    assert c.get(f"{API}/me", headers={"Cookie": f"{SESSION_COOKIE}={cookie2}"}).status_code == 200


def test_expired_session_is_401(demo):
    c, admin = demo.client, demo.as_("admin")
    c.post(
        f"{API}/users", json={"username": "bob", "role": "viewer", "password": "bob-password"}, headers=admin
    )
    cookie, _ = login(demo, "bob", "bob-password")
    jar = {"Cookie": f"{SESSION_COOKIE}={cookie}"}
    assert c.get(f"{API}/me", headers=jar).status_code == 200
    with demo.db.session() as s:
        s.execute(update(BrowserSession).values(expires_at=utcnow() - timedelta(seconds=1)))
    assert is_problem(c.get(f"{API}/me", headers=jar), 401)
    assert is_problem(c.get(f"{API}/me", headers={"Cookie": f"{SESSION_COOKIE}=forged"}), 401)


def test_login_link_works_once(demo):
    c = demo.client
    with demo.db.session() as s:
        user = s.scalar(select(User).where(User.username == "operator-user"))
        link = create_login_link(s, user)
        expired = create_login_link(s, user, minutes=-1)
    c.cookies.clear()
    r = c.get(f"/login/{link}", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/"
    cookie = r.cookies[SESSION_COOKIE]
    c.cookies.clear()
    me = c.get(f"{API}/me", headers={"Cookie": f"{SESSION_COOKIE}={cookie}"}).json()
    assert me["username"] == "operator-user" and me["csrf_token"]

    again = c.get(f"/login/{link}", follow_redirects=False)
    assert is_problem(again, 401) and "www-authenticate" in again.headers
    assert SESSION_COOKIE not in again.cookies
    for bad in (expired, "not-a-link"):
        assert is_problem(c.get(f"/login/{bad}", follow_redirects=False), 401)
    c.cookies.clear()
    # a revoked API token is stored but dead; the link's session is independent of tokens
    with demo.db.session() as s:
        s.execute(update(ApiToken).values(revoked_at=utcnow()))
    assert c.get(f"{API}/me", headers={"Cookie": f"{SESSION_COOKIE}={cookie}"}).status_code == 200
    assert is_problem(c.get(f"{API}/me", headers=demo.as_("operator")), 401)


def test_token_last_use_is_recorded_at_most_every_few_minutes(service):
    from datetime import timedelta

    from sqlalchemy import update

    from tipover.app.models import ApiToken, utcnow
    from tipover.app.security import TOUCH_EVERY

    c, h = service.client, service.as_("viewer")
    assert c.get("/api/v1/me", headers=h).status_code == 200
    toks = c.get("/api/v1/tokens", headers=h).json()
    first = toks[0]["last_used_at"]
    assert first is not None
    c.get("/api/v1/me", headers=h)
    assert c.get("/api/v1/tokens", headers=h).json()[0]["last_used_at"] == first  # not rewritten
    with service.db.session() as s:  # pretend the last use was long ago
        s.execute(update(ApiToken).values(last_used_at=utcnow() - TOUCH_EVERY - timedelta(seconds=1)))
    c.app.state.tokens.clear()  # as once the token cache's time (TOKEN_CACHE_S) has passed
    c.get("/api/v1/me", headers=h)
    assert c.get("/api/v1/tokens", headers=h).json()[0]["last_used_at"] > first
