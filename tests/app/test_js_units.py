"""The dashboard's JavaScript unit tests (static/js/tests/*.test.js), run by Node's built-in
test runner so that ``make test`` (pytest) runs them too; a failure shows node's output."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
JS_TESTS = ROOT / "static" / "js" / "tests"


def test_js_unit_tests_pass() -> None:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node not found: the dashboard's unit tests need Node 20 (README)")
    files = sorted(JS_TESTS.glob("*.test.js"))
    assert files, f"no JavaScript tests in {JS_TESTS}"
    r = subprocess.run(
        [node, "--test", *map(str, files)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, f"node --test failed ({r.returncode}):\n{r.stdout[-8000:]}\n{r.stderr[-2000:]}"
    assert "# fail 0" in r.stdout and "# pass 0" not in r.stdout, r.stdout[-2000:]
