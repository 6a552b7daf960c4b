"""Issue 13 (defects 5, 11), the answer first, in headless Chromium against a real
`tipover serve`: the one-sentence headline of every demo analysis shows the API summary's
numbers (fmt: 3 significant digits), an unstable motion shows the advisor's answer under it
(slower by at least s, rounded up; the retimed trajectory one click away, a CSV that reads
back as the same path), for every role; a stable one shows no advisor card.  Screenshots:
tests/artifacts/e2e/13_answer_first_*.png (desktop 1440×900, phone 390×844)."""

from __future__ import annotations

import re
import time

import numpy as np

from tipover.core.motion.readers import read_trajectory

from .conftest import ARTIFACTS, Page
from .test_operator_numbers import close, positions_csv

NUM = r"(-?\d+(?:\.\d+)?(?:e-?\d+)?)"


def analyse(server, name: str, data: bytes) -> dict:  # type: ignore[no-untyped-def,type-arg]
    """Upload and analyse, polling (a loaded machine may take longer than one HTTP timeout)."""
    with server.api() as c:
        r = c.post("/trajectories", files={"file": (name, data, "text/csv")})
        assert r.status_code == 201, r.text
        a = c.post("/analyses", json={"trajectory_id": r.json()["id"]}).json()
        deadline = time.monotonic() + 300
        while a["status"] not in ("done", "failed") and time.monotonic() < deadline:
            time.sleep(0.5)
            a = c.get(f"/analyses/{a['id']}").json()
        return a


def headline(p) -> str:  # type: ignore[no-untyped-def]
    return p.inner_text(".summary p.sentence.headline")


def check_headline(page: Page, a: dict) -> list[str]:  # type: ignore[type-arg]
    p, s = page.page, a["summary"]
    page.goto(f"/analyses/{a['id']}")
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    text, bad = headline(p), []

    def expect(what: str, shown: str, value: float, digits: int = 3) -> None:
        if not close(float(shown), value, digits):
            bad.append(f"analysis {a['id']} {what}: page {shown!r}, API {value!r} in {text!r}")

    m = re.search(rf"minimum α̂ {NUM} at {NUM} s", text)
    n = re.search(rf"nearest-edge margin {NUM} mm\.$", text)
    assert m and n, text
    expect("min α̂", m[1], s["min_alpha_hat"])
    expect("t of min α̂", m[2], s["t_min_alpha_hat"])
    expect("nearest-edge margin", n[1], s["min_nearest_edge_margin_mm"])
    iv = s["unstable_intervals"]
    if iv:
        w = re.search(r", worst on edge e(\d+) \([a-z-]+\): ", text)
        assert w and int(w[1]) == s["critical_edge_at_min"], text
        if len(iv) == 1:
            t = re.match(rf"Tips over from {NUM} s to {NUM} s, ", text)
        else:
            t = re.match(rf"Tips over in {len(iv)} intervals from {NUM} s to {NUM} s, ", text)
        assert t, text
        expect("first tipping time", t[1], iv[0]["t_start"])
        expect("last tipping time", t[2], iv[-1]["t_end"])
        assert p.locator(".headline-details").get_attribute("open") is None  # collapsed
    else:
        assert text.startswith("Stable: "), text
        assert p.locator(".advisor-answer").count() == 0
    return bad


def check_advisor(page: Page, a: dict, tmp_path) -> None:  # type: ignore[no-untyped-def,type-arg]
    p, adv = page.page, a["summary"]["advice"]
    speed = p.inner_text(".advisor-answer .advice-speed")
    m = re.search(rf"Run it ≥ {NUM}× slower \(T = {NUM} s instead of {NUM} s\)", speed)
    assert m, speed
    for shown, value in ((m[1], adv["retimed"]["time_scale"]), (m[2], adv["retimed"]["duration_s"])):
        # rounded up to 3 significant digits: never less than the safe value, at most a unit more
        assert value <= float(shown) <= value * 1.01 + 1e-12, (shown, value)
    assert close(float(m[3]), a["summary"]["duration_s"], 3), speed
    payload = p.inner_text(".advisor-answer .advice-payload")
    if adv["payload"]["max_payload_kg"] is None:
        assert "No payload at the flange is safe" in payload, payload
    else:
        kg = float(re.search(rf"At most {NUM} kg", payload)[1])
        assert adv["payload"]["max_payload_kg"] * 0.99 <= kg <= adv["payload"]["max_payload_kg"], payload
    with p.expect_download() as dl:
        p.click(".advisor-answer a.retimed-download")
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    assert path.name.endswith(".csv") and "retimed" in path.name, path.name
    traj = read_trajectory(path, n_joints=6)
    assert traj.duration_s == adv["retimed"]["duration_s"] or np.isclose(
        traj.duration_s, adv["retimed"]["duration_s"], rtol=1e-12
    )


def test_the_answer_comes_first(page, server, browser, tmp_path):  # type: ignore[no-untyped-def]
    n = 101
    still = analyse(server, "still_q0.csv", positions_csv(np.arange(n) * 0.01, np.zeros((n, 6))))
    assert still["status"] == "done" and still["verdict"] == "stable" and not still["flagged"], still
    deadline = time.monotonic() + 180  # the demo's four analyses run beside it on a busy machine
    while True:
        with server.api() as c:
            items = c.get("/analyses?limit=200").json()["items"]
        demo = sorted((x for x in items if x["id"] <= 4), key=lambda x: x["id"])
        if all(x["status"] in ("done", "failed") for x in demo) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert [x["status"] for x in demo] == ["done"] * 4 and all(x["verdict"] == "unstable" for x in demo), [
        (x["id"], x["status"], x.get("error")) for x in demo
    ]

    page.login("vic")  # a viewer: the advice is computed with the analysis, so it sees it too
    bad: list[str] = []
    for a in [*demo, still]:
        bad += check_headline(page, a)
        if a["verdict"] == "unstable":
            assert page.page.locator(".advice-compact").count() == 0  # asking again: not a viewer's
            check_advisor(page, a, tmp_path)
    assert not bad, "\n".join(bad)
    page.page.screenshot(path=str(ARTIFACTS / "13_answer_first_stable_viewer.png"))  # the still motion
    page.goto(f"/analyses/{demo[0]['id']}")
    page.page.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    page.page.click(".headline-details > summary")
    assert page.page.locator(".headline-details ol.intervals li").count() == len(
        demo[0]["summary"]["unstable_intervals"]
    )
    page.page.screenshot(path=str(ARTIFACTS / "13_answer_first_details_viewer.png"))
    assert not page.errors, page.errors

    # screenshots: an operator's view of the §5.4 T = 0.5 s motion, desktop and phone
    for name, (w, h) in (("desktop", (1440, 900)), ("phone", (390, 844))):
        view = Page(browser, server, w, h)
        try:
            view.login("olga")
            view.goto(f"/analyses/{demo[2]['id']}")
            view.page.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
            assert view.page.locator(".advice-compact button[type=submit]").is_visible()
            view.shot(f"13_answer_first_{name}_full")
            view.page.screenshot(path=str(ARTIFACTS / f"13_answer_first_{name}.png"))  # what shows first
            assert not view.errors, view.errors
        finally:
            view.close()
