"""Recorded runs in the dashboard (issue 16), in real Chromium against `tipover serve`: a ROS 2
MCAP bag (JointState + Imu, written by rosbags' writer) uploaded through the trajectories page
with a low-pass cut-off chosen in the options; the analysis page names the floor the IMU gave
and the filter, its headline numbers equal the API's, and the MCAP (Foxglove) download is the
timeline as an MCAP file.  A CSV analysed on a floor slope typed in the form; the advisor's
steepest safe slope on the page equals ``POST /advice``.  A bag with an IMU plus a typed slope
fails with the engine's words on the page.  Screenshots at 1366x800 and 390x844 go to
/tmp/shots-runs/ (look at them)."""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np

from tests.core import bag_cases
from tipover.core.model.system import load_system

from .conftest import Page
from .test_dashboard import assert_clean, csv_bytes

SHOTS = Path("/tmp/shots-runs")
ROLL_DEG, PITCH_DEG = 1.5, -2.5  # the IMU's constant attitude


def shot(page: Page, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.page.evaluate("window.scrollTo(0, 0)")
    page.page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)


def mcap_bag(tmp: Path) -> Path:
    """1 s at 200 Hz: q1 swings, the platform pitched and rolled as an IMU says (header stamps)."""
    bag = bag_cases.Bag("mcap")
    names = load_system().joint_names
    quat = bag_cases.quaternion_xyzw(math.radians(ROLL_DEG), math.radians(PITCH_DEG), 0.3)
    for i in range(201):
        ns = bag_cases.EPOCH_NS + i * 5_000_000
        q = np.array([1.2 * math.sin(math.pi * i / 200) ** 2, 0.3, 1.4, 0.0, 0.8, 0.0])
        bag.add("/joint_states", bag_cases.JOINT_STATE, bag_cases.joint_state(bag.store, ns, names, q), ns)
        bag.add("/imu", bag_cases.IMU, bag_cases.imu(bag.store, ns, quat), ns)
    return bag_cases.storage_file(bag.write(Path(tempfile.mkdtemp(dir=tmp)) / "run"))


def upload_through_form(
    page: Page, path: Path, cutoff: str = "", roll: str = "", pitch: str = "", shots: str | None = None
) -> None:
    p = page.page
    page.goto("/trajectories")
    p.set_input_files("#file", str(path))
    p.click("details.upload-options > summary")
    p.fill("#opt-cutoff", cutoff)
    p.fill("#opt-roll", roll)
    p.fill("#opt-pitch", pitch)
    if shots:
        shot(page, f"{shots}_1366")
        p.set_viewport_size({"width": 390, "height": 844})
        shot(page, f"{shots}_390")
        assert p.evaluate("document.documentElement.scrollWidth") <= 390
        p.set_viewport_size({"width": 1366, "height": 800})
    p.click("form.upload button[type=submit]")


def analysis_shown(page: Page) -> dict:
    """Wait for the analysis page; the API's analysis of that id."""
    p = page.page
    p.wait_for_url(re.compile(r".*/analyses/\d+$"), timeout=60_000)
    p.wait_for_selector(".page-analysis[data-ready='1']", timeout=90_000)
    analysis_id = int(re.search(r"/analyses/(\d+)", p.url).group(1))  # the page may add ?t=<cursor>
    with page.server.api() as c:
        return c.get(f"/analyses/{analysis_id}").json()


def summary_row(p, key: str) -> str:  # type: ignore[no-untyped-def]
    return p.inner_text(f".summary dl.kv dt:text-is('{key}') + dd")


