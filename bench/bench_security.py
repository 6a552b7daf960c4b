"""Security bench (issue 12, items 2 and 6): is `/api/v1/health` still fast while the API takes
a huge unauthenticated body, or serves the largest allowed timeline?

Run:  .venv/bin/python bench/bench_security.py [--scenario body|timeline|both] [--samples 2000000]
      [--formats json,csv] [--body-mb 190] [--probe-ms 10]
      (another checkout: ``PYTHONPATH=/tmp/tpv-before .venv/bin/python bench/bench_security.py``;
      the server imports ``app`` from PYTHONPATH before the editable install, the bench says
      which ``app`` it ran)

Starts a fresh `tipover serve` (SQLite in a temporary data directory, 1 embedded worker) on a
free loopback port, as bench/bench_service.py does, waits for the demo analyses, and starts a
probe, a process of its own, that sends `GET /api/v1/health` every ``--probe-ms`` ms (keep-alive,
no timeout short of 300 s: a stall shows as latency).  Then, each in its own time window:

- *idle*: 3 s of probes alone (the baseline);
- *body* (item 2): one unauthenticated `POST /api/v1/systems` of ``--body-mb`` MB of JSON
  (a document of 10-byte numbers: what the JSON parser spends most on), refused 401/413;
- *timeline* (item 6): a positions-only CSV of ``--samples`` samples at 1 kHz (6 joints, values
  rounded to 1e-6 rad so that the file stays under the 200 MiB upload limit; the engine derives
  q̇, q̈) is uploaded and analysed (untimed), then its timeline is downloaded once per format
  in ``--formats``, streamed and counted, not kept.  The default is the sample limit
  (``TIPOVER_MAX_SAMPLES``, 2·10⁶).

For each window: its duration, the download's size and rate, the health probes sent in it
(p50 / p99 / max latency, and p50 / p99 corrected for coordinated omission: see
:func:`corrected`), and the API process's RSS at its start and its peak RSS in it (``VmHWM``
after resetting it through ``/proc/<pid>/clear_refs``).  Prints a Markdown block for bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from multiprocessing.synchronize import Event
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from service_process import running_service

API = "/api/v1"


def probe(base: str, interval_s: float, stop: Event, out: mp.Queue) -> None:
    """``GET /health`` every ``interval_s`` s until ``stop``; puts [(sent, latency)] (monotonic
    s, s) on ``out``.  CLOCK_MONOTONIC is system-wide, so the parent compares the stamps."""
    samples: list[tuple[float, float]] = []
    with httpx.Client(base_url=base, timeout=300) as c:
        while not stop.is_set():
            t0 = time.monotonic()
            c.get(f"{API}/health").raise_for_status()
            samples.append((t0, time.monotonic() - t0))
            time.sleep(max(interval_s - (time.monotonic() - t0), 0))
    out.put(samples)


@dataclass
class Window:
    name: str
    start: float = 0.0
    end: float = 0.0
    note: str = ""
    nbytes: int = 0
    peak_rss_mib: float | None = None
    start_rss_mib: float | None = None
    extra: dict[str, float] = field(default_factory=dict)


def reset_peak(pid: int) -> None:
    """Reset the process's VmHWM to its current RSS (Linux ≥ 4.0; a process of ours)."""
    try:
        Path(f"/proc/{pid}/clear_refs").write_text("5")
    except OSError:
        pass


def status_mib(pid: int, key: str = "VmHWM") -> float | None:
    """A memory figure of /proc/<pid>/status (VmHWM: peak RSS, VmRSS: RSS now), MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    return None


def trajectory_csv(samples: int) -> bytes:
    """t (s, 1 kHz) and q1..q6 (rad, rounded to 1e-6) as CSV: ~66 bytes per sample."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    rng = np.random.default_rng(0)
    t = np.arange(samples) / 1000.0
    w, amp = rng.uniform(0.2, 1.0, 6), rng.uniform(0.2, 1.2, 6)
    cols = {"t": t} | {f"q{j + 1}": np.round(amp[j] * np.sin(w[j] * t), 6) for j in range(6)}
    sink = pa.BufferOutputStream()
    pa_csv.write_csv(pa.table(cols), sink, write_options=pa_csv.WriteOptions(quoting_style="none"))
    return sink.getvalue().to_pybytes()


def json_body(mb: float) -> bytes:
    """An unauthenticated system document of ``mb`` MB: one long list of numbers."""
    n = int(mb * 1e6) // 10
    return b'{"name": "bench", "document": {"pad": [' + b"0.1234567," * (n - 1) + b"0.1234567]}}"


def body_scenario(base: str, mb: float, pid: int) -> Window:
    body = json_body(mb)
    w = Window(f"unauthenticated `POST /systems`, {len(body) / 1e6:.0f} MB JSON")
    time.sleep(1)
    reset_peak(pid)
    w.start_rss_mib = status_mib(pid, "VmRSS")
    w.start = time.monotonic()
    try:
        r = httpx.post(
            f"{base}{API}/systems", content=body, headers={"content-type": "application/json"}, timeout=300
        )
        w.note = f"answer {r.status_code}"
    except httpx.HTTPError as e:  # a server may close the connection on an early 413
        w.note = f"connection {type(e).__name__}"
    w.end = time.monotonic()
    w.peak_rss_mib = status_mib(pid)
    return w


