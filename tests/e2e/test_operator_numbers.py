"""Issue 13 (defects 1-4), the dashboard as operators use it, in real headless Chromium
against a real `tipover serve`: the numbers on the page are the API's, zooming keeps the
curves and the cursor, a motion that tips from its first sample is "unstable" (said first),
failed analyses come first with their reason, and a flagged motion is approved only with a
comment and an explicit confirmation.  Screenshots: tests/artifacts/e2e/13_*.png."""

from __future__ import annotations

import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from tipover.core.presets.make_examples import quintic

from .conftest import Page

NUM = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
STRETCHED = (0.0, np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0)  # SPEC §1: the arm horizontal, forward


def positions_csv(t: np.ndarray, q: np.ndarray) -> bytes:
    rows = "\n".join(",".join(f"{v:.12g}" for v in (ti, *qi)) for ti, qi in zip(t, q, strict=True))
    return ("t,q1,q2,q3,q4,q5,q6\n" + rows + "\n").encode()


def analyse(server, name: str, data: bytes, options: dict | None = None) -> dict:  # type: ignore[type-arg]
    with server.api() as c:
        r = c.post("/trajectories", files={"file": (name, data, "text/csv")})
        assert r.status_code == 201, r.text
        body = {"trajectory_id": r.json()["id"], "options": options or {}}
        a = c.post("/analyses?wait=120", json=body).json()
        assert a["status"] in ("done", "failed"), a
        return a


def numbers(text: str) -> list[float]:
    """The numbers of a text as the page prints them (no thousands separators: fmt's rule)."""
    return [float(x) for x in NUM.findall(text)]


def close(shown: float, value: float, digits: int) -> bool:
    """``shown`` is ``value`` to ``digits`` significant digits (half a unit of the last one)."""
    return abs(shown - value) <= 0.5 * 10 ** (1 - digits) * abs(value) * 1.0001 + 1e-300


def kv(p, key: str) -> str:  # type: ignore[no-untyped-def]
    return (
        p.locator(".summary dl.kv dt", has_text=re.compile(f"^{re.escape(key)}$"))
        .locator("xpath=following-sibling::dd[1]")
        .inner_text()
    )


def check_page_numbers(page: Page, a: dict) -> list[str]:  # type: ignore[type-arg]
    """The analysis page's summary numbers against the API summary ``a``; the mismatches."""
    p, s = page.page, a["summary"]
    page.goto(f"/analyses/{a['id']}")
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    bad: list[str] = []

    def expect(where: str, shown: float, value: float, digits: int) -> None:
        if not close(shown, value, digits):
            bad.append(f"analysis {a['id']} {where}: page {shown!r}, API {value!r}")

    m = re.search(r"minimum α̂ (\S+) at (\S+) s", p.inner_text(".summary .sentence"))
    assert m, p.inner_text(".summary .sentence")
    expect("sentence min α̂", float(m[1]), s["min_alpha_hat"], 3)
    expect("sentence t of min α̂", float(m[2]), s["t_min_alpha_hat"], 3)
    for key, fields in (
        ("min α̂", ("min_alpha_hat", "t_min_alpha_hat")),
        ("min margin", ("min_margin_mm", "t_min_margin_mm")),
        ("motion", ("duration_s",)),
        ("α_nom", ("alpha_nom",)),
        ("total mass", ("total_mass_kg",)),
    ):
        shown = numbers(kv(p, key))
        for i, f in enumerate(fields):
            expect(f"{key} ({f})", shown[i], s[f], 4)
    samples = int(re.search(r"([\d,]+) samples", kv(p, "motion"))[1].replace(",", ""))
    if samples != s["samples"]:
        bad.append(f"analysis {a['id']}: {samples} samples shown, {s['samples']} in the summary")
    return bad


def test_the_numbers_on_the_pages_are_the_api_summary(page, server):
    """Every demo analysis, and a 100 s motion (its 100 s were shown as "1 s")."""
    t, q, _, _ = quintic(100.0, 10.0)
    slow = analyse(server, "q1_quintic_T100s.csv", positions_csv(t, q))
    assert slow["status"] == "done" and slow["summary"]["duration_s"] == pytest.approx(100.0)
    with server.api() as c:
        items = c.get("/analyses?limit=100").json()["items"]
    demo = [x for x in items if x["status"] == "done" and x["id"] <= 4]
    assert len(demo) == 4, items
    page.login("olga")
    bad: list[str] = []
    for a in [*demo, slow]:
        bad += check_page_numbers(page, a)
    page.shot("13_numbers_100s_motion")
    assert not bad, "\n".join(bad)
    assert re.search(r"\b100 s, 1,001 samples", kv(page.page, "motion")), kv(page.page, "motion")

    # the list: min α̂ and min margin of each row (3 significant digits)
    page.goto("/analyses")
    page.page.wait_for_selector("table.list tbody tr")
    by_id = {x["id"]: x for x in items} | {slow["id"]: slow}
    for row in page.page.locator("table.list tbody tr").all():
        cells = row.locator("td").all_inner_texts()
        a = by_id.get(int(cells[0].lstrip("#")))
        if a is None or a["status"] != "done":
            continue
        for text, value in ((cells[3], a["min_alpha_hat"]), (cells[4], a["min_margin_mm"])):
            if not close(float(text), value, 3):
                bad.append(f"list row {a['id']}: {text!r} shown, API {value!r}")
    assert not bad, "\n".join(bad)
    assert not page.errors, page.errors


