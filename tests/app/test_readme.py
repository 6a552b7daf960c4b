"""The README names only routes the service has: every ``METHOD /path`` of its REST table is a
route of the API (under ``/api/v1``), and every ``/api/v1/...`` path anywhere in it answers.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from tipover.app.db import upgrade
from tipover.app.main import create_app

from .conftest import make_settings

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()
API = "/api/v1"


def optional_variants(path: str) -> list[str]:
    """``/a[/{id}[/b]]`` -> ``/a``, ``/a/{id}``, ``/a/{id}/b``."""
    m = re.search(r"\[([^\[\]]*)\]", path)
    if m is None:
        return [path]
    return [
        *optional_variants(path[: m.start()] + path[m.end() :]),
        *optional_variants(path[: m.start()] + m[1] + path[m.end() :]),
    ]


def shape(path: str) -> str:
    """Parameter names do not matter: ``/analyses/{id}`` is ``/analyses/{analysis_id}``."""
    return re.sub(r"\{[^}]*\}", "{}", path)


def table_routes() -> list[tuple[str, str]]:
    """(METHOD, /api/v1/path) of every route named in the README's REST table."""
    start = README.index("| route (after `/api/v1`)")
    table = README[start : README.index("\n\n", start)]
    out = []
    for row in table.splitlines()[2:]:
        cell = row.split(" | ")[0]
        for code in re.findall(r"`([^`]+)`", cell):
            methods, path = code.split(" ", 1)
            path = re.sub(r"\[?\?.*$", "", path.replace("\\|", "|"))  # the query
            for variant in optional_variants(path):
                full = variant if variant.startswith(API) else API + variant
                out += [(m, shape(full)) for m in methods.split("/")]
    return out


@pytest.fixture
def client(tmp_path, request) -> Iterator[TestClient]:  # type: ignore[no-untyped-def]
    settings = make_settings("sqlite", tmp_path, request)
    upgrade(settings)
    app = create_app(settings)
    with TestClient(app) as c:
        yield c
    app.state.db.engine.dispose()


def test_every_route_in_the_readme_table_exists(client):
    spec = client.get(f"{API}/openapi.json").json()
    routes = {(m.upper(), shape(p)) for p, ops in spec["paths"].items() for m in ops}
    named = table_routes()
    assert len(named) > 40 and ("GET", f"{API}/health") in named
    assert sorted(set(named) - routes) == []


def test_every_api_path_in_the_readme_answers(client):
    spec = client.get(f"{API}/openapi.json").json()
    shapes = {shape(p) for p in spec["paths"]}
    paths = set(re.findall(r"/api/v1/[\w\-/{}.]*[\w}]", README))
    assert f"{API}/health" in paths
    for path in sorted(paths):
        if "{" in path:
            assert shape(path) in shapes, path
        else:
            assert client.get(path, follow_redirects=False).status_code != 404, path
