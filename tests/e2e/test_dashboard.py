"""The dashboard as people use it, in real headless Chromium against a real `tipover serve`.

Each test saves screenshots of the pages it visits in tests/artifacts/e2e/ (look at them).
Every page must load without console errors and without a request leaving localhost.
"""

from __future__ import annotations

import re

import numpy as np

from tipover.core.presets.make_examples import quintic

from .conftest import ARTIFACTS


def csv_bytes(T: float, rate_hz: float) -> bytes:
    """Thesis §5.4 motion (q1 quintic over T seconds, the bundled examples' generator),
    positions only: the engine derives q̇ and q̈."""
    t, q, _, _ = quintic(T, rate_hz)
    rows = "\n".join(",".join(f"{v:.12g}" for v in (ti, *qi)) for ti, qi in zip(t, q, strict=True))
    return ("t,q1,q2,q3,q4,q5,q6\n" + rows + "\n").encode()


def assert_clean(p) -> None:  # type: ignore[no-untyped-def]
    assert not p.errors, "browser errors:\n" + "\n".join(p.errors)
    assert not p.external, "requests left localhost (no CDN allowed):\n" + "\n".join(p.external)


def test_login_rejects_a_wrong_password_with_a_message(page):
    page.goto("/analyses")
    page.page.wait_for_url("**/login?next=*")
    page.page.fill("#username", "ada")
    page.page.fill("#password", "wrong")
    page.page.click("button[type=submit]")
    page.page.wait_for_selector(".problem")
    assert "wrong username or password" in page.page.inner_text(".problem")
    page.shot("01_login_error")
    page.errors.clear()  # the 401 of the failed login is the browser's console entry, expected
    assert not page.external


def test_upload_analyse_plot_scene_review(page, tmp_path):
    p = page.page
    page.login("ada")
    p.wait_for_selector("table.list tbody tr")
    page.shot("02_analyses_list_demo")
    assert p.locator("table.list tbody tr").count() >= 4  # the demo analyses are there

    # upload a CSV with a bad cell: the error names line and column and shows the line
    bad = tmp_path / "bad_motion.csv"
    good = csv_bytes(0.5, 1000.0)
    lines = good.decode().splitlines()
    cells = lines[7].split(",")
    cells[2] = "abc"  # line 8 of the file, column q2
    lines[7] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    page.goto("/trajectories")
    p.set_input_files("#file", str(bad))
    p.click("form.upload button[type=submit]")
    p.wait_for_selector(".upload-result .problem")
    text = p.inner_text(".upload-result")
    assert "line 8" in text and "q2" in text, text
    assert p.inner_text(".source .bad mark") == "abc"
    page.shot("03_upload_error")
    page.errors.clear()  # the 422 answer is logged by the browser as a failed resource; expected

    # a good upload goes straight to its analysis, which finishes and plots
    ok = tmp_path / "q1_quintic_T0.5_upload.csv"
    ok.write_bytes(good)
    p.set_input_files("#file", str(ok))
    with p.expect_response(lambda r: r.url.endswith("/scene.viser"), timeout=90_000) as scene:
        p.click("form.upload button[type=submit]")
        p.wait_for_url(re.compile(r".*/analyses/\d+$"), timeout=60_000)
        p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    assert scene.value.status == 200 and len(scene.value.body()) > 1000  # the recording, behind the login
    assert "Tips over" in p.inner_text(".summary .sentence")  # the §5.4 T = 0.5 s motion tips
    for plot in ("#plot-alpha", "#plot-wrench", "#plot-edges"):
        assert p.locator(f"{plot} canvas").count() == 1

    # the polygon view follows the cursor: the critical edge changes over the motion
    plot_area = p.locator("#plot-alpha .u-over")
    plot_area.scroll_into_view_if_needed()  # below the answer-first headline at 1366×768
    box = plot_area.bounding_box()
    seen: dict[str, str] = {}
    for frac in np.linspace(0.03, 0.97, 25):
        p.mouse.move(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
        crit = p.get_attribute(".polygon-view", "data-critical")
        colour = p.get_attribute(f".polygon-view line[data-edge='{crit}']", "stroke")
        seen[crit] = colour
    assert len(seen) >= 3, f"critical edge should move along the polygon, saw {seen}"
    assert "#dc2626" in seen.values()  # red: tipping at some cursor position

    # the 3D playback: viser's client loads behind the login and fetches the recording
    frame = p.frame_locator("#scene-frame")
    frame.locator("canvas").first.wait_for(timeout=60_000)
    page.shot("04_analysis_page")

    # zoom: drag over a tenth of the plot, the window refetches at full resolution
    with p.expect_response(re.compile(r".*/timeline/window\?.*t_min=.*")) as resp:
        p.mouse.move(box["x"] + 0.4 * box["width"], box["y"] + 20)
        p.mouse.down()
        p.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + 20, steps=5)
        p.mouse.up()
    assert resp.value.ok and not resp.value.json()["decimated"]
    assert "every sample shown" in p.inner_text("#plot-note")
    assert_clean(page)


