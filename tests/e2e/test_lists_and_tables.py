"""Lists that scale and documents as tables (issue 13), in real Chromium against `tipover serve`:
search narrows, a header click sorts (the rendered cells are checked), paging moves and the
state survives reload and back; the system page's MDH table and support polygon, the parameter
set's named columns, re-analysis picked from a list; every list and table page fits a phone."""

from __future__ import annotations

import time

import pytest

from .conftest import Page
from .test_dashboard import assert_clean, csv_bytes

NAMES = ["lt-b-ramp.csv", "lt-Alpha.csv", "lt-c_slow.csv", "lt-alpha-2.csv", "lt-zeta.csv"]


@pytest.fixture(scope="module")
def listed(server):  # type: ignore[no-untyped-def]
    """Five named uploads, analysed; a review by olga (operator) on a flagged one."""
    with server.api() as c:
        for i, name in enumerate(NAMES):
            r = c.post("/trajectories", files={"file": (name, csv_bytes(0.3 + 0.1 * i, 200.0), "text/csv")})
            r.raise_for_status()
            c.post("/analyses", json={"trajectory_id": r.json()["id"]}).raise_for_status()
        deadline = time.monotonic() + 120
        while (
            c.get("/analyses?status=queued").json()["total"]
            + c.get("/analyses?status=running").json()["total"]
        ):
            assert time.monotonic() < deadline, "analyses did not finish"
            time.sleep(0.5)
        yield server


def login_at(page: Page, path: str) -> None:
    page.login("ada")
    page.goto(path)


def cells(p, column: int) -> list[str]:  # type: ignore[no-untyped-def]
    return p.eval_on_selector_all(
        f"table.list tbody tr td:nth-child({column})", "tds => tds.map(td => td.innerText.trim())"
    )


def test_trajectories_search_sort_paging_and_the_url(page, listed):
    p = page.page
    login_at(page, "/trajectories?limit=2")
    p.wait_for_selector(".pager .range")
    total = listed.api().get("/trajectories").json()["total"]
    assert p.inner_text(".pager .range") == f"1–2 of {total} trajectories"
    p.click(".pager button.next")
    p.wait_for_function("() => document.querySelector('.pager .range').innerText.startsWith('3–4')")
    assert "offset=2" in p.url
    p.go_back()
    p.wait_for_function("() => document.querySelector('.pager .range')?.innerText.startsWith('1–2')")
    # search narrows (any case), the URL keeps it
    page.goto("/trajectories")
    p.wait_for_selector("table.list tbody tr")
    p.fill("#search", "LT-ALPHA")
    p.wait_for_function("() => document.querySelectorAll('table.list tbody tr').length === 2")
    assert sorted(cells(p, 2)) == ["lt-Alpha.csv", "lt-alpha-2.csv"]
    assert "q=LT-ALPHA" in p.url
    p.fill("#search", "lt-")
    p.wait_for_function("() => document.querySelectorAll('table.list tbody tr').length === 5")
    # a header click sorts ascending, a second descending: the rendered cells are in that order
    p.click("th[data-sort=name] button")
    p.wait_for_selector("th[data-sort=name][aria-sort=ascending]")
    assert cells(p, 2) == sorted(NAMES)
    page.shot("lists_01_trajectories_sorted")
    p.click("th[data-sort=name] button")
    p.wait_for_selector("th[data-sort=name][aria-sort=descending]")
    assert cells(p, 2) == sorted(NAMES, reverse=True)
    assert p.get_attribute("th[data-sort=n_samples]", "aria-sort") == "none"
    p.click("th[data-sort=n_samples] button")
    p.wait_for_selector("th[data-sort=n_samples][aria-sort=ascending]")
    samples = [int(x.replace(",", "").replace(".", "")) for x in cells(p, 3)]
    assert samples == sorted(samples) and len(set(samples)) == 5
    # reload keeps search and sort; back returns to the previous sort
    p.reload()
    p.wait_for_selector("th[data-sort=n_samples][aria-sort=ascending]")
    assert p.input_value("#search") == "lt-" and len(cells(p, 2)) == 5
    p.go_back()
    p.wait_for_selector("th[data-sort=name][aria-sort=descending]")
    assert cells(p, 2) == sorted(NAMES, reverse=True)
    assert_clean(page)


