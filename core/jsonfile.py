"""JSON input (system, parameter, sensor, program and trajectory files) read with errors that
say what is wrong and where, never a traceback.

Python's ``json`` answers a hostile document with a ``RecursionError`` (deep nesting), a
``ValueError`` that names ``sys.set_int_max_str_digits`` (an integer of more than 4300 digits)
or a ``JSONDecodeError``.  :func:`parse_json` turns each into an :class:`InputError` with the
line, the column and how to fix it: nesting is measured before parsing, without recursion
(brackets outside strings, counted in C-speed passes), and refused deeper than
:data:`MAX_DEPTH` levels; the long integer is located after the parser refused it.
"""

from __future__ import annotations

import json
import os
import re
import sys
from typing import Any

import numpy as np

from tipover.core.errors import InputError

MAX_DEPTH = 200
"""Deepest nesting of arrays and objects accepted (the engine's documents nest under 10 deep)."""

_CHUNK = 1 << 22  # bytes scanned at a time (bounded memory for files of hundreds of MB)
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)
_HINT = {
    "syntax": "fix the JSON syntax there",
    "depth": "the engine's files nest a few levels deep; check that this is the right file",
    "digits": "write the number with an exponent (1.5e300) or check the file; no field needs it",
    "utf8": "save the file as UTF-8",
}


def where(data: bytes, pos: int) -> tuple[int, int]:
    """1-based (line, column in characters) of byte offset ``pos``."""
    start = data.rfind(b"\n", 0, pos) + 1
    return data.count(b"\n", 0, pos) + 1, len(data[start:pos].decode("utf-8", "replace")) + 1


def masked(data: bytes) -> bytes:
    """``data`` with every string literal's contents replaced by ``x`` (same length): escaped
    quotes and brackets or digits inside strings are no longer seen."""
    return _STRING.sub(lambda m: b'"' + b"x" * (len(m.group()) - 2) + b'"', data)


_STRUCTURE = b'[]{}"'
_NOT_STRUCTURE = bytes(b for b in range(256) if b not in _STRUCTURE)


def too_deep(data: bytes, limit: int = MAX_DEPTH) -> int | None:
    """Byte offset of the first ``[`` or ``{`` nested deeper than ``limit`` levels (outside
    strings), else None.  Never recurses; linear time in C-speed passes: escapes that could hide
    a quote are neutralised (``\\\\`` then ``\\"``, left to right as JSON reads them), every byte
    but brackets and quotes is dropped, and the levels are summed with numpy in chunks."""
    if data.count(b"[") + data.count(b"{") <= limit:
        return None
    if b"\\" in data:
        data = data.replace(b"\\\\", b"__").replace(b'\\"', b"__")
    tokens = np.frombuffer(data.translate(None, _NOT_STRUCTURE), dtype=np.uint8)
    depth, inside = 0, 0
    for start in range(0, tokens.size, _CHUNK):
        c = tokens[start : start + _CHUNK]
        quotes = np.cumsum(c == ord('"'), dtype=np.int32) + inside
        step = (c == ord("[")).astype(np.int32) + (c == ord("{")) - (c == ord("]")) - (c == ord("}"))
        step[(quotes & 1).astype(bool)] = 0  # inside a string (from its opening quote on)
        levels = np.cumsum(step, dtype=np.int64) + depth
        over = np.flatnonzero(levels > limit)
        if over.size:
            return _nth_structure_byte(data, start + int(over[0]))
        depth, inside = int(levels[-1]), int(quotes[-1]) & 1
    return None


def _nth_structure_byte(data: bytes, n: int) -> int:
    """Byte offset of the ``n``-th (0-based) bracket or quote of ``data``."""
    seen = 0
    for start in range(0, len(data), _CHUNK):
        chunk = data[start : start + _CHUNK]
        count = len(chunk.translate(None, _NOT_STRUCTURE))
        if seen + count > n:
            a = np.frombuffer(chunk, dtype=np.uint8)
            hits = np.flatnonzero(np.isin(a, np.frombuffer(_STRUCTURE, dtype=np.uint8)))
            return start + int(hits[n - seen])
        seen += count
    return len(data)


def long_integer_at(data: bytes, digits: int) -> int:
    """Byte offset of the first integer literal (outside strings) of more than ``digits``
    digits, 0 if there is none."""
    m = re.search(rb"(?<![\w.+-])-?\d{%d,}(?![\w.])" % (digits + 1), masked(data))
    return m.start() if m else 0


def _refuse(data: bytes, pos: int, source: str, problem: str, hint: str) -> InputError:
    line, column = where(data, pos)
    return InputError(f"invalid JSON: {problem} at column {column}", source=source, row=line, hint=hint)


def parse_json(data: bytes | str, source: str) -> Any:
    """The document in ``data`` (UTF-8, an optional byte-order mark); :class:`InputError`
    naming ``source``, the line and the column for bad UTF-8, a syntax error, nesting deeper
    than :data:`MAX_DEPTH` or an integer longer than Python converts."""
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        problem = f"byte 0x{raw[e.start]:02x} is not UTF-8"
        raise _refuse(raw, e.start, source, problem, _HINT["utf8"]) from None
    at = too_deep(raw)
    if at is not None:
        raise _refuse(raw, at, source, f"nesting deeper than {MAX_DEPTH} levels", _HINT["depth"])
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(
            f"invalid JSON: {e.msg} at column {e.colno}", source=source, row=e.lineno, hint=_HINT["syntax"]
        ) from None
    except RecursionError:  # nesting is checked above; a lower recursion limit could still hit it
        raise _refuse(raw, 0, source, "nested too deeply to parse", _HINT["depth"]) from None
    except ValueError:  # int(): more digits than sys.get_int_max_str_digits()
        digits = sys.get_int_max_str_digits()
        pos = long_integer_at(raw, digits)
        raise _refuse(raw, pos, source, f"integer with more than {digits} digits", _HINT["digits"]) from None


def load_json(path: str | os.PathLike[str], what: str, source: str | None = None) -> Any:
    """The document in the file ``path``; ``what`` says what the file is for
    (``"system file"``), ``source`` labels it in errors (default: the path as given).
    Every problem, reading or parsing, is an :class:`InputError`."""
    label = source or os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise InputError(f"file not found ({what})", source=label) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, expected a {what}", source=label) from None
    except OSError as e:
        raise InputError(f"cannot read the {what}: {e.strerror}", source=label) from None
    return parse_json(data, label)