PIXELS = """([sel, colours]) => {
  // columns of the plot area (u-over) where the canvas has pixels of one of the colours
  const root = document.querySelector(sel), cv = root.querySelector("canvas");
  const over = root.querySelector(".u-over").getBoundingClientRect(), box = cv.getBoundingClientRect();
  const k = cv.width / box.width;
  const x0 = Math.round((over.left - box.left) * k), y0 = Math.round((over.top - box.top) * k);
  const w = Math.round(over.width * k), hgt = Math.round(over.height * k);
  const img = cv.getContext("2d").getImageData(x0, y0, w, hgt).data;
  const rgb = colours.map((c) => [1, 3, 5].map((i) => parseInt(c.slice(i, i + 2), 16)));
  const cols = new Set();
  for (let y = 0; y < hgt; y++) for (let x = 0; x < w; x++) {
    const i = 4 * (y * w + x);
    if (img[i + 3] < 60) continue; // the canvas is transparent; antialiased lines partly
    for (const [r, g, b] of rgb) {
      const d = Math.abs(img[i] - r) + Math.abs(img[i + 1] - g) + Math.abs(img[i + 2] - b);
      if (d < 60) { cols.add(x); break; }
    }
  }
  return cols.size / w;
}"""
SERIES = {
    "#plot-alpha": ["#111111"],
    "#plot-wrench": ["#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"],
    "#plot-edges": ["#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00"],
}


