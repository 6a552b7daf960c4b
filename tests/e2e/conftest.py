"""A real `tipover serve` (fresh SQLite data directory, embedded workers, demo data) and
Debian's headless Chromium driven by Playwright; screenshots go to tests/artifacts/e2e/."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "tests" / "artifacts" / "e2e"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
PASSWORD = "correct horse battery"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Server:
    base: str
    env: dict[str, str]
    admin_token: str
    live: str  # the live viser viewer (behind the login)

    def api(self) -> httpx.Client:
        return httpx.Client(
            base_url=self.base + "/api/v1",
            headers={"Authorization": f"Bearer {self.admin_token}"},
            timeout=60,
        )


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("e2e-data")
    port = free_port()
    env = os.environ | {
        "TIPOVER_DATA_DIR": str(data),
        "TIPOVER_WORKERS": "2",
        "TIPOVER_LIVE_VIEWER": "1",  # the live viewer on (served under /live/ behind the login)
    }
    tipover = [sys.executable, "-m", "tipover.app.cli"]
    log = open(data / "server.log", "wb")
    proc = subprocess.Popen(
        [*tipover, "serve", "--port", str(port)], env=env, stdout=log, stderr=subprocess.STDOUT
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                if httpx.get(base + "/api/v1/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(
                    "tipover serve did not come up:\n" + (data / "server.log").read_text()[-3000:]
                )
            time.sleep(0.2)
        token = subprocess.run(
            [*tipover, "token", "create", "--role", "admin", "--name", "e2e"],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
        srv = Server(base, env, token, f"{base}/live/")
        with srv.api() as c:
            for name, role in (("ada", "admin"), ("olga", "operator"), ("vic", "viewer")):
                c.post(
                    "/users", json={"username": name, "role": role, "password": PASSWORD}
                ).raise_for_status()
        yield srv
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"Chromium not found at {CHROMIUM}: install Debian's package 'chromium' (.ci/run does)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        yield b
        b.close()


class Page:
    """A browser page that records console errors, page errors, failed requests and every
    request leaving localhost (there must be none: no CDN)."""

    def __init__(self, browser, server: Server, width: int = 1366, height: int = 768) -> None:  # type: ignore[no-untyped-def]
        self.ctx = browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True)
        self.page = self.ctx.new_page()
        self.server = server
        self.errors: list[str] = []
        self.external: list[str] = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(f"console: {m.text}"))
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.on("request", self._request)

    def _request(self, req) -> None:  # type: ignore[no-untyped-def]
        url = req.url
        if not (url.startswith(self.server.base) or url.startswith(("data:", "blob:", "about:"))):
            self.external.append(url)

    def goto(self, path: str) -> None:
        self.page.goto(self.server.base + path)

    def login(self, username: str) -> None:
        self.goto("/login")
        self.page.fill("#username", username)
        self.page.fill("#password", PASSWORD)
        self.page.click("button[type=submit]")
        self.page.wait_for_selector("header.top:not([hidden])")

    def shot(self, name: str) -> Path:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTIFACTS / f"{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    def close(self) -> None:
        self.ctx.close()


@pytest.fixture
def page(browser, server: Server) -> Iterator[Page]:  # type: ignore[no-untyped-def]
    p = Page(browser, server)
    yield p
    p.close()
