"""Printed login links open in a browser: ``tipover serve --host 0.0.0.0`` prints a link at an
address that answers (not http://0.0.0.0:PORT) and says TIPOVER_PUBLIC_URL sets it; with
TIPOVER_PUBLIC_URL set, ``serve`` and ``tipover user login-link`` print links at it.
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest

from tipover.app.accounts_cli import link_base
from tipover.app.config import Settings
from tipover.app.security import SESSION_COOKIE

from .test_crash_recovery import Procs, free_port, wait_until

API = "/api/v1"
LINK = re.compile(r"(\S+)/login/(\S+)")


def answers(p: subprocess.Popen[bytes], port: int) -> bool:
    assert p.poll() is None, f"tipover serve exited with {p.returncode}"
    with contextlib.suppress(httpx.HTTPError):
        return httpx.get(f"http://127.0.0.1:{port}{API}/health", timeout=1).status_code == 200
    return False


@contextmanager
def serving(
    tmp_path: Path, env: dict[str, str], name: str, port: int, *args: str
) -> Iterator[Callable[[], str]]:
    """``tipover serve --no-demo --port PORT ARGS`` while the block runs, from the moment it
    answers (its links are printed by then); yields what it printed so far, as a function."""
    with Procs(tmp_path) as procs:
        p = procs.start(name, ["tipover.app.cli", "serve", "--no-demo", "--port", str(port), *args], env)
        wait_until(f"{name} to answer", 90, lambda: answers(p, port))
        yield (tmp_path / f"{name}.log").read_text
        p.terminate()
        p.wait(30)


def redeem(url: str) -> httpx.Response:
    return httpx.get(url, follow_redirects=False, timeout=10)


@pytest.fixture
def env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("TIPOVER_")}
    return env | {
        "TIPOVER_DATA_DIR": str(tmp_path / "data"),
        "TIPOVER_WORKERS": "0",
        "TIPOVER_UPLOAD_PROCESSES": "0",
        "TIPOVER_LIVE_VIEWER": "0",
    }


def test_a_server_on_every_interface_prints_a_link_that_opens(env, tmp_path):
    with serving(tmp_path, env, "serve", free_port(), "--host", "0.0.0.0") as output:
        out = output()
        ((base, token),) = LINK.findall(out)
        ours = [line for line in out.splitlines() if "http" in line and "Uvicorn" not in line]
        assert ours and not any("0.0.0.0:" in line for line in ours), out
        assert "TIPOVER_PUBLIC_URL" in out, out
        r = redeem(f"{base}/login/{token}")  # the printed address itself, as a browser would
        assert r.status_code == 303 and r.cookies.get(SESSION_COOKIE), r.text
        assert redeem(f"{base}/login/{token}").status_code == 401  # one-time


def test_the_public_url_is_in_every_printed_link(env, tmp_path):
    port = free_port()
    public = f"http://tipover.example:{port}"
    env = env | {"TIPOVER_PUBLIC_URL": public + "/"}
    local = f"http://127.0.0.1:{port}"  # the same server (tipover.example does not resolve here)
    with serving(tmp_path, env, "first", port, "--host", "0.0.0.0") as output:
        out = output()
        ((base, token),) = LINK.findall(out)
        assert base == public, out
        assert "TIPOVER_PUBLIC_URL" not in out  # nothing to explain: it is set
        assert redeem(f"{local}/login/{token}").status_code == 303
    cli = subprocess.run(
        [sys.executable, "-m", "tipover.app.cli", "user", "login-link", "admin"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert cli.returncode == 0, cli.stderr
    ((base, token),) = LINK.findall(cli.stdout)
    assert base == public, cli.stdout
    with serving(tmp_path, env, "later", port, "--host", "0.0.0.0") as output:
        assert redeem(f"{local}/login/{token}").status_code == 303
        assert f"--base-url {public}" in output()  # a later start's hint names it too


@pytest.mark.parametrize(
    "host,expected",
    [
        ("0.0.0.0", "http://127.0.0.1:8000"),
        ("::", "http://[::1]:8000"),
        ("::1", "http://[::1]:8000"),
        ("box.local", "http://box.local:8000"),
    ],
)
def test_link_base_without_a_public_url(host, expected):
    base, note = link_base(None, host, 8000)
    assert base == expected
    assert (note is not None) == (host in ("0.0.0.0", "::"))
    assert link_base("https://tipover.example.org/", host, 8000) == ("https://tipover.example.org", None)


def test_public_url_must_be_an_http_url(env):
    with pytest.raises(ValueError, match="public_url"):
        Settings(public_url="tipover.example.org")
    bad = subprocess.run(
        [sys.executable, "-m", "tipover.app.cli", "serve", "--no-demo"],
        env=env | {"TIPOVER_PUBLIC_URL": "tipover.example.org"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and bad.stderr.splitlines() == [
        "tipover: error: TIPOVER_PUBLIC_URL: must be an http:// or https:// URL, e.g. "
        "https://tipover.example.org (got 'tipover.example.org')"
    ], bad.stderr


def test_compose_restarts_every_service_and_prints_links_at_the_published_port():
    yaml = pytest.importorskip("yaml")
    compose = yaml.safe_load((Path(__file__).parents[2] / "compose.yaml").read_text())
    services = compose["services"]
    restart = {name: s.get("restart") for name, s in services.items()}
    assert restart == dict.fromkeys(services, "unless-stopped")
    api = services["api"]
    public = re.fullmatch(r"\$\{TIPOVER_PUBLIC_URL:-(.+)\}", api["environment"]["TIPOVER_PUBLIC_URL"])
    assert public, api["environment"]
    published = {p.split(":")[0] for p in api["ports"]}
    assert httpx.URL(public[1]).port is not None and str(httpx.URL(public[1]).port) in published
    Settings(public_url=public[1])  # a valid value
