"""``Content-Disposition`` for downloads, per RFC 6266 with the RFC 5987 ``filename*``.

A stored name can hold any Unicode (and, before uploads refused them, control characters or
quotes): the plain ``filename`` parameter is an ASCII fallback with every unsafe character
replaced by ``_``, and ``filename*=UTF-8''…`` carries the exact name percent-encoded, which
every current browser prefers.  The header value is therefore always Latin-1 encodable, has no
CR/LF/NUL and no unbalanced quote.  Where ``filename`` says the name exactly, it is the only
parameter (RFC 6266 appendix D: ``filename*`` only where it is needed).

:func:`control_character` is the check uploads apply to the names they store.
"""

from __future__ import annotations

import re
import unicodedata
from urllib.parse import quote

_UNSAFE_ASCII = re.compile(r"[^A-Za-z0-9!#$&+\-.^_`|~ ()\[\]{},;=@]")


def content_disposition(filename: str, *, disposition: str = "attachment") -> str:
    """The header value for a download named ``filename`` (any Unicode string)."""
    cleaned = "".join(ch for ch in filename if unicodedata.category(ch)[0] != "C")  # no controls
    cleaned = cleaned.replace("/", "_").replace("\\", "_").strip() or "download"
    ascii_name = unicodedata.normalize("NFKD", cleaned).encode("ascii", "ignore").decode("ascii")
    ascii_name = _UNSAFE_ASCII.sub("_", ascii_name).strip()
    if not ascii_name.split(".")[0].strip("_ "):  # nothing left of the stem (e.g. all CJK)
        ascii_name = "download" + ascii_name.lstrip("_ ")
    if ascii_name == filename:
        return f'{disposition}; filename="{ascii_name}"'
    encoded = quote(cleaned, safe="")
    return f"{disposition}; filename=\"{ascii_name}\"; filename*=UTF-8''{encoded}"


def control_character(name: str) -> str | None:
    """The first control character of ``name`` (Unicode category C: CR, LF, NUL, tab, escape,
    bidirectional overrides, unassigned code points …) as ``"U+000A at position 3"``
    (1-based), or None when there is none."""
    for i, ch in enumerate(name, start=1):
        if unicodedata.category(ch)[0] == "C":
            return f"U+{ord(ch):04X} at position {i}"
    return None
