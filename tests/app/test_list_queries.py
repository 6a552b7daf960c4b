"""List routes for people: search by name (``q``), sortable columns (``sort=field`` /
``-field``, an allow-list; NULLs last both ways, ties by id), paging; on SQLite and PostgreSQL.
Every order is checked against Python's sort of the same rows."""

from __future__ import annotations

from typing import Any

import pytest

from .conftest import run_worker
from .test_api import csv_bytes

API = "/api/v1"
NAMES = ["b-ramp.csv", "Alpha.csv", "c_slow.csv", "alpha-2.csv", "zeta.csv"]


def python_order(rows: list[dict[str, Any]], field: str, desc: bool) -> list[int]:
    """The ids in the order the API promises: by ``field`` (code-point order for text),
    NULLs last in both directions, ties by id ascending."""
    by_id = sorted(rows, key=lambda r: r["id"])
    present = sorted((r for r in by_id if r[field] is not None), key=lambda r: r[field], reverse=desc)
    return [r["id"] for r in present] + [r["id"] for r in by_id if r[field] is None]


def all_pages(c, url: str, headers: dict[str, str], limit: int = 2) -> list[dict[str, Any]]:  # type: ignore[no-untyped-def]
    """Every item of a list route, read ``limit`` at a time: paging must neither lose nor repeat."""
    items: list[dict[str, Any]] = []
    sep = "&" if "?" in url else "?"
    while True:
        r = c.get(f"{url}{sep}limit={limit}&offset={len(items)}", headers=headers)
        assert r.status_code == 200, r.text
        page = r.json()
        items += page["items"]
        if len(items) >= page["total"] or not page["items"]:
            assert len(items) == page["total"]
            return items


@pytest.fixture
def rows(demo):  # type: ignore[no-untyped-def]
    """The demo plus five named uploads, each analysed; some analyses reviewed."""
    c, ed = demo.client, demo.as_("editor")
    for i, name in enumerate(NAMES):
        r = c.post(
            f"{API}/trajectories",
            files={"file": (name, csv_bytes(T=0.2 + 0.05 * i), "text/csv")},
            headers=ed,
        )
        assert r.status_code == 201, r.text
        c.post(f"{API}/analyses", json={"trajectory_id": r.json()["id"]}, headers=ed).raise_for_status()
    run_worker(demo, jobs=6)  # the rest stay queued: min α̂ NULL, sorted last
    pending = c.get(f"{API}/analyses?review_state=pending&limit=500", headers=ed).json()["items"]
    assert len(pending) >= 3
    for k, a in enumerate(pending[:3]):
        who = demo.as_("operator") if k % 2 == 0 else demo.as_("admin")
        decision = ["rejected", "changes_requested", "approved"][k]
        c.post(
            f"{API}/analyses/{a['id']}/reviews",
            json={"decision": decision, "comment": f"look at edge e{k + 1}"},
            headers=who,
        ).raise_for_status()
    return demo


def test_trajectories_search_sort_and_paging(rows):
    c, h = rows.client, rows.as_("viewer")
    every = all_pages(c, f"{API}/trajectories", h)
    assert [t["id"] for t in every] == sorted((t["id"] for t in every), reverse=True)  # default: newest
    # search: case-insensitive part of the name; the old case-sensitive `name` filter still works
    found = c.get(f"{API}/trajectories?q=ALPHA", headers=h).json()
    assert sorted(t["name"] for t in found["items"]) == ["Alpha.csv", "alpha-2.csv"] and found["total"] == 2
    old = c.get(f"{API}/trajectories?name=Alpha", headers=h).json()["items"]
    assert "Alpha.csv" in [t["name"] for t in old] and "zeta.csv" not in [t["name"] for t in old]
    for field in ("name", "n_samples", "duration_s", "created_at", "id"):
        for desc in (False, True):
            got = all_pages(c, f"{API}/trajectories?sort={'-' if desc else ''}{field}", h)
            assert [t["id"] for t in got] == python_order(every, field, desc), (field, desc)
    # search and sort together, paged
    got = all_pages(c, f"{API}/trajectories?q=a&sort=-name", h, limit=1)
    want = [t for t in every if "a" in t["name"].lower()]
    assert [t["id"] for t in got] == python_order(want, "name", True)


