"""The review record (printable report, PNG export of its plots) and the compare page, in real
headless Chromium against a real `tipover serve` (issue 13).

Screenshots and the report's PDF (and its first page as PNG) go to tests/artifacts/e2e/.
"""

from __future__ import annotations

import json
import math
import shutil
import struct
import subprocess
import time
from importlib import resources

import pytest

from .conftest import ARTIFACTS, Page


def fmt(x: float, digits: int = 3) -> str:
    """static/js/dom.js fmt() for the fixed-notation range (1e-3 <= |x| < 1e6)."""
    a = abs(x)
    assert 1e-3 <= a < 1e6, x
    decimals = max(0, digits - 1 - math.floor(math.log10(a)))
    s = f"{x:.{decimals}f}"
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return "0" if s == "-0" else s


def assert_clean(p: Page) -> None:
    assert not p.errors, "browser errors:\n" + "\n".join(p.errors)
    assert not p.external, "requests left localhost (no CDN allowed):\n" + "\n".join(p.external)


def wait_done(c, analysis_id: int) -> dict:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + 90
    while True:
        a = c.get(f"/analyses/{analysis_id}").raise_for_status().json()
        if a["status"] in ("done", "failed") or time.monotonic() > deadline:
            assert a["status"] == "done", a
            return a
        time.sleep(0.3)


def demo(c, T: str) -> dict:  # type: ignore[no-untyped-def]
    """The demo analysis of the thesis §5.4 motion with duration T (seeded on first start)."""
    trajs = c.get("/trajectories", params={"name": f"q1_quintic_T{T}s.csv", "limit": 10}).json()["items"]
    tid = next(t["id"] for t in trajs if t["name"] == f"q1_quintic_T{T}s.csv")
    items = c.get("/analyses", params={"limit": 500}).json()["items"]
    first = min(a["id"] for a in items if a["trajectory_id"] == tid)
    return wait_done(c, first)


@pytest.fixture(scope="module")
def reviewed(server) -> dict:  # type: ignore[no-untyped-def]
    """A fresh analysis of the demo T = 0.5 s motion (so the demo rows keep their review state)
    with one review, and everything the report should show about it, from the API."""
    with server.api() as c:
        base = demo(c, "0.5")
        a = (
            c.post("/analyses?wait=60", json={"trajectory_id": base["trajectory_id"]})
            .raise_for_status()
            .json()
        )
        a = wait_done(c, a["id"])
        comment = "Checked on the cart: slow the base joint down to T = 1 s."
        c.post(
            f"/analyses/{a['id']}/reviews", json={"decision": "changes_requested", "comment": comment}
        ).raise_for_status()
        return {
            "analysis": c.get(f"/analyses/{a['id']}").json(),
            "trajectory": c.get(f"/trajectories/{a['trajectory_id']}").json(),
            "system": c.get(f"/system-revisions/{a['system_revision_id']}").json(),
            "params": c.get(f"/parameter-set-revisions/{a['parameter_set_revision_id']}").json(),
            "comment": comment,
        }


def open_report(page: Page, analysis_id: int) -> None:
    page.goto(f"/analyses/{analysis_id}/report")
    page.page.wait_for_selector(".page-report[data-ready='1']", timeout=60_000)


