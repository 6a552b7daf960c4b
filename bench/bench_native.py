"""The compiled engine in C against the numba kernels it replaced (issue 17), before and after.

Run:  git worktree add /tmp/kernels-before 376938d   # the last commit with the numba kernels
      .venv/bin/python bench/bench_native.py --before /tmp/kernels-before
          [--samples 1000000] [--repeats 5] [--rounds 2] [--threads 1 2]

Each side runs in a fresh subprocess of this script (``--worker``) with its thread count set
(``NUMBA_NUM_THREADS`` and ``TIPOVER_THREADS``); the reference tree is imported as ``tipover``
from a link tree to its folders, with a numba cache directory of its own (warmed by a first
call).  Calls, on N random samples of the built-in Roberta on the Lynx (q uniform in +-pi, qd,
qdd normal, seed 0), best of ``--repeats``:

- ``wrench+mhs``: ``base_wrench`` then ``mhs_timeline`` (the fused kernel after; the numba wrench
  kernel and the numba MHS kernel before);
- ``com``: the criteria's whole-system centre of mass (``criteria_timeline`` minus its own
  Force-Angle/ZMP kernel is not separable before, so the full ``criteria_timeline``);
- ``variance``: ``edge_moment_variance`` for the reference parameters' dense covariance;
- ``analyze``: the whole analysis.

The results are compared on 20,000 samples (largest relative difference of the wrench, the
variance and the COM-based criteria).  Prints Markdown for bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CALLS = ("wrench+mhs", "com", "variance", "analyze")


def worker(samples: int, repeats: int, out: str) -> None:
    from tipover.core.analysis import analyze
    from tipover.core.mechanics.dynamics import base_wrench
    from tipover.core.model.system import load_system
    from tipover.core.motion.readers import from_arrays
    from tipover.core.parameters.covariance import ParameterCovariance
    from tipover.core.parameters.parameter_set import load_parameters
    from tipover.core.stability.criteria import criteria_timeline
    from tipover.core.stability.edge_variance import covariance_factor, edge_moment_variance
    from tipover.core.stability.mhs import edge_map, mhs_timeline

    system = load_system()
    params = load_parameters(None, system)
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (samples, 6))
    qd, qdd = rng.normal(0, 1.0, (2, samples, 6))
    traj = from_arrays(np.arange(samples) * 1e-3, q, qd, qdd)
    em = edge_map(system, params.arm_mass)
    sd = 0.05 * np.abs(params.p_std.ravel()) + 1e-4
    cov = ParameterCovariance.from_std(sd) if hasattr(ParameterCovariance, "from_std") else None
    std_cov = np.diag(sd**2) if cov is None else cov.std_covariance()
    factor = covariance_factor(params.grouping, std_cov, fixed_base=True)
    calls = {
        "wrench+mhs": lambda: mhs_timeline(em, base_wrench(system, params.p_std, q, qd, qdd)),
        "com": lambda: criteria_timeline(system, params, traj),
        "variance": lambda: edge_moment_variance(system, em.H, factor, q, qd, qdd),
        "analyze": lambda: analyze(system, params, traj),
    }
    times = {}
    for name, fn in calls.items():
        fn()  # warm-up: compiled or loaded from the cache
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        times[name] = best
    k = slice(0, 20_000)
    f = base_wrench(system, params.p_std, q[k], qd[k], qdd[k])
    var = edge_moment_variance(system, em.H, factor, q[k], qd[k], qdd[k])
    crit = criteria_timeline(system, params, from_arrays(traj.t[k], q[k], qd[k], qdd[k]))
    np.savez(out, f=f, var=var, com=crit.com_b, times=json.dumps(times))


def link_tree(before: Path, where: Path) -> Path:
    """A folder whose ``tipover`` package is the reference tree's folders."""
    pkg = where / "tipover"
    pkg.mkdir(parents=True, exist_ok=True)
    for name in ("core", "app", "static", "alembic"):
        if not (pkg / name).exists():
            (pkg / name).symlink_to(before / name)
    return where


def run(side: str, before: Path | None, threads: int, a: argparse.Namespace, tmp: Path) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), TIPOVER_THREADS=str(threads))
    env["NUMBA_CACHE_DIR"] = str(tmp / f"cache-{side}")
    if side == "before":
        assert before is not None
        env["PYTHONPATH"] = str(link_tree(before, tmp / "old"))
        env["PYTHONNOUSERSITE"] = "1"
    out = tmp / f"{side}-{threads}.npz"
    cmd = [sys.executable, "-S" if side == "before" else "-E", __file__, "--worker"]
    cmd += ["--samples", str(a.samples), "--repeats", str(a.repeats), "--out", str(out)]
    if side == "before":  # -S: no site-packages' editable finder; the venv's packages by path
        import site

        env["PYTHONPATH"] += os.pathsep + os.pathsep.join(site.getsitepackages())
    subprocess.run(cmd, env=env, check=True)
    data = np.load(out)
    return {"times": json.loads(str(data["times"])), "f": data["f"], "var": data["var"], "com": data["com"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", type=Path)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--worker", action="store_true")
    ap.add_argument("--out")
    a = ap.parse_args()
    if a.worker:
        worker(a.samples, a.repeats, a.out)
        return
    if a.before is None or not (a.before / "core" / "kernels.py").exists():
        raise SystemExit("no reference tree: git worktree add /tmp/kernels-before 376938d")
    best: dict[tuple[str, int, str], float] = {}
    results = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for r in range(a.rounds):
            for threads in a.threads:
                for side in ("before", "after") if r % 2 == 0 else ("after", "before"):
                    res = run(side, a.before, threads, a, tmp)
                    results[side] = res
                    for call, s in res["times"].items():
                        key = (side, threads, call)
                        best[key] = min(best.get(key, np.inf), s)
    print(f"### {time.strftime('%Y-%m-%d')}, N = {a.samples:,}, best of {a.repeats} x {a.rounds} rounds\n")
    print("| call | threads | before: numba (s) | after: C (s) | after / before |\n|---|---|---|---|---|")
    for call in CALLS:
        for threads in a.threads:
            b, c = best[("before", threads, call)], best[("after", threads, call)]
            print(f"| {call} | {threads} | {b:.3f} | {c:.3f} | **{c / b:.2f}** |")

    def rel(x: np.ndarray, y: np.ndarray) -> float:
        return float(np.abs(x - y).max() / np.abs(y).max())

    b, c = results["before"], results["after"]
    print(
        f"\nResults on 20,000 samples, after against before, largest difference over the largest value: "
        f"wrench {rel(c['f'], b['f']):.1e}, edge-moment variance {rel(c['var'], b['var']):.1e}, "
        f"COM {rel(c['com'], b['com']):.1e}."
    )


if __name__ == "__main__":
    main()
