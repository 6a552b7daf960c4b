"""URDF systems in the dashboard (issue 15 item 4), in real Chromium against `tipover serve`: an
admin imports TIAGo's robot description package through the systems page's form (the file
input set, the options typed), lands on the new system's page, and what it shows is checked
against the API's document: the trajectory coordinates (q1..qn and joint names, in order), the
held wheel joints, the six-point support polygon and its contact links, the platform mass to
the shown precision, the URDF's and the package's sha256. A bad import (contacts "nope") shows
the service's message naming the link beside the form; a new revision from a package redraws
the page. Screenshots at 1366x800 and 390x844 go to /tmp/shots-urdf/ (look at them)."""

from __future__ import annotations

import re
import tarfile
from pathlib import Path

import pytest

from tests.core.urdf_cases import SHARE, TIAGO_CONTACTS

from .conftest import Page
from .test_dashboard import assert_clean

ERD = "example-robot-data"
URDF = f"{ERD}/robots/tiago_description/robots/tiago_no_hand.urdf"
CONTACTS = ",".join(TIAGO_CONTACTS)
SHOTS = Path("/tmp/shots-urdf")


@pytest.fixture(scope="module")
def tiago_package(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tiago_description packed as a user would (package:// paths resolve inside the archive)."""
    path = tmp_path_factory.mktemp("pkg") / "tiago_description.tar.gz"
    with tarfile.open(path, mode="w:gz") as tar:
        tar.add(SHARE / ERD / "robots" / "tiago_description", arcname=f"{ERD}/robots/tiago_description")
    return path


def shot(page: Page, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.page.evaluate("window.scrollTo(0, 0)")  # else the sticky header lands mid-page in the shot
    page.page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)


def fill_form(p, package: Path, contacts: str) -> None:  # type: ignore[no-untyped-def]
    p.set_input_files("#pkg-file", str(package))
    p.fill("#pkg-contacts", contacts)
    p.fill("#pkg-urdf", URDF)


def bad_import(page: Page, package: Path) -> str:
    """Contacts "nope": the service's 422, in words beside the form; the form usable again."""
    p = page.page
    fill_form(p, package, "nope")
    p.click("form.package-import button[type=submit]")
    p.wait_for_selector(".package-result .problem", timeout=60_000)
    text = p.inner_text(".package-result")
    assert "not imported" in text and "See Contact links below" in text, text
    # the service names the option (field "contacts"): its message sits under that input
    note = p.inner_text("#pkg-contacts-error")
    assert "contact link 'nope' is not a link of the URDF" in note, note
    assert "How to fix: links: base_link, base_footprint" in note, note  # the service's hint
    assert p.get_attribute("#pkg-contacts", "aria-invalid") == "true"
    text += "\n" + note
    assert p.is_enabled("form.package-import button[type=submit]")
    assert p.get_attribute("form.package-import", "aria-busy") is None
    # the 422 answer is logged by the browser as a failed resource; expected
    page.errors[:] = [e for e in page.errors if "422" not in e]
    return text


def no_horizontal_scroll(p) -> None:  # type: ignore[no-untyped-def]
    width = p.evaluate("document.documentElement.scrollWidth")
    culprits = p.evaluate(
        "() => [...document.querySelectorAll('main *')].filter(e => e.getBoundingClientRect().right > 391)"
        ".slice(0, 3).map(e => e.tagName + '.' + e.className)"
    )
    assert width <= 390, (width, culprits)


def test_import_a_tiago_package_through_the_form(browser, server, tiago_package):  # type: ignore[no-untyped-def]
    page = Page(browser, server, width=1366, height=800)
    try:
        p = page.page
        page.login("ada")
        page.goto("/systems")
        p.wait_for_selector("form.package-import")
        # a missing file is said before anything is sent
        p.fill("#pkg-contacts", "wheel_left_link")
        p.click("form.package-import button[type=submit]")
        assert "Choose the package file" in p.inner_text("[data-field=file] .field-error")
        assert p.get_attribute("#pkg-file", "aria-invalid") == "true"

        bad_import(page, tiago_package)
        shot(page, "form_error_1366")

        fill_form(p, tiago_package, CONTACTS)
        p.fill("#pkg-name", "TIAGo e2e")
        p.click("form.package-import button[type=submit]")
        assert p.inner_text("form.package-import button[type=submit]") == "Importing…"
        p.wait_for_url(re.compile(r".*/systems/\d+$"), timeout=90_000)
        sid = int(p.url.rsplit("/", 1)[1])
        p.wait_for_selector(".tree-system table.coordinates")
        with server.api() as c:
            system = c.get(f"/systems/{sid}").json()
        doc = system["latest"]["document"]
        tree = doc["arm"]["tree"]
        assert system["name"] == "TIAGo e2e"

        # the wrench frame and units, the tree under the platform
        assert tree["base_link"] == "base_footprint"
        assert "base_footprint" in p.inner_text(".wrench-frame") and "z up" in p.inner_text(".wrench-frame")
        facts = p.inner_text(".system-facts")
        assert "angles rad" in facts and "moments N·m" in facts
        assert "platform (base link base_footprint)" in p.inner_text(".kin-tree .root")
        assert p.eval_on_selector_all(".kin-tree li", "ls => ls.map(l => l.dataset.joint)") == [
            b["joint"] for b in tree["bodies"]
        ]  # TIAGo's bodies are listed depth first already
        torso = p.inner_text(".kin-tree li[data-joint=torso_lift_joint] > .node")
        assert "prismatic" in torso and "q1" in torso and "0 … 0.35 m" in torso, torso
        assert "rad" in p.inner_text(".kin-tree li[data-joint=arm_1_joint] > .node")

        # every coordinate: its CSV column and joint name, in order
        coords = [b for b in tree["bodies"] if not b.get("mimic")]
        shown = p.eval_on_selector_all(
            "table.coordinates tbody tr",
            "trs => trs.map(r => [r.dataset.column, r.dataset.joint, r.innerText])",
        )
        assert [s[:2] for s in shown] == [[f"q{i + 1}", b["joint"]] for i, b in enumerate(coords)]
        assert [s[2].split("\t")[1].strip() for s in shown] == [b["joint"] for b in coords]
        assert "prismatic" in shown[0][2] and "m" in shown[0][2].split("\t")[3]

        # held joints (the wheels), the support polygon from above and its contact links
        held = p.eval_on_selector_all("table.held tbody tr", "trs => trs.map(r => r.dataset.joint)")
        assert held == list(tree["held"]) and {"wheel_left_joint", "wheel_right_joint"} <= set(held)
        poly = doc["platform"]["support_polygon"]
        assert len(poly) == 6
        assert p.locator("svg.support-polygon line.edge").count() == 6
        assert p.locator("svg.support-polygon circle.vertex").count() == 6
        assert p.locator("table.points tbody tr").count() == 6
        contacts = p.eval_on_selector_all(".contact-list code", "cs => cs.map(c => c.textContent)")
        assert contacts == doc["platform"]["contacts"] == CONTACTS.split(",")

        # the platform's mass to the shown precision, its COM; where it came from
        body = doc["platform"]["bodies"][0]
        mass = p.inner_text(".platform-mass")
        assert mass.endswith(" kg") and float(mass[:-3]) == float(f"{body['mass']:.4g}"), mass
        assert f"{body['com'][2]:.4g}" in p.inner_text(".platform-com")
        source = p.inner_text(".source-facts")
        assert "tiago_no_hand.urdf" in source and doc["source"]["sha256"] in source
        assert system["latest"]["package_key"] in p.inner_text(".package-sha")
        shot(page, "system_1366")
        assert_clean(page)

        # a new revision from a package: the head held, so two coordinates fewer
        p.wait_for_selector("form.package-import")
        assert p.input_value("#pkg-contacts") == ", ".join(CONTACTS.split(","))
        assert p.input_value("#pkg-urdf") == URDF
        p.set_input_files("#pkg-file", str(tiago_package))
        p.fill("#pkg-hold", "head_1_joint=0, head_2_joint=0.1")
        p.click("form.package-import button[type=submit]")
        p.wait_for_selector(".doc-view h3:has-text('Revision 2')", timeout=90_000)
        p.wait_for_selector(".tree-system table.held tbody tr[data-joint=head_2_joint]")
        rev2 = server.api().get(f"/systems/{sid}").json()["latest"]
        assert rev2["revision"] == 2
        assert p.locator("table.coordinates tbody tr").count() == len(coords) - 2
        assert "0.1" in p.inner_text("table.held tbody tr[data-joint=head_2_joint]")
        assert "head_1_joint = 0" in p.inner_text(".source-facts")
        assert_clean(page)
    finally:
        page.close()

    phone = Page(browser, server, width=390, height=844)
    try:
        p = phone.page
        phone.login("ada")
        phone.goto(f"/systems/{sid}")
        p.wait_for_selector(".tree-system table.coordinates")
        no_horizontal_scroll(p)
        shot(phone, "system_390")
        phone.goto("/systems")
        p.wait_for_selector("form.package-import")
        bad_import(phone, tiago_package)
        no_horizontal_scroll(p)
        shot(phone, "form_error_390")
        assert_clean(phone)
    finally:
        phone.close()


def test_the_mdh_system_page_has_no_tree_and_viewers_get_no_import_form(page, server):  # type: ignore[no-untyped-def]
    p = page.page
    page.login("vic")
    page.goto("/systems")
    p.wait_for_selector("table.list tbody tr")
    assert p.locator("form.package-import").count() == 0
    page.goto("/systems/1")
    p.wait_for_selector("table.mdh")
    assert p.locator(".kin-tree").count() == 0 and p.locator("form.package-import").count() == 0
    assert p.locator("svg.support-polygon line.edge").count() == 6
    assert_clean(page)
