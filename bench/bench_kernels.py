"""Kernels in one module (issue 14): this tree's compiled kernels against a reference tree's, in one run.

Run:  .venv/bin/python bench/bench_kernels.py --before /tmp/kernels-before
          [--samples 1000000] [--repeats 5] [--rounds 3] [--threads 1 2]

with the reference tree checked out first (``git worktree add /tmp/kernels-before 770b71e``:
the commit before core/ was split into layers; its import names are ``core.dynamics``,
``core.stability``, ``core.edge_variance``, ``core.criteria``, ``core.uncertainty``, …).

Every measurement is a fresh subprocess of this script (``--worker new|old``) with
``NUMBA_NUM_THREADS`` set and a numba cache directory of its own side; the reference tree is
imported with ``PYTHONPATH=<before>`` and the same interpreter.  The rounds alternate which side
goes first.  A worker builds N random samples of the built-in Roberta on the Lynx with the
reference parameters (q uniform in +-pi, qd and qdd normal, seed 0), runs every call once (the
warm-up: kernels loaded from the cache) and then times each call best of ``--repeats``:

- ``wrench``: ``base_wrench`` (fixed base);
- ``mhs``: ``mhs_timeline`` of that wrench (edge moments, alpha_i, alpha, critical edge, margin);
- ``analyze``: the whole analysis (wrench, MHS, normalisation, intervals, summary);
- ``variance``: ``edge_moment_variance`` for a dense covariance of all 60 standard parameters
  (grouped coordinates: 41);
- ``band``: the band kernel (alpha_hat at M -+ 1.96 sigma, probability of tipping);
- ``criteria``: ``criteria_timeline`` (Force-Angle and ZMP) given the wrench.

Per call and thread count the figure is the best over the rounds, of the wall time and (a
second table, less disturbed by other processes on a shared machine) of the process's CPU time.
Before timing, each side writes its results on 20,000 samples (also with a moving base and a
held payload) and they are compared element by element: bit for bit, or the largest relative
difference.

Prints Markdown to append to bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CALLS = ("wrench", "mhs", "analyze", "variance", "band", "criteria")
MODULES = {
    "new": {
        "dynamics": "tipover.core.mechanics.dynamics",
        "kinematics": "tipover.core.mechanics.kinematics",
        "mhs": "tipover.core.stability.mhs",
        "variance": "tipover.core.stability.edge_variance",
        "criteria": "tipover.core.stability.criteria",
        "analysis": "tipover.core.analysis",
        "system": "tipover.core.model.system",
        "parameters": "tipover.core.parameters.parameter_set",
        "readers": "tipover.core.motion.readers",
        "payload": "tipover.core.model.payload",
        "band": "tipover.core.edge_kernels",
    },
    "old": {  # names as strings: nothing here imports the generic name at the top level
        "dynamics": "core.dynamics",
        "kinematics": "core.kinematics",
        "mhs": "core.stability",
        "variance": "core.edge_variance",
        "criteria": "core.criteria",
        "analysis": "core.analysis",
        "system": "core.system",
        "parameters": "core.parameters",
        "readers": "core.trajectory",
        "payload": "core.payload",
        "band": "core.uncertainty",
    },
}
BAND_KERNEL = {"new": "band_kernel", "old": "_band_kernel"}


class Side:
    """The functions of one tree, by role."""

    def __init__(self, side: str) -> None:
        m = {k: importlib.import_module(v) for k, v in MODULES[side].items()}
        self.m = m
        self.band_kernel = getattr(m["band"], BAND_KERNEL[side])
        self.system = m["system"].load_system()
        self.params = m["parameters"].load_parameters(None, self.system)
        self.em = m["mhs"].edge_map(self.system, self.params.arm_mass)
        A = np.random.default_rng(1).normal(size=(60, 60))
        self.factor = {
            fixed: m["variance"].covariance_factor(self.params.grouping, A @ A.T * 1e-4, fixed_base=fixed)
            for fixed in (True, False)
        }

    def motion(self, N: int, seed: int = 0):  # type: ignore[no-untyped-def]
        rng = np.random.default_rng(seed)
        q = rng.uniform(-np.pi, np.pi, (N, 6))
        qd, qdd = rng.normal(0, 1.0, (2, N, 6))
        t = np.arange(N) * 1e-3
        return t, q, qd, qdd, self.m["readers"].from_arrays(t, q, qd, qdd)

    def wrench(self, q, qd, qdd, base=None):  # type: ignore[no-untyped-def]
        return self.m["dynamics"].base_wrench(self.system, self.params.p_std, q, qd, qdd, base)

    def variance(self, q, qd, qdd, base=None):  # type: ignore[no-untyped-def]
        fac = self.factor[base is None]
        return self.m["variance"].edge_moment_variance(self.system, self.em.H, fac, q, qd, qdd, base)

    def band(self, M: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, ...]:
        N = len(M)
        out = np.empty(N), np.empty(N), np.empty(N), np.empty(N, np.int64)
        inertia = np.ascontiguousarray(self.em.inertia, dtype=np.float64)
        self.band_kernel(np.ascontiguousarray(M), sigma, inertia, 1.7, 1.96, *out)
        return out

    def criteria(self, traj, f, payloads=()):  # type: ignore[no-untyped-def]
        return self.m["criteria"].criteria_timeline(self.system, self.params, traj, f, payloads)

    def analyze(self, traj):  # type: ignore[no-untyped-def]
        options = self.m["analysis"].AnalysisOptions(nominal=1.0)
        return self.m["analysis"].analyze(self.system, self.params, traj, options)


def dump(side: Side, path: str) -> None:
    """Every kernel's results on 20,000 samples, to compare the two trees."""
    N = 20_000
    _, q, qd, qdd, traj = side.motion(N, seed=1)
    rng = np.random.default_rng(2)
    base = side.m["kinematics"].BaseMotion(*rng.normal(0, 1.0, (3, N, 3)))
    payload = side.m["payload"].Payload(1.5, (0.01, 0.02, 0.05), None, 2.0, 15.0)
    f = side.wrench(q, qd, qdd)
    out = {"wrench": f, "wrench moving base": side.wrench(q, qd, qdd, base)}
    tl = side.m["mhs"].mhs_timeline(side.em, f)
    out |= {f"mhs {k}": getattr(tl, k) for k in ("M", "alpha_i", "alpha", "critical", "margin_mm")}
    out |= {"variance": side.variance(q, qd, qdd), "variance moving base": side.variance(q, qd, qdd, base)}
    sigma = np.abs(rng.normal(0, 1.0, tl.M.shape)) * np.abs(tl.M).mean()  # the same on both sides
    out |= dict(zip(("band lo", "band hi", "band p_tip", "band worst"), side.band(tl.M, sigma), strict=True))
    for tag, pls in (("criteria", ()), ("criteria payload", (payload,))):
        ct = side.criteria(traj, None, pls)
        for k in ("com_b", "zmp_b", "zmp_distance", "zmp_edge", "fa_theta", "fa_beta_i", "fa_edge"):
            out[f"{tag} {k}"] = getattr(ct, k)
    np.savez(path, **out)