def test_a_bag_through_the_dashboard(page, tmp_path):
    p = page.page
    page.login("ada")
    bag = mcap_bag(tmp_path)
    upload_through_form(page, bag, cutoff="auto", shots="00_upload_options")
    a = analysis_shown(page)
    s = a["summary"]
    floor = s["floor"]
    assert floor["source"] == "attitude"
    assert abs(floor["roll_deg_min"] - ROLL_DEG) < 1e-9 and abs(floor["pitch_deg_max"] - PITCH_DEG) < 1e-9
    shown = summary_row(p, "floor")
    assert (
        "attitude per sample" in shown and f"roll {ROLL_DEG:g}" in shown and f"pitch {PITCH_DEG:g}" in shown
    )
    assert "fs / 40" in summary_row(p, "derivatives") and "fs / 40" in s["derivative_method"]
    assert f"{s['min_alpha_hat']:.4g}" in summary_row(p, "min α̂")
    shot(page, "01_bag_analysis_1366")
    p.set_viewport_size({"width": 390, "height": 844})
    shot(page, "02_bag_analysis_390")
    p.set_viewport_size({"width": 1366, "height": 800})

    link = p.locator("a", has_text="MCAP (Foxglove)")
    with page.server.api() as c:
        r = c.get(link.get_attribute("href").removeprefix("/api/v1"))
    assert r.status_code == 200 and r.content.startswith(b"\x89MCAP0\r\n")

    # the trajectory's page says how it was read
    page.goto(f"/trajectories/{a['trajectory_id']}")
    p.wait_for_selector("dl.kv dt:text-is('derivatives')")
    reading = p.inner_text("dl.kv dt:text-is('derivatives') + dd")
    assert reading.startswith("measured velocities where given, low-pass at fs / 40 — q low-pass"), reading

    # the same bag and an explicitly typed slope: ambiguous; the analysis fails saying so
    upload_through_form(page, bag, roll="3")
    p.wait_for_url(re.compile(r".*/analyses/\d+$"), timeout=60_000)
    p.wait_for_selector("h2:text-is('The analysis failed')", timeout=90_000)
    assert "ambiguous floor" in p.inner_text("main"), p.inner_text("main")
    shot(page, "05_ambiguous_floor_1366")
    assert_clean(page)


def test_a_floor_slope_typed_in_the_form_and_the_advisor(page, tmp_path):
    p = page.page
    page.login("ada")
    path = tmp_path / "swing_T3.0.csv"
    path.write_bytes(csv_bytes(3.0, 200.0))  # slow enough to be safe on a level floor
    upload_through_form(page, path, roll="2", pitch="4")
    a = analysis_shown(page)
    assert a["options"]["floor_slope_deg"] == [2.0, 4.0]
    floor = a["summary"]["floor"]
    assert (floor["source"], floor["roll_deg"], floor["pitch_deg"]) == ("option", 2.0, 4.0)
    assert "roll 2°, pitch 4°" in summary_row(p, "floor") and "option" in summary_row(p, "floor")

    with page.server.api() as c:
        want = c.post(
            "/advice",
            json={
                "trajectory_id": a["trajectory_id"],
                "margin": {"kind": "alpha_hat", "value": 0},
                "payload_com": [0, 0, 0.05],
                "floor_slope_deg": [2, 4],
            },
        ).json()
    if not p.is_visible("section.advice button[type=submit]"):
        p.click(".headline-details > summary")  # a safe motion: the advisor sits in the details
    p.click("section.advice button[type=submit]")
    p.wait_for_selector(".advice-out strong:text-is('Floor: ')", timeout=60_000)
    text = p.inner_text(".advice-out")
    slope = want["slope"]
    assert slope["max_slope_deg"] is not None, slope
    assert f"steepest safe slope {slope['max_slope_deg']:.3g}°" in text, text
    assert f"nose down {slope['axes']['pitch_nose_down']['max_slope_deg']:.3g}°" in text, text
    shot(page, "03_slope_advice_1366")
    p.set_viewport_size({"width": 390, "height": 844})
    shot(page, "04_slope_advice_390")
    assert p.evaluate("document.documentElement.scrollWidth") <= 390  # nothing runs off a phone
    assert_clean(page)
