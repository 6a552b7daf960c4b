"""Issue 13 (defects 6-7, "one time cursor"), in real headless Chromium against a real
`tipover serve`: hovering the α̂ plot moves the polygon readout and the 3D scene's time; the
3D scene's own time box moves the plot cursor; ←/→ step one sample (shift: ten); the page's
own playback moves everything; the URL keeps the zoom window and the cursor, and a permalink
restores both with the curves drawn.  Demo analysis 4: the T = 1 s motion, 1001 samples at
1 kHz (t_k = k ms).  Screenshots: tests/artifacts/e2e/13_linked_*.png."""

from __future__ import annotations

import re
from urllib.parse import parse_qs, urlparse

import pytest

from tipover.app.viz.scene import EDGE_PALETTE

from .conftest import ARTIFACTS, Page
from .test_operator_numbers import PIXELS, readout_t

DEMO = "/analyses/4"
DT = 1e-3  # s, its sample interval
SCENE_T = (
    "Number(document.querySelector('#scene-frame').contentDocument"
    ".querySelector('.mantine-Slider-root input[type=hidden]').value)"
)  # the 3D playback's time (s) in the page: viser's slider value


def cursor_t(p) -> float:  # type: ignore[no-untyped-def]
    return float(p.get_attribute("#cursor-time", "data-t"))


def scene_t(p) -> float:  # type: ignore[no-untyped-def]
    """The 3D playback's time (s): viser's slider value (recording time = motion time here)."""
    return float(
        p.frame_locator("#scene-frame").locator(".mantine-Slider-root input[type=hidden]").input_value()
    )


def open_linked(page: Page, path: str = DEMO) -> None:
    p = page.page
    page.goto(path)
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    p.wait_for_selector("#cursor-time[data-t]", timeout=30_000)
    p.wait_for_selector("#scene-frame[data-linked='1']", timeout=90_000)


def hover(p, frac: float) -> None:  # type: ignore[no-untyped-def]
    over = p.locator("#plot-alpha .u-over")
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    p.mouse.move(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)


@pytest.mark.parametrize("size", [(1440, 900), (390, 844)], ids=["desktop", "phone"])
def test_hover_moves_polygon_and_3d_and_the_3d_moves_the_cursor(browser, server, size):  # type: ignore[no-untyped-def]
    page = Page(browser, server, *size)
    try:
        p = page.page
        page.login("olga")
        open_linked(page)
        seen = []
        for frac in (0.25, 0.6):
            hover(p, frac)
            p.wait_for_timeout(150)
            t = cursor_t(p)
            assert readout_t(p) == pytest.approx(t, abs=5e-4)  # the polygon at the cursor's sample
            p.wait_for_function(
                f"t => Math.abs({SCENE_T} - t) < 1e-6",
                arg=t,
                timeout=5_000,
            )
            seen.append(t)
        assert seen[0] < seen[1] and 0.15 < seen[0] < 0.35 and 0.5 < seen[1] < 0.7, seen
        # the other way: typing a time into the 3D scene's own time box moves the page's cursor
        p.mouse.move(5, 5)
        box = p.frame_locator("#scene-frame").locator("input.mantine-NumberInput-input")
        box.fill("0.4")
        p.wait_for_function(
            "() => Math.abs(Number(document.querySelector('#cursor-time').dataset.t) - 0.4) < 1e-9"
        )
        assert readout_t(p) == pytest.approx(0.4, abs=5e-4)
        over = p.locator("#plot-alpha .u-over").bounding_box()
        cx = p.locator("#plot-alpha .u-cursor-x").bounding_box()
        assert abs(cx["x"] - (over["x"] + 0.4 * over["width"])) < 4, (cx, over)  # the plot cursor at 0.4 s
        # the page's playback at 0.25x drives the plots, the polygon and the 3D scene
        p.select_option("#cursor-speed", "0.25")
        # timed in the page (its frames are slow here: WebGL in software on a shared 2-core box)
        t_a, t_b, ms = p.evaluate("""() => new Promise((resolve) => {
          const b = document.querySelector('#cursor-play'), out = document.querySelector('#cursor-time');
          const t0 = Number(out.dataset.t), p0 = performance.now();
          b.click();
          setTimeout(() => { b.click(); resolve([t0, Number(out.dataset.t), performance.now() - p0]); }, 800);
        })""")
        assert t_a == pytest.approx(0.4, abs=1e-9) and t_b > t_a
        # 0.25x: never faster (a loaded machine only drops frames, so no lower bound)
        assert (t_b - t_a) / (ms / 1000) < 0.26, (t_a, t_b, ms)
        t = cursor_t(p)
        assert t == t_b
        p.wait_for_timeout(200)
        assert scene_t(p) == pytest.approx(t, abs=1e-6)
        p.locator(".card.scene").scroll_into_view_if_needed()
        p.wait_for_timeout(1500)  # the scene draws
        page.shot(f"13_linked_{size[0]}")
        p.screenshot(path=str(ARTIFACTS / f"13_linked_{size[0]}_view.png"))  # the scene in view
        assert not page.errors, page.errors
    finally:
        page.close()