def test_analyses_search_and_sort_by_min_alpha_hat(page, listed):
    p = page.page
    login_at(page, "/analyses")
    p.wait_for_selector("table.list tbody tr")
    p.fill("#search", "lt-alpha")
    p.wait_for_function("() => document.querySelectorAll('table.list tbody tr').length === 2")
    assert sorted(cells(p, 2)) == ["lt-Alpha.csv", "lt-alpha-2.csv"]
    p.fill("#search", "")
    p.wait_for_function("() => document.querySelectorAll('table.list tbody tr').length > 5")
    p.click("th[data-sort=min_alpha_hat] button")
    p.wait_for_selector("th[data-sort=min_alpha_hat][aria-sort=ascending]")
    values = p.eval_on_selector_all(
        "table.list tbody tr td:nth-child(4)", "tds => tds.map(td => td.dataset.value)"
    )
    present = [float(v) for v in values if v != ""]
    assert present and present == sorted(present)
    assert all(v == "" for v in values[len(present) :])  # no value: last
    assert "sort=min_alpha_hat" in p.url
    page.shot("lists_02_analyses_sorted")
    assert_clean(page)


def test_reviews_search_sort_and_pages(page, listed):
    p = page.page
    with listed.api() as c:
        flagged = c.get("/analyses", params={"q": "lt-", "flagged": "true"}).json()["items"]
        assert len(flagged) >= 2
    op = Page(page.page.context.browser, listed)
    try:  # two decisions by olga, through the review API as she would
        op.login("olga")
        for a in flagged[:2]:
            r = op.page.request.post(
                f"{listed.base}/api/v1/analyses/{a['id']}/reviews",
                data={"decision": "changes_requested", "comment": "slower please"},
                headers={
                    "X-CSRF-Token": op.page.evaluate("fetch('/api/v1/me').then(r => r.json())")["csrf_token"]
                },
            )
            assert r.ok, r.text()
    finally:
        op.close()
    login_at(page, "/reviews?limit=1")
    p.wait_for_selector(".pager .range")
    n = listed.api().get("/reviews").json()["total"]
    assert p.inner_text(".pager .range") == f"1–1 of {n} reviews"
    page.goto("/reviews")
    p.fill("#search", "olga")
    p.wait_for_function(
        "() => [...document.querySelectorAll('table.list tbody td.name')]"
        ".every(td => td.innerText === 'olga')"
    )
    p.click("th[data-sort=trajectory_name] button")
    p.wait_for_selector("th[data-sort=trajectory_name][aria-sort=ascending]")
    names = cells(p, 5)
    assert len(names) >= 2 and names == sorted(names)
    page.shot("lists_03_reviews")
    assert_clean(page)


def test_system_page_shows_the_mdh_table_and_the_polygon(page, server):
    p = page.page
    doc = server.api().get("/systems/1").json()["latest"]["document"]
    m = len(doc["platform"]["support_polygon"])
    login_at(page, "/systems/1")
    p.wait_for_selector("table.mdh")
    heads = p.eval_on_selector_all("table.mdh thead th", "ths => ths.map(t => t.innerText)")
    assert heads == ["joint", "name", "α (rad)", "d (m)", "θ offset (rad)", "r (m)"]
    rows = p.eval_on_selector_all("table.mdh tbody tr", "trs => trs.map(r => r.innerText)")
    assert len(rows) == len(doc["arm"]["dh"]) + 1 and "joint1" in rows[0] and "flange" in rows[-1]
    assert "0.38" in rows[2]  # d of joint 3
    assert p.locator("svg.support-polygon line.edge").count() == m
    labels = p.eval_on_selector_all("svg.support-polygon text.edge-label", "ts => ts.map(t => t.textContent)")
    assert labels == [f"e{i + 1}" for i in range(m)]
    inertias = p.eval_on_selector_all(
        "svg.support-polygon text.edge-inertia", "ts => ts.map(t => t.textContent)"
    )
    assert inertias[0] == f"{doc['platform']['edge_inertia'][0]:g} kg·m²"
    assert "edge inertia (kg·m²)" in p.inner_text("table.edges thead")
    assert p.locator("table.edges tbody tr").count() == m
    assert "mass (kg)" in p.inner_text("table.bodies thead")
    assert p.locator("details.raw-json pre.json").count() == 1
    page.shot("lists_04_system_tables")
    assert_clean(page)


