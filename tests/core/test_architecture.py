"""core/ is pure computation: it imports only the numeric stack and the standard library."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "core"
ALLOWED = {"numpy", "numba", "pydantic", "pyarrow", "scipy", "core"}


def test_core_imports_no_web_database_worker_or_viz():
    bad = []
    for path in CORE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top not in ALLOWED and top not in sys.stdlib_module_names:
                    bad.append(f"{path.relative_to(CORE.parent)}: {name}")
    assert not bad, bad
