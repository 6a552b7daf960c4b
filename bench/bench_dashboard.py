"""Dashboard benchmark: how fast the analysis page of a long analysis becomes interactive.

Run:  .venv/bin/python bench/bench_dashboard.py [--samples 100000] [--repeats 5]

Starts `tipover serve` (fresh data directory), uploads a reference analysis of 1,000 samples
and the measured one (--samples, default 10^5; also 10^6), waits for both, then opens each
analysis page in Debian's headless Chromium (Playwright, 1366x768) and measures, in the
browser, the time from navigation start to the page's ready mark (summary shown, the three
timeline plots drawn with data, the polygon view set): the page is interactive then.  Also
the first hover right after that mark (from the mousemove event's timestamp, so time the event
waited for a busy main thread counts, to the frame after the polygon readout changed: the
3D scene must not be loading then), and the time of one zoom (drag over a tenth of the α̂
plot until the refetched window is drawn).
Best and median of --repeats cold page loads (new browser context each: no HTTP cache).
Ratios to the 1,000-sample page are from the same run.  Prints a Markdown block.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from service_process import running_service  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
PASSWORD = "bench bench bench"


def trajectory_csv(samples: int) -> bytes:
    """A smooth 6-joint motion at 1 kHz, positions only (the engine derives q̇, q̈; a 10^6
    sample file with all three would pass the 200 MB upload limit)."""
    t = np.arange(samples) * 1e-3
    w = np.array([0.9, 1.3, 0.7, 2.1, 1.7, 2.9])
    a = np.array([1.2, 0.6, 0.9, 1.5, 1.0, 1.4])
    cols = np.column_stack([t, a * np.sin(np.outer(t, w))])
    header = ",".join(["t"] + [f"q{j + 1}" for j in range(6)])
    body = "\n".join(",".join(f"{v:.9g}" for v in row) for row in cols)
    return (header + "\n" + body + "\n").encode()


HOVER_JS = """() => {
  const over = document.querySelector('#plot-alpha .u-over');
  const out = document.querySelector('.polygon-readout');
  window.__hover = new Promise((resolve) => {
    let t0 = null;
    over.addEventListener('mousemove', (e) => { if (t0 === null) t0 = e.timeStamp; }, { capture: true });
    new MutationObserver((_, obs) => {
      if (t0 === null) return;
      obs.disconnect();
      requestAnimationFrame(() => resolve(performance.now() - t0));
    }).observe(out, { childList: true, characterData: true, subtree: true });
  });
}"""


def measure(browser, base: str, analysis_id: int) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    page = ctx.new_page()
    page.goto(base + "/login")
    page.fill("#username", "bench-ui")
    page.fill("#password", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_selector("header.top:not([hidden])")
    page.goto(f"{base}/analyses/{analysis_id}")
    page.wait_for_selector(".page-analysis[data-ready='1']", timeout=120_000)
    ready_ms = page.evaluate("performance.now()")  # since this navigation started
    box = page.locator("#plot-alpha .u-over").bounding_box()
    page.evaluate(HOVER_JS)
    page.mouse.move(box["x"] + 0.3 * box["width"], box["y"] + 40)
    hover_ms = page.evaluate("window.__hover")
    t0 = time.perf_counter()
    with page.expect_response(lambda r: "t_min=" in r.url) as resp:
        page.mouse.move(box["x"] + 0.45 * box["width"], box["y"] + 30)
        page.mouse.down()
        page.mouse.move(box["x"] + 0.55 * box["width"], box["y"] + 30, steps=4)
        page.mouse.up()
    resp.value.finished()
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    zoom_ms = (time.perf_counter() - t0) * 1000
    ctx.close()
    return ready_ms, hover_ms, zoom_ms


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as data:
        env = os.environ | {"TIPOVER_DATA_DIR": data}
        with running_service(env, data, role="admin") as svc:
            base, token = svc.base, svc.token
            c = httpx.Client(
                base_url=base + "/api/v1", headers={"Authorization": f"Bearer {token}"}, timeout=600
            )
            c.post(
                "/users", json={"username": "bench-ui", "role": "operator", "password": PASSWORD}
            ).raise_for_status()
            ids = {}
            for n in [1000, *a.samples]:
                tid = c.post(
                    "/trajectories", files={"file": (f"bench_{n}.csv", trajectory_csv(n), "text/csv")}
                )
                tid.raise_for_status()
                r = c.post("/analyses?wait=300", json={"trajectory_id": tid.json()["id"]})
                r.raise_for_status()
                assert r.json()["status"] == "done", r.json()
                ids[n] = r.json()["id"]
            from playwright.sync_api import sync_playwright

            results: dict[int, tuple[list[float], list[float], list[float]]] = {}
            with sync_playwright() as p:
                browser = p.chromium.launch(
                    executable_path=CHROMIUM,
                    args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
                )
                measure(browser, base, ids[1000])  # warm the server's caches once
                for _ in range(a.repeats):
                    for n, aid in ids.items():
                        for series, value in zip(
                            results.setdefault(n, ([], [], [])), measure(browser, base, aid), strict=True
                        ):
                            series.append(value)
                browser.close()
    ref = min(results[1000][0])
    print(
        f"### Dashboard ({time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores, Chromium headless, 1366x768)\n"
    )
    print(
        "| analysis | page interactive, best / median | ratio to 1,000 samples "
        "| first hover after ready, best / median / worst | zoom redraw, best / median |"
    )
    print("|---|---|---|---|---|")
    for n, (ready, hover, zoom) in results.items():
        print(
            f"| {n:,} samples | **{min(ready):.0f}** / {statistics.median(ready):.0f} ms | "
            f"{min(ready) / ref:.2f}x | {min(hover):.0f} / {statistics.median(hover):.0f} / "
            f"{max(hover):.0f} ms | {min(zoom):.0f} / {statistics.median(zoom):.0f} ms |"
        )


if __name__ == "__main__":
    main()
