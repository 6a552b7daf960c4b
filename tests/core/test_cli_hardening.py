"""``tipover`` on hostile or mistaken input, run as a user runs it (a real process): every
malformed JSON file (system, parameters, sensor, trajectory, program) and every unknown output
suffix is exit code 2 with one line on stderr that names the file or option, the problem and
where; never a traceback (security issue 12, items 7 and 12)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tipover.core.errors import InputError
from tipover.core.jsonfile import MAX_DEPTH, parse_json, too_deep

EXAMPLES = Path(__file__).resolve().parents[2] / "core" / "presets" / "examples"
TRAJ = EXAMPLES / "q1_quintic_T0.5.csv"


def tipover(command: str, *args: object) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "tipover.core.cli", command, *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def assert_one_line_error(r: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    assert r.returncode == 2, (r.returncode, r.stderr[-3000:])
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("tipover: error:"), r.stderr[-3000:]
    for needle in needles:
        assert needle in r.stderr, (needle, r.stderr)


DEEP = "[" * 100_000
BIG_INT = '{"format": "standard",\n "mass": ' + "9" * 5000 + "}"
SYNTAX = '{"format": "standard",\n "links": [1, 2,, 3]\n}'


def identify_args(d: Path, *extra: object) -> list[object]:
    (d / "offset.csv").write_text("t,fx,fy,fz,mx,my,mz\n0,0,0,0,0,0,0\n")
    (d / "log.csv").write_text("t,q1,q2,q3,q4,q5,q6,fx,fy,fz,mx,my,mz\n0,0,0,0,0,0,0,0,0,0,0,0,0\n")
    return ["--offset", d / "offset.csv", d / "log.csv", *extra]


CASES = {
    "analyze --system": lambda d, f: ("analyze", TRAJ, "--system", f),
    "analyze --params": lambda d, f: ("analyze", TRAJ, "--params", f),
    "analyze TRAJECTORY": lambda d, f: ("analyze", f),
    "advise --system": lambda d, f: ("advise", TRAJ, "--system", f),
    "advise --params": lambda d, f: ("advise", TRAJ, "--params", f),
    "advise PROGRAM": lambda d, f: ("advise", f),
    "identify --system": lambda d, f: ("identify", *identify_args(d, "--system", f)),
    "identify --params": lambda d, f: ("identify", *identify_args(d, "--params", f)),
    "identify --sensor": lambda d, f: ("identify", *identify_args(d, "--sensor", f)),
}


@pytest.mark.parametrize("where", CASES)
@pytest.mark.parametrize(
    ("content", "needles"),
    [
        (DEEP, (f"nesting deeper than {MAX_DEPTH} levels", "line 1", f"column {MAX_DEPTH + 1}")),
        (BIG_INT, ("integer with more than 4300 digits", "line 2", "column 10")),
        (SYNTAX, ("invalid JSON", "line 2", "column 17")),
    ],
    ids=["deep", "big-int", "syntax"],
)
def test_malformed_json_anywhere_is_exit_2_one_line_naming_file_and_place(tmp_path, where, content, needles):
    f = tmp_path / "bad.json"
    f.write_text(content)
    r = tipover(*CASES[where](tmp_path, f))
    assert_one_line_error(r, "bad.json", *needles)
    assert "set_int_max_str_digits" not in r.stderr and "RecursionError" not in r.stderr


def test_deep_nesting_inside_strings_is_only_text():
    doc = parse_json('{"note": "' + "[" * 10_000 + '", "x": "\\"[[["}', "s.json")
    assert doc["note"] == "[" * 10_000 and doc["x"] == '"[[['
    ok = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert parse_json(ok, "ok.json") is not None and too_deep(ok.encode()) is None
    over = "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)
    assert too_deep(over.encode()) == MAX_DEPTH
    # the parity of escaped quotes: "\\" ends the string, so the brackets after it count
    tricky = '["\\\\", ' + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5) + "]"
    with pytest.raises(InputError, match="nesting deeper"):
        parse_json(tricky, "t.json")


def test_the_depth_check_finds_a_deep_spot_at_the_end_of_a_long_document():
    """A 10 MB document of many shallow arrays (a long ROS trajectory), with and without
    escapes: nothing is too deep, and a deep spot at its very end is found where it is.  (Its
    cost next to ``json.loads`` is a benchmark matter, not a test's.)"""
    point = b'{"positions": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], "time_from_start": {"sec": 1, "nanosec": 2}},'
    data = b'{"points": [' + point * (10_000_000 // len(point)) + b"{}]}"
    # "n\"[{\\": an escaped quote, brackets and an escaped backslash inside a string
    escaped = data.replace(b'"nanosec"', b'"n\\"[{\\\\"')
    for doc in (data, escaped):
        assert too_deep(doc) is None
        json.loads(doc)  # and it is valid JSON
        deep = doc[:-2] + b"[" * 300 + b"]" * 300 + b"]}"
        assert too_deep(deep) == len(doc) - 2 + MAX_DEPTH - 2  # levels: {, [ then the new ones


@pytest.mark.parametrize(
    ("command", "option", "accepted"),
    [
        ("analyze", "--out", ".csv, .parquet"),
        ("analyze", "--summary", ".json"),
        ("advise", "--out-retimed", ".csv, .parquet"),
        ("identify", "--out", ".json"),
        ("identify", "--report", ".html"),
        ("identify", "--report-json", ".json"),
    ],
)
def test_an_unknown_output_suffix_is_refused_before_any_work(tmp_path, command, option, accepted):
    """Checked first: the trajectory (or log) does not even exist, yet the error is the
    output's; and nothing is written."""
    out = tmp_path / "result.xlsx"
    if command == "identify":
        args = ["--offset", tmp_path / "missing.csv", tmp_path / "missing.csv", option, out]
    else:
        args = [tmp_path / "missing.csv", option, out]
    r = tipover(command, *args)
    assert_one_line_error(r, option, "'.xlsx'", accepted, "result.xlsx")
    assert "fmt=" not in r.stderr and not out.exists()


def test_an_unknown_trajectory_suffix_names_the_accepted_ones_not_a_python_argument(tmp_path):
    traj = tmp_path / "motion.txt"
    traj.write_text(TRAJ.read_text())
    for command in ("analyze", "advise"):
        r = tipover(command, traj)
        assert_one_line_error(r, "motion.txt", "'.txt'", ".csv", ".json")
        assert "fmt=" not in r.stderr and "fmt'" not in r.stderr


def test_the_accepted_suffixes_still_work_in_any_case(tmp_path):
    out, summary = tmp_path / "TL.CSV", tmp_path / "S.Json"
    r = tipover("analyze", TRAJ, "--out", out, "--summary", summary)
    assert r.returncode == 0, r.stderr
    assert out.read_text().startswith("t,") and summary.read_text().startswith("{")
