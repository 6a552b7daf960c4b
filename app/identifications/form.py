"""The multipart form of ``POST /identifications``, parsed over the whole (size-limited) body
and validated at the boundary: every problem is a 422 naming the field.

Files: ``offset`` (one CSV ``t,fx,fy,fz,mx,my,mz``) and ``logs`` (one or more CSV
``t,q1..qn,fx,fy,fz,mx,my,mz``, the field repeated; the first identifies, the others
cross-validate; a file name with a control character is refused).  Text fields:
``parameter_set_id``, ``model`` (ext|full|auto), ``period_s`` (s), ``cutoff_hz`` (Hz),
``physical`` (true/false), ``comment``, ``reanalyze_trajectory_ids`` (comma-separated).
An empty text field counts as not given (HTML forms send them).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from python_multipart.exceptions import FormParserError
from python_multipart.multipart import Field, File, FormParser, parse_options_header

from tipover.app.common import DB_INT_MAX
from tipover.app.disposition import control_character
from tipover.app.errors import Unprocessable

MODELS = ("auto", "ext", "full")
MAX_LOGS = 20
MAX_IDS = 1000
MAX_COMMENT = 2000
TEXT_FIELDS = (
    "parameter_set_id",
    "model",
    "period_s",
    "cutoff_hz",
    "physical",
    "comment",
    "reanalyze_trajectory_ids",
)
FILE_FIELDS = ("offset", "logs")
_TRUE, _FALSE = {"true", "1", "on", "yes"}, {"false", "0", "off", "no"}


@dataclass(frozen=True)
class Upload:
    name: str
    data: bytes


@dataclass(frozen=True)
class IdentificationForm:
    offset: Upload
    logs: list[Upload]
    parameter_set_id: int | None = None
    model: str = "auto"
    period_s: float | None = None
    cutoff_hz: float | None = None
    physical: bool = False
    comment: str | None = None
    reanalyze_trajectory_ids: list[int] = field(default_factory=list)

    def options(self) -> dict[str, object]:
        """The engine settings (stored with the run): model as requested, s, Hz."""
        return {
            "model": self.model,
            "period_s": self.period_s,
            "cutoff_hz": self.cutoff_hz,
            "physical": self.physical,
        }


def _bad(name: str, message: str) -> Unprocessable:
    return Unprocessable(f"{name}: {message}", errors=[{"field": name, "message": message}])


def _positive(name: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise _bad(name, f"expected a positive number, got {text[:40]!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise _bad(name, f"expected a positive finite number, got {text[:40]!r}")
    return v


def _id(name: str, text: str) -> int:
    if not re.fullmatch(r"[0-9]{1,19}", text) or not 1 <= int(text) <= DB_INT_MAX:
        raise _bad(name, f"expected a positive whole number (an id), got {text[:40]!r}")
    return int(text)


def _parse(body: bytes, content_type: str) -> tuple[dict[str, list[str]], dict[str, list[Upload]]]:
    ctype, params = parse_options_header(content_type)
    if ctype != b"multipart/form-data" or not params.get(b"boundary"):
        raise _bad("content-type", "send multipart/form-data (with a boundary)")
    texts: dict[str, list[str]] = {}
    files: dict[str, list[Upload]] = {}
    known = TEXT_FIELDS + FILE_FIELDS
    count = 0

    def check(name: str) -> None:
        nonlocal count
        count += 1
        if count > MAX_LOGS + len(known):
            raise _bad("body", f"more than {MAX_LOGS + len(known)} parts")
        if name not in known:
            raise _bad(name, f"unknown field; the form has {', '.join(known)}")

    def on_field(f: Field) -> None:
        name = (f.field_name or b"").decode("utf-8", "replace")
        check(name)
        if name in FILE_FIELDS:
            raise _bad(name, "expected a file part (with a filename), got a text field")
        texts.setdefault(name, []).append((f.value or b"").decode("utf-8", "replace").strip())

    def on_file(f: File) -> None:
        name = (f.field_name or b"").decode("utf-8", "replace")
        check(name)
        if name not in FILE_FIELDS:
            raise _bad(name, "expected a text field, got a file")
        f.file_object.seek(0)
        label = (f.file_name or b"").decode("utf-8", "replace") or f"{name}.csv"
        if (where := control_character(label)) is not None:
            raise _bad(
                name,
                f"the file name {label[:60]!r} contains a control character ({where}); "
                "rename the file without CR, LF, NUL, tabs and other control characters",
            )
        files.setdefault(name, []).append(Upload(label, f.file_object.read()))

    # the body is bounded by the request size limit: keep every file in memory
    parser = FormParser(
        "multipart/form-data",
        on_field,
        on_file,
        boundary=params[b"boundary"],
        config={"MAX_MEMORY_FILE_SIZE": len(body) + 1},
    )
    try:
        parser.write(body)
        parser.finalize()
    except FormParserError as e:
        raise _bad("body", f"malformed multipart body: {e}") from e
    return texts, files


def parse_form(body: bytes, content_type: str) -> IdentificationForm:
    """The validated form; 422 naming the field on any problem."""
    texts, files = _parse(body, content_type)
    for name, values in texts.items():
        if len(values) > 1:
            raise _bad(name, "given more than once")
    text = {k: v[0] for k, v in texts.items() if v[0]}
    if len(files.get("offset", [])) != 1:
        raise _bad(
            "offset", "exactly one offset recording (sensor unloaded) is needed, CSV t,fx,fy,fz,mx,my,mz"
        )
    logs = files.get("logs", [])
    if not 1 <= len(logs) <= MAX_LOGS:
        raise _bad("logs", f"1 to {MAX_LOGS} experiment logs are needed, CSV t,q1..qn,fx,fy,fz,mx,my,mz")
    model = text.get("model", "auto").lower()
    if model not in MODELS:
        raise _bad("model", f"expected one of {', '.join(MODELS)}, got {model[:40]!r}")
    physical = text.get("physical", "false").lower()
    if physical not in _TRUE | _FALSE:
        raise _bad("physical", f"expected true or false, got {physical[:40]!r}")
    comment = text.get("comment")
    if comment is not None and len(comment) > MAX_COMMENT:
        raise _bad("comment", f"at most {MAX_COMMENT} characters")
    ids = [
        _id("reanalyze_trajectory_ids", s)
        for s in re.split(r"[\s,]+", text.get("reanalyze_trajectory_ids", ""))
        if s
    ]
    if len(ids) > MAX_IDS:
        raise _bad("reanalyze_trajectory_ids", f"at most {MAX_IDS} ids")
    return IdentificationForm(
        offset=files["offset"][0],
        logs=logs,
        parameter_set_id=_id("parameter_set_id", text["parameter_set_id"])
        if "parameter_set_id" in text
        else None,
        model=model,
        period_s=_positive("period_s", text["period_s"]) if "period_s" in text else None,
        cutoff_hz=_positive("cutoff_hz", text["cutoff_hz"]) if "cutoff_hz" in text else None,
        physical=physical in _TRUE,
        comment=comment,
        reanalyze_trajectory_ids=list(dict.fromkeys(ids)),
    )
