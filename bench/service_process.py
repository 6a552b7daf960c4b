"""A real ``tipover serve`` for the service benchmarks: started, waited for, given a token, stopped.

Every service bench (bench_service, bench_security, bench_dashboard) measures a separate server
process with its own data directory, exactly as a user runs it.
"""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx

TIPOVER = str(Path(sys.executable).with_name("tipover"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Service:
    """A running server: its address, a token of ``role``, its process and log file."""

    base: str
    token: str
    process: subprocess.Popen[bytes]
    log_path: Path

    def log_tail(self, chars: int = 5000) -> str:
        return self.log_path.read_text(errors="replace")[-chars:]


@contextlib.contextmanager
def running_service(
    env: dict[str, str], data: str, *, role: str = "editor", args: tuple[str, ...] = ()
) -> Iterator[Service]:
    """``tipover serve`` on a free port with ``env`` (TIPOVER_DATA_DIR = ``data``), up within 60 s,
    with a token of ``role``; stopped by SIGTERM (killed after 60 s, saying so) on leaving.
    On an exception inside, the server's log tail goes to stderr."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    log_path = Path(data) / "server.log"
    with open(log_path, "wb") as log:
        server = subprocess.Popen(
            [TIPOVER, "serve", "--port", str(port), *args], env=env, cwd=data, stdout=log, stderr=log
        )
        try:
            for _ in range(600):
                try:
                    if httpx.get(f"{base}/api/v1/health", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.1)
            token = subprocess.run(
                [TIPOVER, "token", "create", "--role", role, "--name", "bench"],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            ).stdout.strip()
            service = Service(base, token, server, log_path)
            try:
                yield service
            except Exception:
                sys.stderr.write(service.log_tail())
                raise
        finally:
            server.terminate()
            try:
                server.wait(60)
            except subprocess.TimeoutExpired:
                print("warning: the server did not stop within 60 s of SIGTERM; killed", file=sys.stderr)
                server.kill()