def test_parameter_set_named_columns_and_reanalysis_from_a_list(page, listed):
    server = listed
    p = page.page
    api = server.api()
    ps = api.get("/parameter-sets/1").json()
    doc = ps["latest"]["document"]
    login_at(page, "/parameter-sets/1")
    p.wait_for_selector("table.links")
    heads = p.eval_on_selector_all("table.links thead th", "ths => ths.map(t => t.innerText)")
    assert heads[:5] == ["link", "m (kg)", "COM x (m)", "COM y (m)", "COM z (m)"]
    assert "Jxx (kg·m²)" in heads and "Jzz (kg·m²)" in heads
    first = p.eval_on_selector_all("table.links tbody tr:first-child td", "tds => tds.map(t => t.innerText)")
    link1 = doc["links"][0]
    assert float(first[1]) == link1[9] and float(first[4]) == pytest.approx(link1[8] / link1[9], rel=1e-3)
    page.shot("lists_05_parameter_tables")
    # a new revision that re-analyses a trajectory picked from the list
    p.wait_for_selector(".pick-list input[data-id='1']")
    p.fill("#pick-search", "zeta")
    p.wait_for_function("() => document.querySelectorAll('.pick-list input[type=checkbox]').length === 1")
    zeta = int(p.get_attribute(".pick-list input[type=checkbox]", "data-id"))
    p.check(".pick-list input[type=checkbox]")
    p.fill("#pick-search", "")
    p.wait_for_selector(".pick-list input[data-id='1']")
    p.check(".pick-list input[data-id='1']")
    assert p.inner_text(".reanalyze [aria-live]") == "2 chosen"
    doc["links"][5][9] += 0.5
    import json

    p.set_input_files(
        "#rev-file",
        files=[{"name": "p.json", "mimeType": "application/json", "buffer": json.dumps(doc).encode()}],
    )
    p.fill("#rev-comment", "heavier tool")
    page.shot("lists_06_reanalysis_picked")
    p.click("form.card button[type=submit]")
    p.wait_for_selector(".notice a")
    ids = [int(t.lstrip("#")) for t in p.eval_on_selector_all(".notice a", "as => as.map(a => a.innerText)")]
    assert len(ids) == 2
    latest = api.get("/parameter-sets/1").json()["latest"]
    got = {api.get(f"/analyses/{i}").json()["trajectory_id"]: api.get(f"/analyses/{i}").json() for i in ids}
    assert set(got) == {1, zeta}
    assert all(a["parameter_set_revision_id"] == latest["id"] for a in got.values())
    assert_clean(page)


PHONE_PAGES = [
    ("/analyses", "table.list tbody tr"),
    ("/trajectories", "table.list tbody tr"),
    ("/trajectories/1", "table.list tbody tr"),
    ("/reviews", ".list-body"),
    ("/systems", "table.list tbody tr"),
    ("/systems/1", "svg.support-polygon"),
    ("/parameter-sets", "table.list tbody tr"),
    ("/parameter-sets/1", "table.links"),
]


def test_every_list_and_table_page_fits_a_phone(browser, listed):
    phone = Page(browser, listed, width=390, height=844)
    try:
        phone.login("ada")
        p = phone.page
        wide = []
        for path, ready in PHONE_PAGES:
            phone.goto(path)
            p.wait_for_selector(ready)
            width = p.evaluate("document.documentElement.scrollWidth")
            phone.shot("lists_phone" + path.replace("/", "_"))
            if width > 390:
                culprits = p.evaluate(
                    "() => [...document.querySelectorAll('main *')]"
                    ".filter(e => e.getBoundingClientRect().right > 391)"
                    ".slice(0, 3).map(e => e.tagName + '.' + e.className)"
                )
                wide.append((path, width, culprits))
        assert not wide, f"pages wider than the 390 px screen: {wide}"
        assert_clean(phone)
    finally:
        phone.close()