def test_analyses_search_sort_and_paging(rows):
    c, h = rows.client, rows.as_("viewer")
    every = all_pages(c, f"{API}/analyses", h)
    names = {t["id"]: t["name"] for t in all_pages(c, f"{API}/trajectories", h)}
    for a in every:
        a["trajectory_name"] = names[a["trajectory_id"]]
    assert any(a["min_alpha_hat"] is None for a in every) and any(
        a["min_alpha_hat"] is not None for a in every
    )
    for field in (
        "min_alpha_hat",
        "min_margin_mm",
        "trajectory_name",
        "status",
        "review_state",
        "created_at",
    ):
        for desc in (False, True):
            got = all_pages(c, f"{API}/analyses?sort={'-' if desc else ''}{field}", h, limit=3)
            assert [a["id"] for a in got] == python_order(every, field, desc), (field, desc)
    got = c.get(f"{API}/analyses?q=alpha&sort=trajectory_name", headers=h).json()
    want = [a for a in every if "alpha" in a["trajectory_name"].lower()]
    assert got["total"] == len(want) == 2
    assert [a["id"] for a in got["items"]] == python_order(want, "trajectory_name", False)
    # the existing filters and order still work with the new parameters
    ff = c.get(f"{API}/analyses?order=flagged_first&q=.csv", headers=h).json()["items"]
    assert ff and all(a["id"] in {x["id"] for x in every} for a in ff)
    done = c.get(f"{API}/analyses?status=done&sort=-min_alpha_hat", headers=h).json()["items"]
    assert [a["id"] for a in done] == python_order(
        [a for a in every if a["status"] == "done"], "min_alpha_hat", True
    )


def test_reviews_search_sort_and_paging(rows):
    c, h = rows.client, rows.as_("viewer")
    every = all_pages(c, f"{API}/reviews", h, limit=1)
    assert len(every) == 3
    assert [r["id"] for r in every] == sorted((r["id"] for r in every), reverse=True)
    for field in ("username", "decision", "trajectory_name", "analysis_id", "created_at"):
        for desc in (False, True):
            got = all_pages(c, f"{API}/reviews?sort={'-' if desc else ''}{field}", h, limit=2)
            assert [r["id"] for r in got] == python_order(every, field, desc), (field, desc)
    by_user = c.get(f"{API}/reviews?q=OPERATOR", headers=h).json()
    assert by_user["total"] == 2 and {r["username"] for r in by_user["items"]} == {"operator-user"}
    name = every[0]["trajectory_name"]
    by_name = c.get(f"{API}/reviews", params={"q": name[1:4]}, headers=h).json()["items"]
    assert every[0]["id"] in {r["id"] for r in by_name}


@pytest.mark.parametrize(
    "url",
    [
        "/analyses?sort=password",
        "/trajectories?sort=-original_key",
        "/reviews?sort=comment;drop",
        "/analyses?sort=-",
    ],
)
def test_an_unknown_sort_key_is_a_422_naming_the_parameter(demo, url):
    r = demo.client.get(API + url, headers=demo.as_("viewer"))
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    err = r.json()["errors"][0]
    assert err["field"] == "query.sort"
    assert "one of" in err["message"]  # names the columns that can be sorted on


def test_search_text_is_literal(rows):
    c, h = rows.client, rows.as_("viewer")
    assert c.get(f"{API}/trajectories?q=%25", headers=h).json()["total"] == 0  # % is no wildcard
    assert c.get(f"{API}/trajectories?q=c_s", headers=h).json()["total"] == 1  # nor is _
    assert c.get(f"{API}/analyses?q=" + "x" * 301, headers=h).status_code == 422