def test_report_shows_the_apis_numbers_and_hashes_and_prints_to_pdf(page, reviewed):
    p = page.page
    a, s = reviewed["analysis"], reviewed["analysis"]["summary"]
    page.login("olga")
    open_report(page, a["id"])
    sentence = p.inner_text(".record .sentence")
    assert sentence.startswith("Tips over"), sentence
    assert f"minimum α̂ {fmt(s['min_alpha_hat'])} at {fmt(s['t_min_alpha_hat'])} s" in sentence
    text = p.inner_text(".record")
    assert f"{fmt(s['min_alpha_hat'], 4)} at {fmt(s['t_min_alpha_hat'], 4)} s" in text
    assert f"{fmt(s['min_margin_mm'], 4)} mm" in text
    hashes = {
        "trajectory": reviewed["trajectory"]["sha256"],
        "system": reviewed["system"]["sha256"],
        "params": reviewed["params"]["sha256"],
    }
    inputs = p.inner_text("table.inputs")
    for h in hashes.values():
        assert h in inputs
    assert reviewed["trajectory"]["name"] in inputs
    assert s["trajectory_sha256"] == hashes["trajectory"]
    history = p.inner_text(".record .history")
    assert reviewed["comment"] in history and "changes requested" in history and "e2e" in history
    for plot in ("#report-alpha", "#report-margins"):
        assert p.locator(f"{plot} canvas").count() == 1
    page.shot("20_report_desktop_default")
    assert_clean(page)

    # printed: the verdict, the hashes and the review, no navigation, no buttons
    pdf = ARTIFACTS / "20_report.pdf"
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    p.pdf(path=str(pdf), format="A4", print_background=True)
    if not shutil.which("pdftotext"):
        pytest.fail("pdftotext not found: install poppler-utils")
    printed = subprocess.run(
        ["pdftotext", str(pdf), "-"], check=True, capture_output=True, text=True
    ).stdout  # reading order: a table cell's lines stay together
    flat = " ".join(printed.split())
    assert f"minimum α̂ {fmt(s['min_alpha_hat'])} at {fmt(s['t_min_alpha_hat'])} s" in flat
    for h in hashes.values():
        assert h in printed, f"{h} not in the PDF text"
    assert reviewed["comment"] in flat
    for nav in ("Trajectories", "Parameter sets", "Identification", "Log out", "Print / save as PDF", "PNG"):
        assert nav not in printed, f"{nav!r} printed"
    # A4 between the 15 mm margins is 680 CSS px: wider content would be shrunk to fit
    p.emulate_media(media="print")
    p.set_viewport_size({"width": 680, "height": 960})
    assert p.evaluate("() => document.documentElement.scrollWidth") <= 680
    assert p.is_hidden("header.top") and p.is_hidden("#report-print") and p.is_hidden("#report-alpha-png")
    pages = subprocess.run(["pdfinfo", str(pdf)], check=True, capture_output=True, text=True).stdout
    n_pages = int(next(line.split()[-1] for line in pages.splitlines() if line.startswith("Pages:")))
    assert 1 <= n_pages <= 4, pages
    png = ARTIFACTS / "20_report_pdf_page"
    subprocess.run(["pdftoppm", "-png", "-r", "80", "-f", "1", "-l", "2", str(pdf), str(png)], check=True)
    assert (ARTIFACTS / "20_report_pdf_page-1.png").stat().st_size > 10_000


def test_report_png_button_downloads_the_plot(page, reviewed, tmp_path):
    p = page.page
    page.login("vic")
    open_report(page, reviewed["analysis"]["id"])
    with p.expect_download() as dl:
        p.click("#report-alpha-png")
    assert dl.value.suggested_filename == f"analysis{reviewed['analysis']['id']}_alpha_hat.png"
    out = tmp_path / "alpha.png"
    dl.value.save_as(out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])  # IHDR
    box = p.locator("#report-alpha canvas").bounding_box()
    assert width >= box["width"] and height > box["height"], (width, height, box)  # + title and legend
    assert len(data) > 15_000
    from PIL import Image

    img = Image.open(out).convert("RGB")
    colours = img.getcolors(maxcolors=1 << 20)
    assert colours and len(colours) > 50  # a drawing, not a blank canvas
    # the plot canvas is drawn with a white background (not transparent black) and the curve
    assert img.getpixel((2, 2)) == (255, 255, 255)
    with p.expect_download() as dl2:
        p.click("#report-margins-png")
    assert dl2.value.suggested_filename == f"analysis{reviewed['analysis']['id']}_margins.png"
    assert_clean(page)


def colour_counts(page: Page, selector: str, colours: dict[str, str]) -> dict[str, int]:
    """Pixels of the plot canvas close to each of the given #rrggbb colours."""
    return page.page.evaluate(
        """([sel, colours]) => {
      const c = document.querySelector(sel);
      const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      const rgb = (hex) => [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));
      const want = Object.entries(colours).map(([k, hex]) => [k, rgb(hex)]);
      const n = Object.fromEntries(want.map(([k]) => [k, 0]));
      for (let i = 0; i < d.length; i += 4) {
        if (d[i + 3] < 200) continue;
        for (const [k, [r, g, b]] of want) {
          if (Math.abs(d[i] - r) + Math.abs(d[i + 1] - g) + Math.abs(d[i + 2] - b) < 40) n[k]++;
        }
      }
      return n;
    }""",
        [selector, colours],
    )


