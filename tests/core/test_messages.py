"""Error messages a user reads say each thing once and point at no source file: ``tipover
analyze`` on a CSV with a column for a joint the robot does not have, or an unknown column;
:class:`InputError`'s one-line form; and a scan of the messages raised in ``core/`` and ``app/``.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tipover.core.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
HEADER = "t,q1,q2,q3,q4,q5,q6"
SOURCE_FILE = re.compile(r"\b(?:core|app|tests|static)/[\w/]+\.(?:py|js)\b|\bsee core/|\b\w+\.py\b")


def analyze(tmp_path: Path, header: str) -> subprocess.CompletedProcess[str]:
    """``tipover analyze`` on a three-sample CSV with ``header`` (zeros), as a user runs it."""
    n = len(header.split(","))
    rows = [",".join([f"{0.1 * k:g}"] + ["0"] * (n - 1)) for k in range(3)]
    path = tmp_path / "traj.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    cmd = [
        sys.executable,
        "-m",
        "tipover.core.cli",
        "analyze",
        str(path),
        "--summary",
        str(tmp_path / "s.json"),
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)


def error_line(p: subprocess.CompletedProcess[str]) -> str:
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    return lines[0]


@pytest.mark.parametrize("column", ["q33", "q7", "qd9", "qdd12_deg"])
def test_a_column_for_a_joint_the_robot_lacks_is_named_once(tmp_path, column):
    line = error_line(analyze(tmp_path, f"{HEADER},{column}"))
    assert line.count(repr(column)) == 1, line
    assert "column 'q" not in line, line  # no "column 'q33': column 'q33'"
    number = re.search(r"\d+", column)[0]
    assert f"traj.csv, line 1: {column!r} is for joint {number}, but the system has 6 joints" in line, line


def test_an_unknown_column_is_named_once_and_the_accepted_ones_are_spelled_out(tmp_path):
    line = error_line(analyze(tmp_path, f"{HEADER},grip_force"))
    assert line.startswith(
        "tipover: error: traj.csv, line 1: unknown column 'grip_force'; accepted: t, q1..q6"
    )
    assert line.count("grip_force") == 1, line
    for name in (
        "payload_mass",
        "payload_x,payload_y,payload_z",
        "payload_iyz",
        "x,y,phi",
        "theta_l,theta_r",
    ):
        assert name in line
    assert not SOURCE_FILE.search(line), line


def test_input_error_names_each_place_once():
    assert str(InputError("unknown column 'q33'", source="a.csv", row=1, column="q33")) == (
        "a.csv, line 1: unknown column 'q33'"
    )
    assert str(InputError("not a number: 'x'", source="a.csv", row=3, column="q2", hint="fix it")) == (
        "a.csv, line 3, column 'q2': not a number: 'x' (fix it)"
    )
    assert (
        str(InputError("std must be an object", source="p.json", field="std"))
        == "p.json: std must be an object"
    )
    assert (
        str(InputError("is negative", source="p.json", field="std.mR")) == "p.json, field std.mR: is negative"
    )
    # a field named only as part of a longer one, or a letter of a word, is still given
    assert "field t:" in str(InputError("the time runs backwards", field="t"))
    assert "field links[0][9]:" in str(InputError("links[0] is odd", field="links[0][9]"))
    # the machine-readable form keeps every field
    assert InputError("unknown column 'q33'", row=1, column="q33").to_dict()["column"] == "q33"


def _strings(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every string in a module but its docstrings (f-string parts included):
    messages are often built from pieces (``accepted = (...)`` then ``InputError(f"...{accepted}")``)."""
    tree = ast.parse(path.read_text(), str(path))
    docs = {
        id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)
    }
    return [
        (n.lineno, n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs
    ]


# strings that name a source file and are no user's message
NOT_MESSAGES = {
    ("app/web/viser_client.py", ": update app/web/viser_client.py for this viser version"),  # a maintainer's
    ("app/web/routes.py", "setup.py"),  # a path it looks for
    # the recipe of the reference geometry, in its provenance
    ("core/presets/reference_model.py", "cylinders along the MDH geometry (core/presets/reference_model.py)"),
}


def test_no_message_points_at_a_source_file():
    found = [
        f"{rel}:{line}: {text!r}"
        for folder in ("core", "app")
        for path in sorted((ROOT / folder).rglob("*.py"))
        for rel in [str(path.relative_to(ROOT))]
        for line, text in _strings(path)
        if SOURCE_FILE.search(text) and (rel, text) not in NOT_MESSAGES
    ]
    assert not found, "\n".join(found)