def test_arrow_keys_step_one_sample_shift_ten(page):  # type: ignore[no-untyped-def]
    p = page.page
    page.login("olga")
    open_linked(page)
    hover(p, 0.5)
    p.wait_for_timeout(150)
    t0 = cursor_t(p)
    k0 = round(t0 / DT)
    assert t0 == pytest.approx(k0 * DT, abs=1e-9)  # a sample
    p.mouse.move(5, 5)  # keys alone from here
    for key, dk in (
        ("ArrowRight", 1),
        ("ArrowRight", 1),
        ("Shift+ArrowRight", 10),
        ("ArrowLeft", -1),
        ("Shift+ArrowLeft", -10),
    ):
        before = cursor_t(p)
        p.keyboard.press(key)
        p.wait_for_function(f"() => Number(document.querySelector('#cursor-time').dataset.t) !== {before!r}")
        k0 += dk
        assert cursor_t(p) == pytest.approx(k0 * DT, abs=1e-9), key
        assert readout_t(p) == pytest.approx(k0 * DT, abs=5e-4)
        assert p.inner_text("#cursor-time") == f"t = {k0} ms"
    p.wait_for_function(f"() => Math.abs({SCENE_T} - {k0 * DT}) < 1e-6")
    assert not page.errors, page.errors


def test_permalink_restores_zoom_and_cursor_with_the_curves_drawn(page, browser, server):  # type: ignore[no-untyped-def]
    p = page.page
    page.login("olga")
    page.goto(DEMO)
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
    over = p.locator("#plot-alpha .u-over")
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    y = box["y"] + box["height"] / 2
    with p.expect_response(re.compile(r".*/timeline/window\?.*t_min=.*")):
        p.mouse.move(box["x"] + 0.2 * box["width"], y)
        p.mouse.down()
        p.mouse.move(box["x"] + 0.5 * box["width"], y, steps=8)
        p.mouse.up()
    p.wait_for_function("() => document.querySelector('#plot-note').textContent.includes('every sample')")
    hover(p, 0.5)
    p.wait_for_timeout(100)
    t = cursor_t(p)
    # after the zoom the cursor still drives the 3D playback
    p.wait_for_selector("#scene-frame[data-linked='1']", timeout=90_000)
    hover(p, 0.5)
    p.wait_for_function(f"t => Math.abs({SCENE_T} - t) < 1e-6", arg=t, timeout=10_000)
    p.wait_for_function("() => new URLSearchParams(location.search).has('from')")
    p.wait_for_function(f"() => Number(new URLSearchParams(location.search).get('t')) === {t!r}")
    q = parse_qs(urlparse(p.url).query)
    lo, hi, tq = float(q["from"][0]), float(q["to"][0]), float(q["t"][0])
    assert 0.1 < lo < 0.3 and 0.4 < hi < 0.6 and lo < tq < hi, q
    note = p.inner_text("#plot-note")
    # a fresh browser, the link alone
    other = Page(browser, server, 1440, 900)
    try:
        o = other.page
        other.login("olga")
        o.goto(p.url)
        o.wait_for_selector(".page-analysis[data-ready='1']", timeout=60_000)
        o.wait_for_selector("#cursor-time[data-t]")
        assert cursor_t(o) == pytest.approx(tq, abs=1e-9)
        assert readout_t(o) == pytest.approx(tq, abs=5e-4)
        assert o.inner_text("#plot-note") == note  # the same window, every sample
        for sel, colours in (("#plot-alpha", ["#111111"]), ("#plot-edges", list(EDGE_PALETTE[:6]))):
            assert o.evaluate(PIXELS, [sel, colours]) > 0.8, sel  # the zoomed curves are drawn
        # the plot cursor stands at t, in the restored window
        ob, cx = (
            o.locator("#plot-alpha .u-over").bounding_box(),
            o.locator("#plot-alpha .u-cursor-x").bounding_box(),
        )
        assert abs(cx["x"] - (ob["x"] + (tq - lo) / (hi - lo) * ob["width"])) < 6, (cx, ob, lo, hi, tq)
        other.shot("13_linked_permalink")
        assert not other.errors, other.errors
    finally:
        other.close()
