"""Timeline downloads stream (security issue 12, item 6): the CSV byte for byte pyarrow's writer
on the stored Parquet table, header once; the JSON valid (NaN and ±inf are null) and equal in
value to the stored columns; both sent in several bounded chunks, never one whole body.

The chunk checks drive the ASGI app directly (on the test client's event loop) and look at
every ``http.response.body`` message; no timings."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

from tipover.app import blobs
from tipover.app.disposition import content_disposition
from tipover.app.models import AnalysisResult
from tipover.app.storage import timeline_to_parquet
from tipover.core.presets.make_examples import quintic

from .conftest import Service, run_worker

API = "/api/v1"
MAX_CHUNK = 2 * 2**20  # bytes: a chunk is a few thousand rows, never the whole body
SAMPLES = 20_001  # 8 MB of CSV, 23 columns: several chunks at any bound below 2 MiB


def _no_constants(name: str) -> Any:
    raise ValueError(f"invalid JSON constant {name}")


def strict_json(body: bytes) -> Any:
    """``json.loads`` that refuses the non-JSON tokens NaN, Infinity, -Infinity."""
    return json.loads(body, parse_constant=_no_constants)


def expected_json(table: pa.Table) -> dict[str, list[Any]]:
    """The stored columns as JSON values: NaN, +inf, -inf and nulls are None."""

    def value(v: Any) -> Any:
        return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v

    return {name: [value(v) for v in table.column(name).to_pylist()] for name in table.column_names}


def pyarrow_csv(table: pa.Table) -> bytes:
    buf = io.BytesIO()
    pa_csv.write_csv(table, buf, write_options=pa_csv.WriteOptions(quoting_style="none"))
    return buf.getvalue()


def stored_timeline(service: Service, analysis_id: int) -> pa.Table:
    """The analysis's Parquet table as stored (blob store of either database)."""
    with service.db.session() as s:
        res = s.get(AnalysisResult, analysis_id)
        assert res is not None
        return pq.read_table(pa.BufferReader(blobs.get(s, res.timeline_key)))


def long_analysis(service: Service, seconds: float = 20.0, rate: float = 1000.0) -> tuple[int, np.ndarray]:
    """Upload a quintic motion of ``seconds`` s at ``rate`` Hz (t, q, q̇, q̈ as exact reprs), run
    its analysis (and the demo's) in this process; the analysis id and the uploaded t (s, shape (N,))."""
    t, q, qd, qdd = quintic(seconds, rate)
    header = ["t"] + [f"{p}{j + 1}" for p in ("q", "qd", "qdd") for j in range(6)]
    rows = [",".join(map(repr, map(float, r))) for r in np.column_stack([t, q, qd, qdd])]
    data = ("\n".join([",".join(header), *rows]) + "\n").encode()
    c, ed = service.client, service.as_("editor")
    r = c.post(f"{API}/trajectories", files={"file": ("long.csv", data, "text/csv")}, headers=ed)
    assert r.status_code == 201, r.text
    r = c.post(f"{API}/analyses", json={"trajectory_id": r.json()["id"]}, headers=ed)
    assert r.status_code == 202, r.text
    run_worker(service, 5)  # the 4 demo analyses queued first, then this one
    aid = r.json()["id"]
    assert c.get(f"{API}/analyses/{aid}", headers=ed).json()["status"] == "done"
    return aid, t


def asgi_get(service: Service, path: str, query: str, headers: dict[str, str]) -> list[dict[str, Any]]:
    """Every message the app sends for one GET, driven on the test client's event loop."""
    import anyio

    sent: list[dict[str, Any]] = []

    async def drive() -> None:
        finished = anyio.Event()  # on the loop that runs the app
        requested = False

        async def receive() -> dict[str, Any]:
            nonlocal requested
            if not requested:
                requested = True
                return {"type": "http.request", "body": b"", "more_body": False}
            await finished.wait()  # the client stays connected until the body is complete
            return {"type": "http.disconnect"}

        async def send(message: dict[str, Any]) -> None:
            sent.append(message)
            if message["type"] == "http.response.body" and not message.get("more_body", False):
                finished.set()

        scope = {
            "type": "http",
            "asgi": {"version": "3.0", "spec_version": "2.3"},
            "http_version": "1.1",
            "method": "GET",
            "scheme": "http",
            "path": path,
            "raw_path": path.encode(),
            "root_path": "",
            "query_string": query.encode(),
            "headers": [(k.lower().encode(), v.encode()) for k, v in headers.items()]
            + [(b"host", b"testserver")],
            "client": ("127.0.0.1", 50000),
            "server": ("testserver", 80),
            "state": dict(service.client.app_state),
        }
        await service.client.app(scope, receive, send)

    assert service.client.portal is not None  # the fixture's client is entered: its loop runs
    service.client.portal.call(drive)
    return sent


def body_chunks(messages: list[dict[str, Any]]) -> tuple[dict[str, str], list[bytes]]:
    start = next(m for m in messages if m["type"] == "http.response.start")
    assert start["status"] == 200
    headers = {k.decode().lower(): v.decode("latin-1") for k, v in start["headers"]}
    chunks = [m.get("body", b"") for m in messages if m["type"] == "http.response.body"]
    return headers, chunks


