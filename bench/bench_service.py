"""Service benchmark: concurrent uploads and analyses against a real `tipover serve`.

Run:  .venv/bin/python bench/bench_service.py [--clients 100] [--samples 10000] [--db sqlite|postgres]
      [--workers 2] [--read-hz 20] [--runs N]

Starts `tipover serve` (embedded workers, fresh data directory) as a subprocess on a free
loopback port, makes an editor token with `tipover token create`, then from this process runs
``--clients`` concurrent clients that each upload a trajectory of ``--samples`` samples and
submit its analysis with ``?wait`` (the program editor's call: the verdict in the answer),
while a probe, a third process, reads `GET /analyses/{id}` at ``--read-hz``.  Reports throughput (analyses
finished per second from the first upload to the last verdict), upload and submit-to-verdict
latency, and the read latency p50/p99.  Every request is bounded; the server is stopped at
the end.  ``--runs N`` repeats that with a fresh server each time and pools the latencies
(one run's ~80 probe reads make its p99 its one slowest read).  Prints a Markdown block for
bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import statistics
import subprocess
import tempfile
import time
from multiprocessing.synchronize import Event
from pathlib import Path

import httpx
import numpy as np
from service_process import running_service

ROOT = Path(__file__).resolve().parents[1]


def trajectory_csv(samples: int, seed: int, positions_only: bool = False) -> bytes:
    """A 1 kHz CSV with t, q, q̇, q̈ at 9 digits (2.15 MiB for 10^4 samples), or t, q only
    (the engine derives q̇, q̈; 0.7 MiB)."""
    rng = np.random.default_rng(seed)
    t = np.arange(samples) * 1e-3
    w = rng.uniform(0.5, 2.0, 6)
    q = np.sin(np.outer(t, w)) * rng.uniform(0.2, 1.5, 6)
    qd = np.cos(np.outer(t, w)) * w * rng.uniform(0.2, 1.5, 6)
    qdd = -np.sin(np.outer(t, w)) * w**2
    parts = ("q",) if positions_only else ("q", "qd", "qdd")
    cols = np.column_stack([t, q] if positions_only else [t, q, qd, qdd])
    header = ",".join(["t"] + [f"{p}{j + 1}" for p in parts for j in range(6)])
    return (header + "\n" + "\n".join(",".join(f"{v:.9g}" for v in row) for row in cols) + "\n").encode()


def pct(xs: list[float], p: float) -> float:
    return float(np.percentile(np.array(xs) * 1000, p))


def reader(base: str, token: str, hz: float, stop: Event, results: mp.Queue) -> None:
    """A fixed-rate probe of GET /analyses/{id} (a dashboard or an editor polling) over the
    demo analyses 1-4; puts its latencies (s) on ``results`` when ``stop`` is set."""
    lat: list[float] = []
    with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {token}"}, timeout=60) as c:
        k = 0
        while not stop.is_set():
            t0 = time.perf_counter()
            c.get(f"/api/v1/analyses/{1 + k % 4}").raise_for_status()
            lat.append(time.perf_counter() - t0)
            k += 1
            time.sleep(max(1 / hz - (time.perf_counter() - t0), 0))
    results.put(lat)


async def run(
    base: str, token: str, clients: int, samples: int, read_hz: float, preupload: bool, positions_only: bool
) -> dict[str, object]:
    """``preupload``: the uploads happen first, untimed; the window is the analyses alone."""
    headers = {"Authorization": f"Bearer {token}"}
    bodies = [trajectory_csv(samples, k, positions_only) for k in range(clients)]
    limits = httpx.Limits(max_connections=clients + 10, max_keepalive_connections=clients + 10)
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=300, limits=limits) as c:
        upload_lat: list[float] = []
        e2e: list[float] = []
        read_lat: list[float] = []
        ids: list[int] = []
        done_at: list[float] = []

        async def upload(k: int) -> int:
            t0 = time.perf_counter()
            r = await c.post("/api/v1/trajectories", files={"file": (f"b{k}.csv", bodies[k], "text/csv")})
            r.raise_for_status()
            upload_lat.append(time.perf_counter() - t0)
            return r.json()["id"]

        uploaded = await asyncio.gather(*(upload(k) for k in range(clients))) if preupload else []

        async def one(k: int) -> None:
            tid = uploaded[k] if preupload else await upload(k)
            t1 = time.perf_counter()
            # what a program editor does: submit and wait for the verdict in the same request
            r = await c.post("/api/v1/analyses?wait=240", json={"trajectory_id": tid})
            r.raise_for_status()
            assert r.json()["status"] in ("done", "failed"), r.json()["status"]
            ids.append(r.json()["id"])
            done_at.append(time.perf_counter())
            e2e.append(done_at[-1] - t1)

        # the read probe is a process of its own: in this one, its timings would include the
        # wait for this event loop, which is busy pushing 200 MiB of uploads
        ctx = mp.get_context("spawn")
        stop, results = ctx.Event(), ctx.Queue()
        rd = ctx.Process(target=reader, args=(base, token, read_hz, stop, results))
        rd.start()
        start = time.perf_counter()
        await asyncio.gather(*(one(k) for k in range(clients)))
        stop.set()
        read_lat.extend(results.get(timeout=60))
        rd.join(30)
        wall = max(done_at) - start
        statuses = [(await c.get(f"/api/v1/analyses/{aid}")).json()["status"] for aid in ids]
        total = (await c.get("/api/v1/trajectories?limit=1")).json()["total"]
    return {
        "wall": wall,
        "done": statuses.count("done"),
        "failed": statuses.count("failed"),
        "stored": total,
        "upload_lat": upload_lat,
        "e2e": e2e,
        "read_lat": read_lat,
        "mean_upload_mib": statistics.mean(len(b) for b in bodies) / 2**20,
    }


def one_run(a: argparse.Namespace) -> dict[str, object]:
    """One fresh ``tipover serve`` (new data directory), the clients' burst, the server stopped."""
    with tempfile.TemporaryDirectory() as data:
        env = os.environ | {"TIPOVER_DATA_DIR": data, "TIPOVER_WORKERS": str(a.workers)}
        if a.db == "postgres":
            name = f"tipover_bench_{os.getpid()}"
            subprocess.run(
                ["psql", "-h", "127.0.0.1", "-U", "postgres", "-qc", f"CREATE DATABASE {name}"], check=True
            )
            env["TIPOVER_DATABASE_URL"] = f"postgresql+psycopg://postgres@127.0.0.1:5432/{name}"
        try:
            with running_service(env, data, args=("--log-level", "warning")) as svc:
                time.sleep(3)  # let the demo analyses of the first start finish
                res = asyncio.run(
                    run(svc.base, svc.token, a.clients, a.samples, a.read_hz, a.preupload, a.positions_only)
                )
        finally:
            if a.db == "postgres":
                subprocess.run(["psql", "-h", "127.0.0.1", "-U", "postgres", "-qc", f"DROP DATABASE {name}"])
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clients", type=int, default=100)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--db", choices=["sqlite", "postgres"], default="sqlite")
    ap.add_argument("--read-hz", type=float, default=20.0, help="rate of the GET /analyses/{id} probe")
    ap.add_argument("--preupload", action="store_true", help="upload first, time the analyses alone")
    ap.add_argument("--positions-only", action="store_true", help="upload t, q only (the engine derives)")
    ap.add_argument("--runs", type=int, default=1, help="fresh servers in a row; latencies pooled")
    a = ap.parse_args()
    runs = [one_run(a) for _ in range(a.runs)]
    rates = [a.clients / r["wall"] for r in runs]
    res = {k: [x for r in runs for x in r[k]] for k in ("upload_lat", "e2e", "read_lat")}
    res |= {k: sum(r[k] for r in runs) for k in ("done", "failed", "stored")}
    res["mean_upload_mib"] = runs[0]["mean_upload_mib"]
    print(
        f"### Service ({time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores, {a.db}, "
        f"{a.workers} embedded workers, {a.runs} run{'s' if a.runs > 1 else ''})\n"
    )
    print("| what | figure |\n|---|---|")
    print(
        f"| {a.clients} concurrent clients, each upload ({res['mean_upload_mib']:.2f} MiB CSV, "
        f"{a.samples:,} samples) + analysis | {res['done']} done, {res['failed']} failed, "
        f"{res['stored'] - 4 * a.runs} stored (plus the 4 demo trajectories per run) |"
    )
    window = "first submit to last verdict (uploads first)" if a.preupload else "first upload to last verdict"
    each = ", ".join(f"{r:.1f}" for r in rates)
    print(f"| throughput, {window} | **{statistics.median(rates):.1f} analyses/s** median ({each}) |")
    up, e2e, rd = res["upload_lat"], res["e2e"], res["read_lat"]
    print(f"| upload latency p50 / p99 | {pct(up, 50):.0f} / {pct(up, 99):.0f} ms |")
    print(
        f"| `POST /analyses?wait`, submit to verdict, p50 / p99 | {pct(e2e, 50):.0f} / "
        f"{pct(e2e, 99):.0f} ms |"
    )
    print(
        f"| `GET /analyses/{{id}}` under that load, p50 / p99 ({len(rd)} reads) | "
        f"{pct(rd, 50):.1f} / **{pct(rd, 99):.1f} ms** |"
    )


if __name__ == "__main__":
    main()
