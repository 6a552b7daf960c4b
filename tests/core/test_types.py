"""core/ type-checks clean with mypy (configured in pyproject.toml, ``[tool.mypy]``).

mypy cannot follow the editable install's import hook, so the check runs on a tree that lays the
folders out as the wheel does (``tipover/core`` -> ``core/``), made of symbolic links.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_core_type_checks_clean(tmp_path: Path):
    package = tmp_path / "tipover"
    package.mkdir()
    (package / "core").symlink_to(ROOT / "core")
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"), "-p", "tipover.core"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout[-6000:] + r.stderr[-2000:]
    assert "Success: no issues found" in r.stdout
