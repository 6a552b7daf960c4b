"""Property-based fuzzing of every operation in the OpenAPI spec with Schemathesis, in process.

Against the demo data (finished analyses included), on SQLite and on PostgreSQL:

* as an admin (Bearer token): schema-valid and schema-violating inputs, plus edge values for
  every path and query parameter (integers past 64 bits, NUL characters), never give a 5xx,
  never a 401/403, and every 2xx body matches the documented response schema;
* unauthenticated: every operation except the public ones answers 401 (problem+json with
  ``WWW-Authenticate``), for random and for existing records alike.

Bounded and deterministic: ``MAX_EXAMPLES`` per operation and mode, Hypothesis derandomized,
no example database; a failure lists every operation that failed with a curl to reproduce it.
The app runs as a server runs it (see ``as_server``), through Schemathesis' ASGI transport.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from datetime import datetime, timedelta, timezone
from typing import Any
from urllib.parse import quote

import schemathesis
from hypothesis import HealthCheck, Phase, given
from hypothesis import settings as hsettings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.core.failures import FailureGroup
from schemathesis.python import asgi
from schemathesis.specs.openapi.checks import response_schema_conformance
from sqlalchemy import func, select

from tipover.app.models import Analysis, ApiToken, ParameterSet, System, Trajectory, User
from tipover.app.security import create_token

from .conftest import Service, run_worker
from .test_identification_api import post_identification

API = "/api/v1"
MAX_EXAMPLES = 25
PUBLIC = {("GET", f"{API}/health"), ("POST", f"{API}/auth/login")}


def as_server(app: Any) -> Any:
    """The app as a server runs it: an exception after the 500 went out is logged, not raised
    into the client (Starlette's error middleware re-raises it for the test client)."""

    async def served(scope: Any, receive: Any, send: Any) -> None:
        started = False

        async def sent(message: Any) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await app(scope, receive, sent)
        except Exception:
            if not started:
                raise

    return served


def load_schema(svc: Service) -> schemathesis.BaseSchema:
    return schemathesis.openapi.from_asgi(f"{API}/openapi.json", as_server(svc.client.app))


def operations(schema: schemathesis.BaseSchema) -> list[Any]:
    ops = [result.ok() for result in schema.get_all_operations()]
    assert len(ops) >= 28, [op.label for op in ops]
    return ops


def existing_records(svc: Service) -> dict[str, int]:
    """Path parameters that name real demo records (random ids almost never do)."""
    identification_id = post_identification(svc)["id"]  # the demo has none
    with svc.db.session() as s:
        viewer = s.scalar(select(User).where(User.username == "viewer-user"))
        token, _ = create_token(s, viewer, "fuzzed")  # DELETE may revoke this one
        return {
            "system_id": s.scalar(select(func.min(System.id))),
            "revision": 1,
            "revision_id": s.scalar(select(func.min(Analysis.system_revision_id))),
            "parameter_set_id": s.scalar(select(func.min(ParameterSet.id))),
            "trajectory_id": s.scalar(select(func.min(Trajectory.id))),
            "analysis_id": s.scalar(select(func.min(Analysis.id)).where(Analysis.status == "done")),
            "token_id": token.id,
            "identification_id": identification_id,
        }


def strategies(op: Any, mode: GenerationMode, known: dict[str, int]) -> list[Any]:
    """Generated cases; in positive mode also cases that address existing records."""
    out = [op.as_strategy(generation_mode=mode)]
    names = re.findall(r"{(\w+)}", op.path)
    if mode is GenerationMode.POSITIVE and names:
        out.append(op.as_strategy(generation_mode=mode, path_parameters={n: known[n] for n in names}))
    return out


EDGES = {"integer": (2**64, -(2**64), 0), "string": ("a\x00b", "\u00e9" * 300)}


def edge_cases(op: Any, known: dict[str, int]) -> list[Any]:
    """One case per (path or query parameter, edge value of its type): integers beyond 64 bits,
    NUL characters, long non-ASCII text.  Random generation finds these only by luck."""
    base = {n: known[n] for n in re.findall(r"{(\w+)}", op.path)}
    out = []
    for where in ("path_parameters", "query"):
        for p in getattr(op, where):
            schema = p.definition.get("schema", {})
            types = {schema.get("type")} | {s.get("type") for s in schema.get("anyOf", [])}
            for value in (v for t in types & EDGES.keys() for v in EDGES[t]):
                if where == "path_parameters":
                    out.append(op.Case(path_parameters=base | {p.name: value}))
                else:
                    out.append(op.Case(path_parameters=base, query={p.name: value}))
    return out


def fuzz(
    schema: schemathesis.BaseSchema,
    modes: tuple[GenerationMode, ...],
    check: Callable[[Any, Any], list[str]],
    known: dict[str, int],
    prepare: Callable[[Any], bool] = lambda case: True,
    max_examples: int = MAX_EXAMPLES,
) -> dict[str, list[str]]:
    """Run ``check(case, response)`` on generated cases of every operation; the problems found,
    by operation (the first few of each)."""
    found: dict[str, list[str]] = {}
    with asgi.get_client(schema.app) as session:
        for op in operations(schema):
            problems = found.setdefault(op.label, [])
            for case in edge_cases(op, known):
                if prepare(case):
                    response = case.call(session=session)
                    problems += [f"{p}\n  {case.as_curl_command()}" for p in check(case, response)]
            for mode in modes:
                for strategy in strategies(op, mode, known):
                    try:
                        fuzz_operation(strategy, session, prepare, check, problems, max_examples)
                    except Unsatisfiable:  # no invalid input exists for an operation without inputs
                        assert mode is GenerationMode.NEGATIVE, op.label
    return {label: p for label, p in found.items() if p}


def fuzz_operation(
    strategy: Any,
    session: Any,
    prepare: Callable[[Any], bool],
    check: Callable[[Any, Any], list[str]],
    problems: list[str],
    max_examples: int,
) -> None:
    @hsettings(
        max_examples=max_examples,
        derandomize=True,  # the same cases on every run
        database=None,
        deadline=None,
        phases=[Phase.explicit, Phase.generate],  # problems are collected, not shrunk
        suppress_health_check=list(HealthCheck),
    )
    @given(case=strategy)
    def run(case: Any) -> None:
        if len(problems) >= 3 or not prepare(case):
            return
        response = case.call(session=session)
        for p in check(case, response):
            problems.append(f"{p}\n  {case.as_curl_command()}\n  -> {response.text[:300]}")

    run()


def report(found: dict[str, list[str]]) -> str:
    return "\n\n".join(f"{label}:\n" + "\n".join(p) for label, p in found.items())


def test_fuzz_as_admin_no_server_errors_and_documented_bodies(demo):
    run_worker(demo, jobs=4)  # finished analyses: timelines and reviews have something to show
    admin = demo.as_("admin")
    with demo.db.session() as s:
        own_token = s.scalar(select(ApiToken.id).where(ApiToken.name == "test admin"))

    def prepare(case: Any) -> bool:
        if case.path_parameters and case.path_parameters.get("token_id") == own_token:
            return False  # revoking the run's own credential would turn the rest into 401s
        if isinstance(case.query, dict) and "wait" in case.query:
            case.query["wait"] = 0  # no worker runs here: ?wait=300 would just sleep
        case.headers = {**(case.headers or {}), **admin}
        return True

    def check(case: Any, response: Any) -> list[str]:
        mode = case.meta.generation.mode.value if case.meta else "edge value"
        out = []
        if response.status_code in (401, 403) and (case.method.upper(), case.path) not in PUBLIC:
            out.append(f"admin refused with {response.status_code} ({mode})")
        # the documented bodies are the 2xx ones (errors are problem+json, see the report)
        ok = 200 <= response.status_code < 300
        for fn in [not_a_server_error, *([response_schema_conformance] if ok else [])]:
            try:
                case.validate_response(response, checks=[fn])
            except FailureGroup as e:
                out.append(f"{fn.__name__} ({mode}): {e.exceptions[0].title}")
        return out

    modes = (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)
    found = fuzz(load_schema(demo), modes, check, existing_records(demo), prepare)
    assert not found, report(found)
    # the run stayed authenticated to the end
    assert demo.client.get(f"{API}/me", headers=admin).status_code == 200


def test_fuzz_unauthenticated_everything_but_public_is_401(demo):
    schema = load_schema(demo)

    def prepare(case: Any) -> bool:
        if case.headers:
            case.headers.pop("Authorization", None)
        return True

    def check(case: Any, response: Any) -> list[str]:
        if response.status_code >= 500:
            return [f"server error {response.status_code}"]
        if (case.method.upper(), case.path) in PUBLIC:
            return []
        headers = {k.lower(): v[0] for k, v in response.headers.items()}  # name -> [values]
        if (
            response.status_code == 401
            and headers.get("content-type", "").startswith("application/problem+json")
            and headers.get("www-authenticate") == "Bearer"
        ):
            return []
        return [f"expected 401 problem+json with WWW-Authenticate, got {response.status_code}"]

    run_worker(demo, jobs=4)  # real records in the path must not change the answer either
    known = existing_records(demo)
    found = fuzz(schema, (GenerationMode.POSITIVE,), check, known, prepare, max_examples=10)
    assert not found, report(found)
    assert {(op.method.upper(), op.path) for op in operations(schema)} >= PUBLIC


def test_inputs_the_fuzzing_found_are_4xx(demo, db_kind):
    """Regression cases for what the runs above found (and their neighbours), deterministic."""
    run_worker(demo, jobs=4)
    c, admin, op = demo.client, demo.as_("admin"), demo.as_("operator")
    big, bigint = 2**64, 2**63 - 1
    # ids beyond BIGINT (SQLite and psycopg overflowed: 500) and non-positive ids are 422
    for url in (
        f"{API}/systems/{big}",
        f"{API}/analyses/{-big}",
        f"{API}/trajectories/0/original",
        f"{API}/parameter-sets/{bigint + 1}",
        f"{API}/systems/1/revisions/{2**31}",  # an INTEGER column on PostgreSQL
        f"{API}/analyses?system_id={big}",
        f"{API}/analyses?trajectory_id={big}",
        f"{API}/parameter-sets?system_id={big}",
    ):
        r = c.get(url, headers=admin)
        assert r.status_code == 422 and r.json()["status"] == 422, (url, r.text)
    for url in (f"{API}/systems/{bigint}", f"{API}/systems/1/revisions/{2**31 - 1}"):
        assert c.get(url, headers=admin).status_code == 404, url  # the largest ids are fine
    assert c.delete(f"{API}/tokens/{big}", headers=admin).status_code == 422
    for url, body in (
        (f"{API}/analyses", {"trajectory_id": big}),
        (f"{API}/analyses", {"trajectory_id": 1, "parameter_set_id": big}),
        (f"{API}/tokens", {"name": "x", "user_id": big}),
        (f"{API}/parameter-sets/1/revisions", {"document": {}, "reanalyze_trajectory_ids": [big]}),
    ):
        r = c.post(url, json=body, headers=admin)
        assert r.status_code == 422, (url, body, r.text)

    # non-finite numbers (Python's JSON reader accepts NaN/Infinity; PostgreSQL's json does not)
    for raw in (
        b'{"trajectory_id": 1, "options": {"nominal": Infinity}}',
        b'{"trajectory_id": 1, "options": {"nominal": NaN}}',
    ):
        r = c.post(f"{API}/analyses", content=raw, headers=admin | {"content-type": "application/json"})
        assert r.status_code == 422, r.text
    doc = c.get(f"{API}/systems/1", headers=admin).json()["latest"]["document"]
    raw = json.dumps({"document": doc, "warn_alpha_hat": float("nan")}).encode()
    r = c.post(
        f"{API}/systems/1/revisions", content=raw, headers=admin | {"content-type": "application/json"}
    )
    assert r.status_code == 422 and "warn_alpha_hat" in r.text

    # NUL characters: PostgreSQL refuses them in text (was 500, now 422); SQLite stores them
    csv = c.get(f"{API}/trajectories/1/original", headers=admin).content
    for method, url, kw, who in (
        ("POST", f"{API}/tokens", {"json": {"name": "a\x00b"}}, admin),
        ("POST", f"{API}/analyses/1/reviews", {"json": {"decision": "approved", "comment": "a\x00b"}}, op),
        ("POST", f"{API}/auth/login", {"json": {"username": "a\x00b", "password": "x"}}, {}),
        ("GET", f"{API}/trajectories?name=a%00b", {}, admin),
        (
            "POST",
            f"{API}/trajectories?name=a%00b.csv",
            {"files": {"file": ("t.csv", csv, "text/csv")}},
            admin,
        ),
    ):
        r = c.request(method, url, headers=who, **kw)
        assert r.status_code < 500, (url, r.text)
        if db_kind == "postgres":
            assert r.status_code == 422 and "NUL" in r.json()["detail"], (url, r.text)

    # timestamps carry their offset on every database, and filters honour the offset
    created = datetime.fromisoformat(c.get(f"{API}/trajectories/1", headers=admin).json()["created_at"])
    assert created.utcoffset() == timedelta(0)
    for hours in (-5, 0, 5):
        tz = timezone(timedelta(hours=hours))
        since = quote((created - timedelta(minutes=5)).astimezone(tz).isoformat())
        until = quote((created + timedelta(minutes=5)).astimezone(tz).isoformat())
        for path in ("trajectories", "analyses"):
            page = c.get(f"{API}/{path}?created_after={since}&created_before={until}", headers=admin).json()
            assert page["total"] >= 1, (path, hours)
    r = c.get(f"{API}/analyses?created_after=0001-01-01T00:00:00%2B05:00", headers=admin)
    assert r.status_code == 422  # before year 1 in UTC