def worker(side_name: str, N: int, repeats: int, dump_path: str | None) -> dict[str, float]:
    side = Side(side_name)
    if dump_path:
        dump(side, dump_path)
    _, q, qd, qdd, traj = side.motion(N)
    f = side.wrench(q, qd, qdd)
    M = side.m["mhs"].mhs_timeline(side.em, f).M
    sigma = np.sqrt(side.variance(q, qd, qdd))
    calls = {
        "wrench": lambda: side.wrench(q, qd, qdd),
        "mhs": lambda: side.m["mhs"].mhs_timeline(side.em, f),
        "analyze": lambda: side.analyze(traj),
        "variance": lambda: side.variance(q, qd, qdd),
        "band": lambda: side.band(M, sigma),
        "criteria": lambda: side.criteria(traj, f),
    }
    for fn in calls.values():  # warm-up
        fn()
    wall = {name: min(timeit.repeat(fn, number=1, repeat=repeats)) for name, fn in calls.items()}
    cpu = {
        name: min(timeit.repeat(fn, timer=time.process_time, number=1, repeat=repeats))
        for name, fn in calls.items()
    }
    return wall | {f"{name} cpu": t for name, t in cpu.items()}


def run_worker(  # type: ignore[no-untyped-def]
    side: str, threads: int, a: argparse.Namespace, cache: Path, samples: int, dump_path: str | None = None
):
    """Seconds per call of one worker process: ``side`` with ``threads`` numba threads."""
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), NUMBA_CACHE_DIR=str(cache / side))
    if side == "old":
        env["PYTHONPATH"] = a.before
    cmd = [sys.executable, __file__, "--worker", side, "--samples", str(samples), "--repeats", str(a.repeats)]
    cmd += ["--dump", dump_path] if dump_path else []
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def compare(old: str, new: str) -> list[str]:
    """Markdown rows: per result, bit for bit or how many elements differ and by how much."""
    a, b = np.load(old), np.load(new)
    rows = []
    for k in a.files:
        x, y = a[k], b[k]
        floats = x.dtype.kind == "f"
        n_diff = int(np.sum(x.view(np.int64) != y.view(np.int64))) if floats else int(np.sum(x != y))
        if n_diff == 0:
            rows.append(f"| {k} | bit for bit |")
            continue
        diff = float(np.nanmax(np.abs(x - y)))
        rel = diff / (float(np.nanmax(np.abs(x))) or 1.0)
        rows.append(f"| {k} | {n_diff:,} of {x.size:,} differ; max abs {diff:.3g}, relative {rel:.2g} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", default="/tmp/kernels-before")
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--worker", choices=("new", "old"))
    ap.add_argument("--dump")
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker(a.worker, a.samples, a.repeats, a.dump)))
        return
    if not (Path(a.before) / "core" / "edge_variance.py").exists():
        sys.exit(f"no reference tree at {a.before}: git worktree add {a.before} 770b71e")
    with tempfile.TemporaryDirectory(prefix="bench-kernels-") as tmp:
        cache = Path(tmp)
        dumps = {side: str(cache / f"{side}.npz") for side in ("old", "new")}
        for side in ("old", "new"):  # compiles into each side's cache, and the results to compare
            run_worker(side, max(a.threads), a, cache, 1000, dumps[side])
        check = compare(dumps["old"], dumps["new"])
        best: dict[tuple[str, int], dict[str, float]] = {}
        for r in range(a.rounds):
            for threads in a.threads:
                for side in ("old", "new") if r % 2 == 0 else ("new", "old"):
                    times = run_worker(side, threads, a, cache, a.samples)
                    prev = best.setdefault((side, threads), times)
                    best[(side, threads)] = {k: min(prev[k], times[k]) for k in times}
                    print(f"round {r + 1}, {threads} thread(s), {side}: {times}", file=sys.stderr)
    print(
        f"### {time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, "
        f"{a.samples:,} samples, best of {a.repeats} x {a.rounds} rounds\n"
    )
    for what, suffix in (("wall time", ""), ("CPU time of the process (all threads)", " cpu")):
        head = " | ".join(f"{t} thread{'s' if t > 1 else ''}: before / after, ratio" for t in a.threads)
        print(f"{what}, ms:\n\n| call | {head} |\n|---|" + "---|" * len(a.threads))
        for k in CALLS:
            cells = []
            for t in a.threads:
                old, new = best[("old", t)][k + suffix], best[("new", t)][k + suffix]
                cells.append(f"{old * 1e3:.1f} / {new * 1e3:.1f}, **{new / old:.2f}**")
            print(f"| {k} | " + " | ".join(cells) + " |")
        print()
    print("Results, reference tree against this tree (20,000 samples):\n")
    print("| result | agreement |\n|---|---|")
    print("\n".join(check))


if __name__ == "__main__":
    main()