def timeline_scenario(base: str, token: str, samples: int, formats: list[str], pid: int) -> list[Window]:
    h = {"Authorization": f"Bearer {token}"}
    data = trajectory_csv(samples)
    print(f"uploading {len(data) / 2**20:.0f} MiB, {samples:,} samples ...", file=sys.stderr)
    with httpx.Client(base_url=base, headers=h, timeout=900) as c:
        r = c.post(f"{API}/trajectories", content=data, headers={"content-type": "text/csv"})
        r.raise_for_status()
        r = c.post(f"{API}/analyses?wait=300", json={"trajectory_id": r.json()["id"]})
        r.raise_for_status()
        aid = r.json()["id"]
        for _ in range(600):
            status = c.get(f"{API}/analyses/{aid}").json()["status"]
            if status in ("done", "failed"):
                break
            time.sleep(1)
        assert status == "done", status
        out = []
        for fmt in formats:
            w = Window(f"`GET /analyses/{{id}}/timeline?format={fmt}`, {samples:,} samples")
            time.sleep(2)
            reset_peak(pid)
            w.start_rss_mib = status_mib(pid, "VmRSS")
            w.start = time.monotonic()
            with c.stream("GET", f"{API}/analyses/{aid}/timeline?format={fmt}") as resp:
                resp.raise_for_status()
                for chunk in resp.iter_raw():
                    if not w.nbytes:
                        w.extra["first byte s"] = time.monotonic() - w.start
                    w.nbytes += len(chunk)
            w.end = time.monotonic()
            w.peak_rss_mib = status_mib(pid)
            out.append(w)
    return out


def pct(xs: list[float], p: float) -> float:
    return float(np.percentile(np.array(xs) * 1000, p)) if xs else float("nan")


def corrected(lat: list[float], interval_s: float) -> list[float]:
    """The latencies as a probe on a fixed schedule would have seen them: a probe that took L
    > interval stood for the ones it kept from being sent, which would have waited L - interval,
    L - 2 interval, … (HdrHistogram's correction for coordinated omission).  Without it a 60 s
    stall is one slow probe among hundreds and hides below the p99."""
    out: list[float] = []
    for x in lat:
        out.append(x)
        out.extend(float(v) for v in np.arange(x - interval_s, interval_s, -interval_s))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", choices=["body", "timeline", "both"], default="both")
    ap.add_argument("--samples", type=int, default=2_000_000, help="timeline length (the limit: 2e6)")
    ap.add_argument("--formats", default="json,csv")
    ap.add_argument("--body-mb", type=float, default=190.0)
    ap.add_argument("--probe-ms", type=float, default=10.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as data:
        env = os.environ | {"TIPOVER_DATA_DIR": data, "TIPOVER_WORKERS": "1", "TIPOVER_LIVE_VIEWER": "0"}
        which = subprocess.run(
            [sys.executable, "-c", "import tipover.app as app; print(app.__file__)"],
            env=env,
            cwd=data,
            capture_output=True,
            text=True,
        ).stdout.strip()
        ctx = mp.get_context("spawn")
        stop, results = ctx.Event(), ctx.Queue()
        with running_service(env, data, args=("--log-level", "warning")) as svc:
            base, pid = svc.base, svc.process.pid
            time.sleep(3)  # the demo analyses of the first start
            prober = ctx.Process(target=probe, args=(base, a.probe_ms / 1000, stop, results))
            prober.start()
            try:
                time.sleep(1)
                idle = Window("idle (probe alone)", start=time.monotonic())
                time.sleep(3)
                idle.end = time.monotonic()
                windows = [idle]
                if a.scenario in ("body", "both"):
                    windows.append(body_scenario(base, a.body_mb, pid))
                if a.scenario in ("timeline", "both"):
                    windows += timeline_scenario(base, svc.token, a.samples, a.formats.split(","), pid)
                time.sleep(0.5)
            finally:
                stop.set()
            samples = results.get(timeout=600)
            prober.join(30)
    print(f"### Security ({time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores, sqlite, app from {which})\n")
    print(
        "| window | duration | size, rate | API RSS at start -> peak | `/health` p50 / p99 / max (probes) "
        "| p50 / p99, schedule-corrected |"
    )
    print("|---|---|---|---|---|---|")
    for w in windows:
        lat = [lat for sent, lat in samples if w.start <= sent < w.end]
        fixed = corrected(lat, a.probe_ms / 1000)
        dur = w.end - w.start
        size = f"{w.nbytes / 1e6:.0f} MB, {w.nbytes / 1e6 / dur:.0f} MB/s" if w.nbytes else w.note
        if "first byte s" in w.extra:
            size += f", first byte {w.extra['first byte s']:.2f} s"
        rss = f"{w.start_rss_mib:.0f} -> {w.peak_rss_mib:.0f} MiB" if w.peak_rss_mib else "-"
        print(
            f"| {w.name} | {dur:.1f} s | {size} | {rss} | {pct(lat, 50):.1f} / **{pct(lat, 99):.0f}** / "
            f"{max(lat, default=float('nan')) * 1000:.0f} ms ({len(lat)}) | "
            f"{pct(fixed, 50):.1f} / **{pct(fixed, 99):.0f}** ms |"
        )


if __name__ == "__main__":
    main()