def test_operator_reviews_a_flagged_analysis(page):
    p = page.page
    page.login("olga")
    page.goto("/analyses?review_state=pending")
    p.wait_for_selector("table.list tbody tr")
    p.locator("table.list tbody tr a").first.click()
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    p.check("input[name=decision][value=changes_requested]")
    p.fill("#review-comment", "Slow the base joint down: T = 1.1 s is safe.")
    p.click(".review button[type=submit]")
    p.wait_for_selector("ol.history li .badge-changes_requested")
    assert "olga" in p.inner_text("ol.history")
    page.shot("05_review_submitted")
    page.goto("/reviews")
    p.wait_for_selector("table.list tbody tr")
    assert "Slow the base joint down" in p.inner_text("table.list")
    page.shot("06_review_history")
    assert_clean(page)


def test_viewer_cannot_review_or_upload(page):
    p = page.page
    page.login("vic")
    page.goto("/analyses/1")
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    assert p.locator(".review form").count() == 0
    assert "may read reviews" in p.inner_text(".review")
    page.goto("/trajectories")
    p.wait_for_selector("table.list")
    assert p.locator("form.upload").count() == 0
    assert_clean(page)


def test_systems_parameter_sets_and_revision_diff(page, server):
    p = page.page
    with server.api() as c:
        doc = c.get("/systems/1").json()["latest"]["document"]
        doc["platform"]["bodies"][0]["mass"] = 75.0
        c.post(
            "/systems/1/revisions", json={"document": doc, "comment": "heavier battery"}
        ).raise_for_status()
    page.login("ada")
    page.goto("/systems/1")
    p.wait_for_selector(".diff-table")
    diff = p.inner_text(".diff-table")
    assert "platform.bodies[platform].mass" in diff and "75" in diff  # bodies by name
    page.shot("07_system_revisions_diff")
    page.goto("/parameter-sets/1")
    p.wait_for_selector("pre.json")
    page.shot("08_parameter_set")
    page.goto("/systems")
    p.wait_for_selector("table.list")
    page.shot("09_systems")
    assert_clean(page)


def test_large_screen_and_keyboard(browser, server):
    from .conftest import Page

    page = Page(browser, server, width=2560, height=1440)
    try:
        page.login("ada")
        p = page.page
        page.goto("/analyses")
        p.wait_for_selector("table.list tbody tr")
        # keyboard: Tab from the top reaches the main navigation and opens a page with Enter
        p.keyboard.press("Tab")  # skip link
        p.keyboard.press("Tab")  # brand
        p.keyboard.press("Tab")  # Analyses
        p.keyboard.press("Tab")  # Trajectories
        p.keyboard.press("Enter")
        p.wait_for_url("**/trajectories")
        page.goto("/analyses/3")
        p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
        page.shot("10_analysis_large_screen")
        assert_clean(page)
    finally:
        page.close()


def test_screenshots_were_written():
    names = sorted(x.name for x in ARTIFACTS.glob("*.png"))
    assert len(names) >= 8, names


def test_uncertainty_band_and_the_advisor(page, server):
    """A parameter set with spreads gives an α̂ band and P(tip) on the page; the advisor says
    how much slower the §5.4 motion must run (T = 0.5 s tips; SPEC §2: about 1 s is safe)."""
    p = page.page
    with server.api() as c:
        ref = c.get("/parameter-sets/1").json()
        doc = dict(ref["latest"]["document"])
        doc["std"] = {"mR": 0.2, "msxR2": 0.01, "m6": 0.1}  # kg, kg m, kg (docs/advisor.md)
        ps = c.post("/parameter-sets", json={"system_id": 1, "name": "with spreads", "document": doc})
        assert ps.status_code == 201, ps.text
        a = c.post("/analyses?wait=60", json={"trajectory_id": 3, "parameter_set_id": ps.json()["id"]}).json()
        assert a["status"] == "done" and "uncertainty" in a["summary"], a
    page.login("ada")
    page.goto(f"/analyses/{a['id']}")
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    assert "σ" in p.inner_text("#plot-alpha .u-legend")  # the band's two series
    assert "P(tip)" in p.inner_text(".summary")
    p.click(".advice button[type=submit]")
    p.wait_for_selector(".advice-out p strong", timeout=60_000)
    text = p.inner_text(".advice-out")
    assert "Run it at least" in text and "slower" in text, text
    dur = float(re.search(r"slower: ([0-9.]+) s", text).group(1))
    assert 0.9 < dur < 1.15, text  # SPEC §2: the §5.4 motion is safe at about 1 s
    assert "Force-Angle" in text and "ZMP" in text
    page.shot("12_uncertainty_and_advice")
    assert_clean(page)
