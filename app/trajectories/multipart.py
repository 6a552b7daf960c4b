"""multipart/form-data of an upload, parsed in one pass over the whole (size-limited) body.

Starlette's streaming form parser costs ~25 ms per 2 MB file (per-chunk callbacks, spooling to
disk); python-multipart's parser over the complete body takes ~1.5 ms, and the body is already
bounded by the request size limit.  Runs in a worker thread, not on the event loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header

from tipover.app.errors import Unprocessable


@dataclass
class Part:
    name: str = ""
    filename: str | None = None
    content_type: str = ""
    chunks: list[bytes] = field(default_factory=list)

    @property
    def data(self) -> bytes:
        return b"".join(self.chunks)


def parse_multipart(body: bytes, content_type: str, *, max_parts: int = 10) -> dict[str, Part]:
    """Parts by field name; 422 on a malformed body."""
    _, params = parse_options_header(content_type)
    boundary = params.get(b"boundary")
    if not boundary:
        raise Unprocessable(
            "multipart body without a boundary", errors=[{"field": "content-type", "message": "no boundary"}]
        )
    parts: list[Part] = []
    header: dict[str, bytearray] = {"field": bytearray(), "value": bytearray()}
    headers: dict[bytes, bytes] = {}

    def on_part_begin() -> None:
        if len(parts) >= max_parts:
            raise Unprocessable(f"more than {max_parts} multipart parts")
        parts.append(Part())
        headers.clear()

    def on_header_field(data: bytes, start: int, end: int) -> None:
        header["field"] += data[start:end]

    def on_header_value(data: bytes, start: int, end: int) -> None:
        header["value"] += data[start:end]

    def on_header_end() -> None:
        headers[bytes(header["field"]).lower()] = bytes(header["value"])
        header["field"], header["value"] = bytearray(), bytearray()

    def on_headers_finished() -> None:
        _, disp = parse_options_header(headers.get(b"content-disposition", b""))
        part = parts[-1]
        part.name = disp.get(b"name", b"").decode("utf-8", "replace")
        fn = disp.get(b"filename")
        part.filename = fn.decode("utf-8", "replace") if fn is not None else None
        part.content_type = headers.get(b"content-type", b"").decode("latin-1").strip()

    def on_part_data(data: bytes, start: int, end: int) -> None:
        parts[-1].chunks.append(data[start:end])

    parser = MultipartParser(
        boundary,
        {
            "on_part_begin": on_part_begin,
            "on_header_field": on_header_field,
            "on_header_value": on_header_value,
            "on_header_end": on_header_end,
            "on_headers_finished": on_headers_finished,
            "on_part_data": on_part_data,
        },
    )
    try:
        parser.write(body)
        parser.finalize()
    except MultipartParseError as e:
        raise Unprocessable(
            f"malformed multipart body: {e}", errors=[{"field": "body", "message": str(e)}]
        ) from e
    return {p.name: p for p in parts}