def test_compare_overlays_two_analyses_of_one_system(page, server):
    p = page.page
    with server.api() as c:
        fast, slow = demo(c, "0.5"), demo(c, "1")
    page.login("vic")
    page.goto("/compare")
    p.wait_for_selector("#compare-pick option")
    p.select_option("#compare-pick", [str(fast["id"]), str(slow["id"])])
    p.click("form.compare-form button[type=submit]")
    lo, hi = sorted((fast["id"], slow["id"]))
    p.wait_for_url(f"**/compare?ids={lo},{hi}")
    p.wait_for_selector(".page-compare[data-ready='1']", timeout=60_000)
    legend = p.inner_text("#compare-alpha .u-legend")
    assert "q1_quintic_T0.5s.csv" in legend and "q1_quintic_T1s.csv" in legend
    colours = json.loads(p.get_attribute("#compare-alpha", "data-colours"))
    assert len(colours) == 2 and colours[0] != colours[1]
    counts = colour_counts(page, "#compare-alpha canvas", dict(zip(("fast", "slow"), colours, strict=True)))
    assert counts["fast"] > 200 and counts["slow"] > 200, counts

    # per-edge minimum margins: one column per analysis; their minimum is the API's min margin
    table = p.locator("table.edge-margins")
    assert table.locator("tbody tr").count() == 6
    for a in (fast, slow):
        cells = table.locator(f"td[data-analysis='{a['id']}']").all_inner_texts()
        assert len(cells) == 6
        lowest = min(cells, key=lambda x: float(x.replace(" mm", "")))
        assert lowest == f"{fmt(a['min_margin_mm'], 4)} mm", (cells, a["min_margin_mm"])
    assert p.locator("svg.edge-bars rect[data-analysis]").count() == 12

    # normalised time: both motions over 0..1; the x axis changes, both series stay
    xs_time = p.evaluate("() => document.querySelector('#compare-alpha').dataset.xmax")
    p.select_option("#compare-x", "norm")
    p.wait_for_function("() => document.querySelector('#compare-alpha').dataset.x === 'norm'")
    assert float(p.get_attribute("#compare-alpha", "data-xmax")) == pytest.approx(1.0)
    assert float(xs_time) == pytest.approx(1.0)  # the slower motion lasts 1 s
    counts = colour_counts(page, "#compare-alpha canvas", dict(zip(("fast", "slow"), colours, strict=True)))
    assert counts["fast"] > 200 and counts["slow"] > 200, counts
    page.shot("21_compare_desktop_default")
    assert_clean(page)


def test_compare_refuses_analyses_of_different_systems(page, server):
    p = page.page
    presets = resources.files("tipover.core.presets")
    doc = json.loads(presets.joinpath("roberta_p80_on_lynx.json").read_text())
    doc["name"] = "The second cart (e2e compare)"
    params = json.loads(presets.joinpath("roberta_reference_params.json").read_text())
    with server.api() as c:
        fast = demo(c, "0.5")
        sid = c.post("/systems", json={"document": doc}).raise_for_status().json()["id"]
        c.post(
            "/parameter-sets", json={"system_id": sid, "name": "e2e other cart", "document": params}
        ).raise_for_status()
        other = (
            c.post("/analyses?wait=60", json={"trajectory_id": fast["trajectory_id"], "system_id": sid})
            .raise_for_status()
            .json()
        )
        wait_done(c, other["id"])
    page.login("vic")
    page.goto(f"/compare?ids={fast['id']},{other['id']}")
    p.wait_for_selector(".page-compare .problem", timeout=60_000)
    msg = p.inner_text(".page-compare .problem")
    assert "different systems" in msg and doc["name"] in msg, msg
    assert p.locator("#compare-alpha canvas").count() == 0
    page.shot("22_compare_refused")
    assert_clean(page)


@pytest.mark.parametrize(("width", "height", "label"), [(1440, 900, "desktop"), (390, 844, "phone")])
def test_report_and_compare_screenshots(browser, server, reviewed, width, height, label):
    page = Page(browser, server, width=width, height=height)
    try:
        with server.api() as c:
            ids = f"{demo(c, '0.5')['id']},{demo(c, '1')['id']}"
        page.login("olga")
        open_report(page, reviewed["analysis"]["id"])
        # the plots fit the screen
        box = page.page.locator("#report-alpha canvas").bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= width
        page.shot(f"23_report_{label}_{width}x{height}")
        page.goto(f"/compare?ids={ids}")
        page.page.wait_for_selector(".page-compare[data-ready='1']", timeout=60_000)
        box = page.page.locator("#compare-alpha canvas").bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= width
        page.shot(f"24_compare_{label}_{width}x{height}")
        assert_clean(page)
    finally:
        page.close()
