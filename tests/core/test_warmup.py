"""``tipover warm-up``: after it, in a fresh process with the same (initially empty)
NUMBA_CACHE_DIR, real runs of the engine's commands compile no kernel: every kernel they call is
loaded from numba's cache, and the cache's index files are not rewritten (a new signature
would add an entry)."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "core"


def compiled_kernels() -> set[str]:
    """``module.name`` of every ``@numba.njit`` function in core that is compiled on its own (not
    ``inline="always"``), read from the source (independently of the warm-up's own discovery)."""
    found = set()
    for path in CORE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.FunctionDef):
                continue
            for dec in node.decorator_list:
                call = dec if isinstance(dec, ast.Call) else None
                target = call.func if call else dec
                if ast.unparse(target) not in ("numba.njit", "njit"):
                    continue
                inline = [k for k in (call.keywords if call else []) if k.arg == "inline"]
                if not (inline and ast.literal_eval(inline[0].value) == "always"):
                    module = ".".join(path.relative_to(CORE).with_suffix("").parts)
                    found.add(f"{module}.{node.name}")
    return found


# The engine's commands as a user runs them (through the CLI's main, in one process), then each
# kernel's numba counters: signatures loaded from the cache and compiled.
REAL_RUNS = r"""
import contextlib, importlib, io, json, sys
from pathlib import Path
import numpy as np
from tipover.core.cli.main import main
from tipover.core.identification.synthetic import excitation, synthesize, synthesize_offset, write_offset_csv
from tipover.core.model.system import load_system
from tipover.core.parameters.parameter_set import load_parameters

d, kernels = Path(sys.argv[1]), json.loads(sys.argv[2])
ex = Path(sys.argv[3]) / "core" / "presets" / "examples"
system = load_system()
params = load_parameters(None, system)
log = synthesize(system, params.p_std, excitation(system, period_s=2.0), periods=2, rate_hz=200)
log.write_csv(d / "log.csv")
write_offset_csv(d / "offset.csv", synthesize_offset(200))
spreads = {"format": "wrench", "values": params.grouped_dict(), "std": {"mR": 0.3}}
(d / "spreads.json").write_text(json.dumps(spreads))
t = np.arange(200) * 1e-3
q = 0.1 * np.sin(np.outer(t, np.arange(1, 7)))
rows = np.column_stack([t, q, np.full_like(t, 0.2), np.full_like(t, 0.1)])
header = "t," + ",".join(f"q{j + 1}" for j in range(6)) + ",v,omega"
np.savetxt(d / "platform.csv", rows, delimiter=",", header=header, comments="")
csv, s = str(ex / "q1_quintic_T0.5.csv"), str(d / "s.json")
runs = [
    ["analyze", csv, "--summary", s, "--out", str(d / "timeline.parquet")],
    ["analyze", str(ex / "q1_quintic_T1.0_positions.json"), "--summary", s],
    ["analyze", csv, "--payload", "2,0,0,0.05,0.1,0.3", "--floor-slope", "3,1", "--summary", s],
    ["analyze", str(d / "platform.csv"), "--summary", s],
    ["analyze", csv, "--params", str(d / "spreads.json"), "--summary", s],
    ["advise", csv, "--params", str(d / "spreads.json")],
    ["advise", str(d / "platform.csv"), "--margin-mm", "5"],
    ["identify", "--offset", str(d / "offset.csv"), str(d / "log.csv")],
]
for r in runs:
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(r) == 0, r
out = {}
for name in kernels:
    module, attr = name.rsplit(".", 1)
    k = getattr(importlib.import_module("tipover.core." + module), attr)
    out[name] = [sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values())]
print(json.dumps(out))
"""


def _index_files(cache: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(cache)): (p.stat().st_mtime_ns, p.stat().st_size) for p in cache.rglob("*.nbi")}


def test_after_the_warm_up_real_runs_compile_nothing(tmp_path):
    cache = tmp_path / "numba-cache"
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env |= {"NUMBA_CACHE_DIR": str(cache)}
    warm = subprocess.run(
        [sys.executable, "-m", "tipover.core.cli", "warm-up", "--json"],
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert warm.returncode == 0, warm.stderr
    report = json.loads(warm.stdout)
    kernels = compiled_kernels()
    assert kernels, "no numba kernel in core: nothing to warm (drop the warm-up and this test)"
    assert set(report["kernels"]) == kernels  # every kernel of core, found by the warm-up too
    assert report["cache_dir"] == str(cache)
    # an empty cache: everything the warm-up ran was compiled (each kernel once at least), nothing loaded
    assert all(k["loaded"] == 0 for k in report["kernels"].values())
    top = {n for n, k in report["kernels"].items() if k["signatures"]}  # not only called from kernels
    assert all(report["kernels"][n]["compiled"] >= 1 for n in top)
    before = _index_files(cache)
    assert before, "the warm-up wrote no cache index"

    work = tmp_path / "work"
    work.mkdir()
    run = subprocess.run(
        [sys.executable, "-c", REAL_RUNS, str(work), json.dumps(sorted(kernels)), str(ROOT)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    counts = json.loads(run.stdout.splitlines()[-1])
    compiled = {name: c for name, (_, c) in counts.items() if c}
    assert not compiled, f"compiled after the warm-up: {compiled}"
    for used in top:  # the real runs use every kernel the warm-up compiled, from the cache
        assert counts[used][0] >= 1, f"{used} was not loaded from the cache: {counts}"
    assert _index_files(cache) == before  # no signature was added to any index