def covered(p) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Per plot: the fraction of the plot width where a series is drawn."""
    return {sel: p.evaluate(PIXELS, [sel, colours]) for sel, colours in SERIES.items()}


def readout_t(p) -> float:  # type: ignore[no-untyped-def]
    return float(re.search(r"t = (\S+) s", p.inner_text(".polygon-readout"))[1])


@pytest.mark.parametrize("size", [(1440, 900), (390, 844)], ids=["desktop", "phone"])
def test_zoom_draws_the_curves_and_the_cursor_still_moves_the_polygon(browser, server, size):
    page = Page(browser, server, *size)
    try:
        p = page.page
        page.login("olga")
        page.goto("/analyses/4")  # the T = 1 s demo motion, 1001 samples
        p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
        before = covered(p)
        assert all(f > 0.8 for f in before.values()), before  # the check sees drawn curves
        over = p.locator("#plot-alpha .u-over")
        over.scroll_into_view_if_needed()
        box = over.bounding_box()
        y = box["y"] + box["height"] / 2
        with p.expect_response(re.compile(r".*/timeline/window\?.*t_min=.*")) as resp:
            p.mouse.move(box["x"] + 0.4 * box["width"], y)
            p.mouse.down()
            p.mouse.move(box["x"] + 0.7 * box["width"], y, steps=8)
            p.mouse.up()
        w = resp.value.json()
        t0, t1 = w["columns"]["t"][0], w["columns"]["t"][-1]
        assert not w["decimated"] and 0.3 < t0 < t1 < 0.8, (t0, t1)
        p.wait_for_function("document.querySelector('#plot-note').textContent.includes('every sample')")
        seen = []
        for frac in (0.1, 0.5, 0.9):
            p.mouse.move(box["x"] + frac * box["width"], y)
            p.wait_for_timeout(100)
            seen.append((readout_t(p), p.get_attribute(".polygon-view", "data-critical")))
        # what operators do next, and what makes uPlot redraw: show margins, resize the window
        p.select_option("#edge-mode", "mm")
        p.set_viewport_size({"width": size[0] - 20, "height": size[1]})
        p.wait_for_timeout(300)
        after = covered(p)
        page.shot(f"13_zoomed_{size[0]}")
        assert all(f > 0.8 for f in after.values()), f"curves not drawn after the zoom: {after}"
        ts = [s[0] for s in seen]
        assert ts == sorted(ts) and len(set(ts)) == 3, seen  # the polygon follows the cursor
        assert all(t0 - 1e-9 <= t <= t1 + 1e-9 for t in ts), (seen, t0, t1)  # in the zoomed window
        assert not page.errors, page.errors
    finally:
        page.close()


def test_a_motion_that_tips_from_the_start_is_unstable_and_failed_ones_come_first(page, server):
    n = 101
    t = np.arange(n) * 0.01
    still = positions_csv(t, np.tile(STRETCHED, (n, 1)))
    heavy = {"payloads": [{"mass": 30.0, "com": [0, 0, 0], "t_grasp": 0.0}]}
    a = analyse(server, "stretched_30kg_payload.csv", still, heavy)
    assert a["status"] == "done" and a["verdict"] == "unstable", a
    page.login("olga")
    p = page.page
    page.goto(f"/analyses/{a['id']}")
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    assert "unstable" in p.inner_text("h1 .badge-unstable")
    sentence = p.inner_text(".summary .sentence")
    assert sentence.startswith("Unstable from the first sample"), sentence
    assert "max |α| (every sample tips)" in kv(p, "α_nom"), kv(p, "α_nom")
    # the advisor's answer, right under the headline: no timing helps a pose that tips at rest
    # (SPEC §2: slowing scales the dynamic part only)
    assert "No speed is safe" in p.inner_text(".advice-speed"), p.inner_text(".advisor-answer")
    assert a["summary"]["advice"]["speed"]["min_time_scale"] is None, a["summary"]["advice"]
    page.shot("13_unstable_from_the_start")

    # a failed analysis: its stored arrays lost from the data directory
    data = Path(server.env["TIPOVER_DATA_DIR"])
    t2, q2, _, _ = quintic(0.3, 100.0)
    with server.api() as c:
        traj = c.post("/trajectories", files={"file": ("lost.csv", positions_csv(t2, q2), "text/csv")}).json()
        db = sqlite3.connect(f"file:{data / 'tipover.sqlite3'}?mode=ro", uri=True)
        (key,) = db.execute("SELECT arrays_key FROM trajectories WHERE id = ?", (traj["id"],)).fetchone()
        db.close()
        (data / "blobs" / key[:2] / key).unlink()
        failed = c.post("/analyses?wait=60", json={"trajectory_id": traj["id"]}).json()
    assert failed["status"] == "failed", failed
    page.goto("/analyses")
    p.wait_for_selector("table.list tbody tr")
    first = p.locator("table.list tbody tr").first
    assert first.locator("td").first.inner_text() == f"#{failed['id']}"
    assert "stored arrays cannot be read" in first.inner_text(), first.inner_text()
    page.shot("13_failed_first")
    assert not page.errors, page.errors


def review_post(req, posts: list[str]) -> None:  # type: ignore[no-untyped-def]
    if req.method == "POST" and req.url.endswith("/reviews"):
        posts.append(req.url)


def test_approving_a_flagged_motion_needs_a_comment_and_a_confirmation(browser, server):
    t, q, _, _ = quintic(0.3, 200.0)
    a = analyse(server, "q1_quintic_T0.3_review.csv", positions_csv(t, q))
    assert a["flagged"] and a["verdict"] == "unstable", a
    for size in ((390, 844), (1440, 900)):  # the phone cancels, the desktop approves
        page = Page(browser, server, *size)
        posts: list[str] = []
        try:
            p = page.page
            p.on("request", lambda r, posts=posts: review_post(r, posts))
            page.login("olga")
            page.goto(f"/analyses/{a['id']}")
            p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
            p.check("input[name=decision][value=approved]")
            p.click(".review button[type=submit]")
            p.wait_for_selector(".review [role=alert]")
            assert "comment" in p.inner_text(".review [role=alert]").lower()
            assert p.get_attribute("#review-comment", "aria-invalid") == "true"
            assert posts == [] and "No review yet" in p.inner_text("ol.history")
            page.shot(f"13_approve_needs_comment_{size[0]}")

            p.fill("#review-comment", "Bench test only, at 10 % speed, with the platform strapped down.")
            p.click(".review button[type=submit]")
            p.wait_for_selector(".review .confirm")
            assert "Tips over" in p.inner_text(".review .confirm")  # what is being approved
            assert posts == []  # not yet: a confirmation first
            page.shot(f"13_approve_confirm_{size[0]}")
            if size[0] < 1000:
                p.click(".review .confirm button.cancel")
                assert p.locator(".review .confirm").count() == 0 and posts == []
                continue
            p.click("#confirm-approve")
            p.wait_for_selector("ol.history li .badge-approved")
            assert len(posts) == 1 and "Bench test only" in p.inner_text("ol.history")
            assert not page.errors, page.errors
        finally:
            page.close()