def test_csv_download_streams_pyarrows_bytes_in_bounded_chunks(demo):
    aid, t = long_analysis(demo)
    stored = stored_timeline(demo, aid)
    assert stored.num_rows == SAMPLES
    headers, chunks = body_chunks(
        asgi_get(demo, f"{API}/analyses/{aid}/timeline", "format=csv", demo.as_("viewer"))
    )
    assert len([c for c in chunks if c]) >= 4, [len(c) for c in chunks]
    assert max(map(len, chunks)) <= MAX_CHUNK, [len(c) for c in chunks]
    body = b"".join(chunks)
    assert body == pyarrow_csv(stored)  # byte for byte today's writer, header once
    assert headers["content-type"].startswith("text/csv")
    assert headers["content-disposition"] == content_disposition(f"analysis_{aid}_timeline.csv")
    # independently of pyarrow's writer: every cell parses back to the stored value
    rows = list(csv.reader(io.StringIO(body.decode())))
    assert rows[0] == stored.column_names and len(rows) == SAMPLES + 1
    assert [float(r[0]) for r in rows[1:]] == t.tolist()  # the uploaded sample times
    for j, name in enumerate(stored.column_names):
        assert [float(r[j]) for r in rows[1:]] == stored.column(name).to_pylist(), name


def test_json_download_streams_valid_json_equal_to_the_stored_columns(demo):
    aid, t = long_analysis(demo)
    stored = stored_timeline(demo, aid)
    headers, chunks = body_chunks(
        asgi_get(demo, f"{API}/analyses/{aid}/timeline", "format=json", demo.as_("viewer"))
    )
    assert len([c for c in chunks if c]) >= 4, [len(c) for c in chunks]
    assert max(map(len, chunks)) <= MAX_CHUNK, [len(c) for c in chunks]
    assert headers["content-type"].startswith("application/json")
    doc = strict_json(b"".join(chunks))
    assert list(doc) == stored.column_names  # column order kept
    assert doc == expected_json(stored)
    assert doc["t"] == t.tolist()
    for name in stored.column_names:  # each double loads as a float (0.0 too), as it did
        kind = int if name == "critical_edge" else float
        assert all(type(v) is kind for v in doc[name]), name


def test_non_finite_values_are_null_in_json_and_as_stored_in_csv(demo):
    """A timeline with NaN, ±inf (a degenerate edge, say) in place of the analysis's own: the
    JSON is still JSON (null there), the CSV is pyarrow's text of the same table."""
    run_worker(demo, 4)
    c, h = demo.client, demo.as_("viewer")
    aid = c.get(f"{API}/analyses?limit=1&order=newest", headers=h).json()["items"][0]["id"]
    n = 5000
    rng = np.random.default_rng(3)
    margin = rng.normal(size=n) * 1e3
    margin[[0, 17, n - 1]] = [np.nan, np.inf, -np.inf]
    cols = {
        "t": np.arange(n) * 1e-3,
        "alpha_hat": np.concatenate([[5e-324, -0.0, 1e22, 1e-5], rng.normal(size=n - 4)]),
        "critical_edge": rng.integers(1, 7, n),
        "margin_mm": margin,
    }
    with demo.db.session() as s:
        res = s.get(AnalysisResult, aid)
        assert res is not None
        res.timeline_key = blobs.put(s, timeline_to_parquet(cols))
        s.commit()
    stored = stored_timeline(demo, aid)
    js = c.get(f"{API}/analyses/{aid}/timeline?format=json", headers=h)
    assert js.status_code == 200
    doc = strict_json(js.content)
    assert doc == expected_json(stored)
    assert doc["margin_mm"][:1] == [None] and doc["margin_mm"][17] is None and doc["margin_mm"][-1] is None
    assert doc["alpha_hat"][:4] == [5e-324, -0.0, 1e22, 1e-5]
    tl = c.get(f"{API}/analyses/{aid}/timeline?format=csv", headers=h)
    assert tl.status_code == 200 and tl.content == pyarrow_csv(stored)


@pytest.mark.parametrize("chunk_values", [1, 7, 4096, 10**6])
def test_encoders_agree_with_the_whole_table_at_any_chunk_size(chunk_values):
    from tipover.app.analyses.timeline_encoding import timeline_csv_chunks, timeline_json_chunks

    n = 3001
    rng = np.random.default_rng(chunk_values)
    x = rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n)
    x[::97] = np.nan
    x[5::101] = np.inf
    x[7::103] = -np.inf
    cols = {"t": np.arange(n) * 1e-3, "x": x, "edge": rng.integers(1, 7, n), "flag": rng.random(n) < 0.5}
    blob = timeline_to_parquet(cols)
    table = pq.read_table(pa.BufferReader(blob))
    csv_parts = list(timeline_csv_chunks(blob, chunk_values))
    json_parts = list(timeline_json_chunks(blob, chunk_values))
    assert b"".join(csv_parts) == pyarrow_csv(table)
    doc = strict_json(b"".join(json_parts))
    assert doc == expected_json(table)
    assert [type(v) for v in doc["flag"]] == [bool] * n
    assert {type(v) for v in doc["t"] + doc["x"]} == {float, type(None)}  # 0.0 stays a float
    assert [type(v) for v in doc["edge"]] == [int] * n
    if chunk_values < n:
        assert len(csv_parts) > 1 and len(json_parts) > 1


def test_an_empty_timeline_is_a_header_and_empty_lists():
    from tipover.app.analyses.timeline_encoding import timeline_csv_chunks, timeline_json_chunks

    blob = timeline_to_parquet({"t": np.zeros(0), "alpha_hat": np.zeros(0)})
    table = pq.read_table(pa.BufferReader(blob))
    assert b"".join(timeline_csv_chunks(blob)) == pyarrow_csv(table)
    assert strict_json(b"".join(timeline_json_chunks(blob))) == {"t": [], "alpha_hat": []}
