"""Engine benchmarks (issue 2): kernel throughput against Pinocchio, and the CLI wall time.

Run:  .venv/bin/python bench/bench_engine.py [--samples 1000000] [--pin-samples 200000]

1. Base wrench + MHS (edge moments, alpha_i, alpha, alpha_hat, critical edge, margin) for N
   samples of the 6-joint Roberta, through ``core.analysis.analyze``, against a per-sample
   Pinocchio free-flyer RNEA loop from Python on the same arm (base wrench only), measured in
   the same run.  Ratio = our samples/s over Pinocchio's.
2. ``tipover analyze`` on an N-row CSV with q, qd, qdd given: wall time and peak RSS of the
   process, summary only, then with the timeline as CSV and as Parquet.

Prints a Markdown block to paste into bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.core.conftest import pinocchio_twin  # noqa: E402
from tipover.core.analysis import analyze  # noqa: E402
from tipover.core.model.system import load_system  # noqa: E402
from tipover.core.motion.readers import from_arrays  # noqa: E402
from tipover.core.parameters.parameter_set import load_parameters  # noqa: E402


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def random_motion(N: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * 1e-3
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    qd, qdd = rng.normal(0, 1.0, (2, N, 6))
    return t, q, qd, qdd


def run_cli(args: list[str]) -> tuple[float, float, int]:
    """Wall seconds, peak RSS MiB and exit code of one ``tipover`` process.

    Peak RSS comes from GNU time (Debian package ``time``) wrapped around the process: a
    child forked straight from this process would count this process's arrays as its own.
    """
    exe = Path(sys.executable).with_name("tipover")
    with tempfile.NamedTemporaryFile("r") as rss_file:
        t0 = time.perf_counter()
        proc = subprocess.run(
            ["/usr/bin/time", "-o", rss_file.name, "-f", "%M", str(exe), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            check=False,
        )
        wall = time.perf_counter() - t0
        rss_kib = float(rss_file.read().strip().splitlines()[-1])
    if proc.returncode:
        sys.stderr.write(proc.stderr.decode())
    return wall, rss_kib / 1024, proc.returncode


def write_csv(data_dir: Path, N: int, t, q, qd, qdd) -> Path:
    """The benchmark trajectory as CSV (full-precision doubles, the worst case for parsing)."""
    import pyarrow as pa
    import pyarrow.csv as pc

    path = data_dir / f"traj_{N}.csv"
    if not path.exists():
        cols = {"t": t} | {f"q{j + 1}": q[:, j] for j in range(6)}
        cols |= {f"qd{j + 1}": qd[:, j] for j in range(6)} | {f"qdd{j + 1}": qdd[:, j] for j in range(6)}
        pc.write_csv(pa.table(cols), path)
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--pin-samples", type=int, default=200_000)
    ap.add_argument("--data", default=str(ROOT / "bench" / "data"))
    a = ap.parse_args()

    import numba
    import pinocchio as pin

    system = load_system()
    params = load_parameters(None, system)
    N = a.samples
    t, q, qd, qdd = random_motion(N)
    traj = from_arrays(t, q, qd, qdd)
    analyze(system, params, from_arrays(t[:100], q[:100], qd[:100], qdd[:100]))  # JIT warm-up
    ours = best_of(lambda: analyze(system, params, traj), 5)

    model, data = pinocchio_twin(system, params.p_std)
    Np = a.pin_samples
    qp = np.zeros((Np, 13))
    qp[:, 6] = 1.0
    qp[:, 7:] = q[:Np]
    vp = np.zeros((Np, 12))
    vp[:, 6:] = qd[:Np]
    ap_ = np.zeros((Np, 12))
    ap_[:, 6:] = qdd[:Np]

    def pin_loop():
        rnea = pin.rnea
        for k in range(Np):
            rnea(model, data, qp[k], vp[k], ap_[k])

    pin_s = best_of(pin_loop, 3)
    ours_rate, pin_rate = N / ours, Np / pin_s

    data_dir = Path(a.data)
    data_dir.mkdir(parents=True, exist_ok=True)
    summary = str(data_dir / "s.json")
    small = write_csv(data_dir, N // 10, *(x[: N // 10] for x in (t, q, qd, qdd)))
    csv = write_csv(data_dir, N, t, q, qd, qdd)
    run_cli(["analyze", str(csv), "--summary", summary])  # JIT cache warm
    small_run = run_cli(["analyze", str(small), "--summary", summary])
    cli = {
        "summary only": run_cli(["analyze", str(csv), "--summary", summary]),
        "+ timeline CSV": run_cli(
            ["analyze", str(csv), "--summary", summary, "--out", str(data_dir / "tl.csv")]
        ),
        "+ timeline Parquet": run_cli(
            ["analyze", str(csv), "--summary", summary, "--out", str(data_dir / "tl.parquet")]
        ),
    }
    print(
        f"### Engine ({time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, numba threads {numba.get_num_threads()})\n"
    )
    print("| what | figure |\n|---|---|")
    print(f"| ours: base wrench + MHS, {N:,} samples | {ours:.3f} s = {ours_rate / 1e6:.2f} M samples/s |")
    print(
        f"| Pinocchio {pin.__version__} RNEA loop from Python, {Np:,} samples | {pin_s:.3f} s = "
        f"{pin_rate / 1e6:.3f} M samples/s |"
    )
    print(f"| ratio (ours / Pinocchio loop) | **{ours_rate / pin_rate:.1f}x** |")
    print(f"| CSV size ({N:,} rows, t + q + qd + qdd) | {csv.stat().st_size / 2**20:.0f} MiB |")
    print(
        f"| `tipover analyze` {N // 10:,} rows, summary only | {small_run[0]:.2f} s wall, "
        f"peak RSS {small_run[1]:.0f} MiB |"
    )
    for k, (wall, rss, rc) in cli.items():
        print(f"| `tipover analyze` {N:,} rows, {k} | {wall:.2f} s wall, peak RSS {rss:.0f} MiB, exit {rc} |")
    per_sample = (cli["summary only"][1] - small_run[1]) * 2**20 / (N - N // 10)
    print(
        f"| peak RSS growth per sample, summary only ({N // 10:,} -> {N:,} rows) | {per_sample:.0f} bytes |"
    )


if __name__ == "__main__":
    main()
